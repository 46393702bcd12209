//! The `hand` operator CLI: validate, sim, run, bench, plot, monitor.

pub mod base;
pub mod bench;
pub mod bridge_watch;
pub mod calibrate;
pub mod cli;
pub mod columns;
pub mod compare;
pub mod emulated;
pub mod gateway;
pub mod hand_summary;
pub mod identify;
pub mod inprocess;
pub mod install;
pub mod latency;
pub mod machine;
pub mod memory;
pub mod meta;
pub mod monitor;
pub mod plot;
pub mod prefix_lock;
pub mod progress;
pub mod record_cmd;

pub mod recorder;
pub mod remote;
pub mod report;
pub mod restart;
pub mod rows;
pub mod run_cmd;
pub mod run_files;
pub mod set_run;
pub mod sim_cmd;
pub mod soak;
pub mod stream_csv;
pub mod summary;
pub mod supervise;
