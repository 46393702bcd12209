//! What every process of the hand controller shares, and nothing else (docs/architecture.md §1.1): the
//! samples, the finger model, linear algebra, the SDRE tracker, references, the configuration,
//! and the process plumbing (iceoryx2 ports, clock, real-time setup, wake-up, peer wait,
//! process arguments). Each process's own logic is in its crate.

pub mod check;
pub mod clock;
pub mod config;
pub mod files;
pub mod ipc;
pub mod linalg;
pub mod model;
pub mod msg;
pub mod notice;
pub mod plant;
pub mod probe;
pub mod process;
pub mod reference;
pub mod rt;
pub mod sdre;
