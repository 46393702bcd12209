//! Shared library of the hand controller: finger models, the SDRE mathematics, references,
//! configuration and the in-process simulation.

pub mod clock;
pub mod config;
pub mod ipc;
pub mod latency;
pub mod linalg;
pub mod model;
pub mod msg;
pub mod plant;
pub mod procs;
pub mod record;
pub mod reference;
pub mod rt;
pub mod sdre;
pub mod servo;
pub mod sim;
pub mod summary;
