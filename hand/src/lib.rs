//! The `hand` operator CLI: validate, sim, run, bench, plot, monitor.

pub mod bench;
pub mod cli;
pub mod failure;
pub mod monitor;
pub mod plot;
pub mod recorder;
pub mod run_cmd;
pub mod sim_cmd;
pub mod supervise;
pub mod timestamp;
