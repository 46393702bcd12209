//! `[ipc]`: the services' prefix, the timing mode and how processes wake (docs/architecture.md §2, §3).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::check_name_into;
use super::problems::Problems;

/// How the process set runs (docs/architecture.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Reference-gen publishes tick k+1 only when the state of tick k has arrived: as fast as
    /// the machine allows, repeatable bit for bit, nothing lost.
    Lockstep,
    /// Reference-gen ticks on absolute deadlines; the chain reacts; misses are counted.
    Realtime,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "lockstep" => Ok(Mode::Lockstep),
            "realtime" => Ok(Mode::Realtime),
            _ => Err(format!("unknown mode `{s}`; expected lockstep or realtime")),
        }
    }
}

impl Wake {
    /// The wake-up of a set whose `ipc.wake` is unset: spin in lockstep, event in realtime.
    pub fn default_for(mode: Mode) -> Wake {
        match mode {
            Mode::Lockstep => Wake::Spin,
            Mode::Realtime => Wake::Event,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Wake::Event => "event",
            Wake::Spin => "spin",
            Wake::Hybrid => "hybrid",
        }
    }
}

impl std::str::FromStr for Wake {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "event" => Ok(Wake::Event),
            "spin" => Ok(Wake::Spin),
            "hybrid" => Ok(Wake::Hybrid),
            _ => Err(format!(
                "unknown wake-up `{s}`; expected event, spin or hybrid"
            )),
        }
    }
}

/// How a process learns that a new sample has arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Wake {
    /// Block on the stream's iceoryx2 event (no CPU while waiting).
    Event,
    /// Poll the subscriber in a busy loop (lowest latency, one core per process).
    Spin,
    /// Sleep to an absolute deadline `ipc.spin_margin` before the next sample is due (the
    /// period's schedule is known), then poll: spin latency at a fraction of a core. In
    /// lockstep there is no schedule and it spins.
    Hybrid,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct IpcToml {
    /// Service name prefix: services are `<prefix>/<finger>/<stream>`.
    pub prefix: String,
    /// lockstep | realtime.
    pub mode: Mode,
    /// event | spin | hybrid; unset: spin in lockstep (the run is CPU-bound and ends in
    /// seconds), event in realtime (no core spent waiting), see [`Wake::default_for`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wake: Option<Wake>,
    /// Hybrid wake-up: seconds before a sample is due that a process stops sleeping and starts
    /// polling, 0 to 1. Realtime with spin or hybrid wake-up it also bounds (with a quarter
    /// period) how long reference-gen keeps its core in yields after a period's references,
    /// until the period's states are in.
    pub spin_margin: f64,
    /// Realtime: seconds before each period's deadline that reference-gen sends the period's
    /// references; the controller answers them then and holds its commands until the deadline,
    /// so the path from the deadline to the plant is the commands' alone. 0 (send at the
    /// deadline) to a quarter period; unset, [`default_lead`]. Lockstep has no deadlines and
    /// ignores it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lead: Option<f64>,
    /// Seconds a process waits for its peers at start, up to 3600.
    pub peer_timeout: f64,
    /// Subscribers each stream admits (the set's own, the recorder, and tools such as
    /// `hand monitor`, `iox2 service hz` or a Python subscriber), 4 to 64.
    pub max_subscribers: u32,
}

impl Default for IpcToml {
    fn default() -> Self {
        IpcToml {
            prefix: "hand".into(),
            mode: Mode::Lockstep,
            wake: None,
            spin_margin: 0.0003,
            lead: None,
            peer_timeout: 5.0,
            max_subscribers: 8,
        }
    }
}

impl IpcToml {
    /// Check the section; true when it is usable.
    pub fn validate(&self, p: &mut Problems) -> bool {
        let before = p.count();
        check_name_into(p, "ipc.prefix", &self.prefix);
        if !(4..=64).contains(&self.max_subscribers) {
            p.add(
                "ipc.max_subscribers",
                format!("must be 4 to 64, got {}", self.max_subscribers),
            );
        }
        p.range("ipc.spin_margin", self.spin_margin, 0.0, 1.0, " s");
        p.positive("ipc.peer_timeout", self.peer_timeout, 3600.0, " s");
        p.count() == before
    }

    /// The wake-up and the lead (ns) in force at `period`: the section's, else their defaults.
    pub fn wake_and_lead_ns(&self, period: f64) -> (Wake, u64) {
        let wake = self.wake.unwrap_or(Wake::default_for(self.mode));
        let lead = self.lead.unwrap_or(default_lead(wake, period));
        (wake, (lead * 1e9).round() as u64)
    }

    /// Check `ipc.lead` against the control period (`run.period`, when it is valid): a lead
    /// past a quarter period would eat into the half period the controller and reference-gen
    /// compute the next period's gains and references in.
    pub fn validate_lead(&self, period: Option<f64>, p: &mut Problems) {
        let Some(lead) = self.lead else {
            return;
        };
        let hi = period.map_or(1.0, |t| t / 4.0);
        if !(lead.is_finite() && (0.0..=hi).contains(&lead)) {
            p.add(
                "ipc.lead",
                format!("must be 0 to a quarter of run.period ({hi} s), got {lead}"),
            );
        }
    }
}

/// `ipc.lead` unset: a twentieth of the period (50 µs at 1 kHz) for a set that polls (`spin`
/// or `hybrid`), whose controller then holds its commands to the deadline in a short poll; 0
/// with `event`, whose processes spend no core waiting.
pub fn default_lead(wake: Wake, period: f64) -> f64 {
    match wake {
        Wake::Event => 0.0,
        Wake::Spin | Wake::Hybrid => period / 20.0,
    }
}
