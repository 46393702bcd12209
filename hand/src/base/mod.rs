//! The bottom layer of `hand`, which every command stands on: failures and their exit codes,
//! the stop flag (Ctrl-C, SIGTERM) installed once for every command, and run directories
//! (their names, their creation, the configuration and JSON written into them).

pub mod config;
pub mod failure;
pub mod irqs;
pub mod own_realtime;
pub mod ready;
pub mod run_dir;
pub mod signal;
