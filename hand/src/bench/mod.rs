//! `hand bench`: latency benchmarks of the transport (`ipc`), of the whole chain (`loop`) and
//! of the controller step part by part (`step`), and how they grow (`scale`).

pub mod beside;
pub mod chain;
pub mod ipc;
mod loop_table;
pub mod peer;
pub mod period;
pub mod rounds;
pub mod scale;
mod setting;
pub mod step;
pub mod transport;

use std::path::PathBuf;

use clap::{Args, Subcommand};

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(Debug, Subcommand)]
pub enum BenchWhat {
    /// One-way and round-trip latency between two processes: iceoryx2, a Unix domain socket and
    /// UDP on loopback, each with event (blocking) and spin wake-up.
    Ipc(ipc::IpcArgs),
    /// The real process set in realtime mode at a rate: the per-stage latency table, deadline
    /// misses, lost samples; `--find-max-rate` searches the highest clean rate.
    Loop(chain::LoopArgs),
    /// Where a controller step spends its time, part by part, at the states of a real run,
    /// for the `measured` and `predicted` schedules, and the controller's whole period
    /// through its iceoryx2 ports.
    Step(step::StepArgs),
    /// How the cost grows: the step against joints, lockstep throughput against fingers, and
    /// the highest clean realtime rate of the hand, with a figure of each.
    Scale(scale::ScaleArgs),
}

/// Where to write the JSON report, if asked.
pub fn write_json<T: serde::Serialize>(
    path: &Option<PathBuf>,
    value: &T,
) -> Result<(), crate::base::failure::Failure> {
    if let Some(p) = path {
        crate::base::run_dir::write_json(p, value)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
