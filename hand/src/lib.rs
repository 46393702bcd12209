//! The `hand` operator CLI: validate, sim, run, bench, plot, monitor.

mod base;
pub mod bench;
mod bridge_watch;
pub mod cli;
mod cmd;
pub mod compare;
mod emulated;
mod hand_summary;
mod identify;
pub mod inprocess;
mod latency;
mod machine;
mod memory;
mod meta;
mod monitor;
mod plot;
mod prefix_lock;
mod progress;
mod recorder;
#[cfg(feature = "zenoh")]
mod remote;
mod report;
mod restart;
mod run_files;
mod set_run;
pub mod summary;
mod supervise;
