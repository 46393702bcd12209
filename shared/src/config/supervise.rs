//! `[supervise]`: what `hand` does when a process of its set fails during a run.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::problems::Problems;

/// Whether a failed process is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// A process that fails ends the run (the others are stopped).
    Never,
    /// A controller or servo bridge that fails (any exit but 0 and 2, or a signal) in a
    /// realtime run is started again and rejoins the running set; the outputs hold (or go safe)
    /// meanwhile. Reference-gen and plant-sim are never restarted (the clock and the simulated
    /// finger would start over), nor anything in lockstep (the period in flight is lost).
    OnFailure,
}

impl Restart {
    pub fn name(self) -> &'static str {
        match self {
            Restart::Never => "never",
            Restart::OnFailure => "on-failure",
        }
    }
}

/// How a hand's fingers are grouped: the controllers into processes
/// (`supervise.controllers`), plant-sim's simulations into threads (`supervise.plant_threads`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Grouping {
    /// One per finger: a finger's that fails or is killed stops (or, for a controller with
    /// `restart = "on-failure"`, restarts) alone.
    PerFinger,
    /// One for the hand, one loop serving every finger as its sample comes: fewer to wake
    /// each period; a failure of the process is every finger's (a step that fails still holds
    /// only its own finger's torques, a finger whose controller leaves stops only its
    /// simulation).
    #[default]
    One,
    /// plant-sim only (`supervise.plant_threads`, its default): two loops, the last third of
    /// the fingers (at least one: the little finger of five) on a thread of their own pinned
    /// to the controllers' CPUs, when the set's real-time request gives them CPUs apart from
    /// plant-sim's (the `split` layout at SCHED_FIFO); idle once the period's commands are
    /// out, that CPU steps the last fingers beside the first ones. Otherwise one loop.
    Two,
}

impl Grouping {
    pub fn name(self) -> &'static str {
        match self {
            Grouping::PerFinger => "per-finger",
            Grouping::One => "one",
            Grouping::Two => "two",
        }
    }
}

impl std::str::FromStr for Grouping {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "per-finger" => Ok(Grouping::PerFinger),
            "one" => Ok(Grouping::One),
            "two" => Ok(Grouping::Two),
            _ => Err(format!(
                "unknown grouping `{s}`; expected per-finger, one or two (two: plant-sim only)"
            )),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SuperviseToml {
    /// `never` (default) or `on-failure`.
    pub restart: Restart,
    /// Restarts allowed in any 60 s; one more ends the run. 1 to 60.
    pub max_restarts_per_minute: u32,
    /// `one` (default) or `per-finger`: one controller process for the hand (half the
    /// end-to-end latency of a five-finger hand at 1 kHz, docs/benchmarks.md), or one per
    /// finger (a hand of one finger has one either way).
    pub controllers: Grouping,
    /// `two` (default), `one` or `per-finger`: plant-sim simulates the last third of the
    /// fingers in a second loop on the controllers' CPU where the set's real-time request
    /// gives them one apart from plant-sim's (the split layout at SCHED_FIFO: the lowest
    /// latency, docs/benchmarks.md) and every finger in one loop otherwise, every finger in
    /// one loop, or each on a thread of its own.
    pub plant_threads: Grouping,
}

impl Default for SuperviseToml {
    fn default() -> Self {
        SuperviseToml {
            restart: Restart::Never,
            max_restarts_per_minute: 3,
            controllers: Grouping::One,
            plant_threads: Grouping::Two,
        }
    }
}

impl SuperviseToml {
    pub fn validate(&self, p: &mut Problems) {
        if self.controllers == Grouping::Two {
            p.add(
                "supervise.controllers",
                "`two` is for plant_threads only; use `one` or `per-finger`",
            );
        }
        if !(1..=60).contains(&self.max_restarts_per_minute) {
            p.add(
                "supervise.max_restarts_per_minute",
                format!("must be 1 to 60, got {}", self.max_restarts_per_minute),
            );
        }
    }
}
