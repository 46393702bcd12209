//! The `hand` operator CLI: validate, sim, run, bench, plot, monitor.

pub mod bench;
pub mod cli;
pub mod compare;
pub mod failure;
pub mod hand_summary;
pub mod inprocess;
pub mod install;
pub mod latency;
pub mod memory;
pub mod meta;
pub mod monitor;
pub mod plot;
pub mod prefix_lock;
pub mod progress;
pub mod record_cmd;
pub mod recorder;
pub mod restart;
pub mod run_cmd;
pub mod run_files;
pub mod set_run;
pub mod sim_cmd;
pub mod soak;
pub mod stream_csv;
pub mod summary;
pub mod supervise;
pub mod timestamp;
