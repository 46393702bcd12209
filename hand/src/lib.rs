//! The `hand` operator CLI: validate, sim, run, bench, plot, monitor.

mod base;
pub mod bench;
mod bridge_watch;
mod calibrate;
pub mod cli;
mod columns;
pub mod compare;
mod emulated;
pub mod gateway;
mod hand_summary;
mod identify;
pub mod inprocess;
mod install;
mod latency;
mod machine;
mod memory;
mod meta;
mod monitor;
mod plot;
mod prefix_lock;
mod progress;
mod record_cmd;

mod recorder;
mod remote;
mod report;
mod restart;
mod rows;
mod run_cmd;
mod run_files;
mod set_run;
mod sim_cmd;
mod soak;
mod stream_csv;
pub mod summary;
mod supervise;
