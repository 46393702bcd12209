//! `[realtime]`: scheduling, CPU affinity and memory locking, for every process and per process.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::problems::Problems;
use crate::rt::RtRequest;

/// Real-time setup: defaults for the set's processes, and per-process sections (`hand`'s
/// is its own request alone).
#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RealtimeToml {
    /// SCHED_FIFO priority 1..=99 for every process of the set (absent or 0: normal
    /// scheduling); `hand`'s own is `hand`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub priority: Option<u8>,
    /// CPUs every process of the set is pinned to (not `hand`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpus: Option<Vec<usize>>,
    /// `mlockall` in every process of the set (not `hand`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lock_memory: Option<bool>,
    /// Where the processes at SCHED_FIFO that name no CPUs of their own run: `split`
    /// (default) or `free`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<Layout>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_gen: Option<RtRequest>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<RtRequest>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_sim: Option<RtRequest>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub servo_bridge: Option<RtRequest>,
    /// `hand`'s own request (its section alone), on the thread polling the recorders while a
    /// set runs; never handed down to the set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand: Option<RtRequest>,
}

/// Where a set's processes at SCHED_FIFO run when their own sections name no CPUs
/// (`realtime.layout`, docs/configuration.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Layout {
    /// The plant side (plant-sim or the servo bridge) on one CPU, reference-gen and the
    /// controllers on another: the last two of `realtime.cpus`, or of the CPUs the set may
    /// use. Within a CPU the chain hands over in yields, across the two a store is seen at
    /// once, and no stage waits for a core behind others that poll (docs/benchmarks.md).
    /// With fewer than two CPUs, as `free`.
    #[default]
    Split,
    /// Wherever the scheduler puts them (within `realtime.cpus`, if given).
    Free,
}

impl Layout {
    pub fn name(self) -> &'static str {
        match self {
            Layout::Split => "split",
            Layout::Free => "free",
        }
    }

    /// The CPU `process` is pinned to out of `pool`, the CPUs the set may use; none for a
    /// process the layout leaves alone or a pool of fewer than two.
    pub fn cpus_of(self, process: ProcessKind, pool: &[usize]) -> Option<Vec<usize>> {
        let [.., plant, chain] = pool else {
            return None;
        };
        match (self, process) {
            (Layout::Free, _) | (_, ProcessKind::Hand) => None,
            (Layout::Split, ProcessKind::ReferenceGen | ProcessKind::Controller) => {
                Some(vec![*chain])
            }
            (Layout::Split, ProcessKind::PlantSim | ProcessKind::ServoBridge) => Some(vec![*plant]),
        }
    }
}

impl std::str::FromStr for Layout {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "split" => Ok(Layout::Split),
            "free" => Ok(Layout::Free),
            _ => Err(format!("unknown layout `{s}`; expected split or free")),
        }
    }
}

/// The processes of a set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ProcessKind {
    ReferenceGen,
    Controller,
    PlantSim,
    ServoBridge,
    /// The operator CLI (its own real-time request, its node name).
    Hand,
}

impl ProcessKind {
    /// The binary's name, as in its log lines and node name.
    pub fn name(self) -> &'static str {
        match self {
            ProcessKind::ReferenceGen => "reference-gen",
            ProcessKind::Controller => "controller",
            ProcessKind::PlantSim => "plant-sim",
            ProcessKind::ServoBridge => "servo-bridge",
            ProcessKind::Hand => "hand",
        }
    }
}

impl std::fmt::Display for ProcessKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl RealtimeToml {
    /// What every process asks unless its own section says otherwise.
    pub fn base(&self) -> RtRequest {
        RtRequest {
            priority: self.priority,
            cpus: self.cpus.clone(),
            lock_memory: self.lock_memory,
        }
    }

    /// The request of one process: the defaults merged with its own section; at SCHED_FIFO
    /// with no CPUs in its own section, pinned as `layout` says (within `realtime.cpus`, or
    /// the CPUs this process may use, which it inherited from `hand`). `hand`'s is its own
    /// section alone: the defaults are the set's processes'.
    pub fn request(&self, process: ProcessKind) -> RtRequest {
        self.request_from(process, None)
    }

    /// As [`Self::request`], the layout picking from `pool` (the CPUs the set may use, read
    /// before this process was pinned) when `realtime.cpus` names none; None: the CPUs the
    /// calling thread may use now.
    pub fn request_from(&self, process: ProcessKind, pool: Option<&[usize]>) -> RtRequest {
        let own = self.own(process);
        if process == ProcessKind::Hand {
            return own.cloned().unwrap_or_default();
        }
        let mut req = self.base().merged(own);
        let own_cpus = own.is_some_and(|o| o.cpus.is_some());
        if !own_cpus && req.priority.is_some_and(|p| p > 0) {
            let pool = match (&self.cpus, pool) {
                (Some(c), _) => c.clone(),
                (None, Some(p)) => p.to_vec(),
                (None, None) => crate::rt::allowed_cpus(),
            };
            if let Some(cpus) = self.layout.unwrap_or_default().cpus_of(process, &pool) {
                req.cpus = Some(cpus);
            }
        }
        req
    }

    /// Whether `layout` chose the CPUs of `process`'s request (for the report of its set-up;
    /// asked before the request is applied, which narrows the CPUs the layout picks from).
    pub fn laid_out(&self, process: ProcessKind) -> bool {
        process != ProcessKind::Hand
            && self.request(process).cpus != self.base().merged(self.own(process)).cpus
    }

    /// The section of one process, if the file has one.
    fn own(&self, process: ProcessKind) -> Option<&RtRequest> {
        match process {
            ProcessKind::ReferenceGen => self.reference_gen.as_ref(),
            ProcessKind::Controller => self.controller.as_ref(),
            ProcessKind::PlantSim => self.plant_sim.as_ref(),
            ProcessKind::ServoBridge => self.servo_bridge.as_ref(),
            ProcessKind::Hand => self.hand.as_ref(),
        }
    }
}

impl RealtimeToml {
    /// Why a set whose controllers and plants poll without sleeping (`controllers` processes
    /// or threads of the one, `plants` of the other) should not: at SCHED_FIFO on no more CPUs than there are of them they starve every
    /// normal task, and the kernel (its fair server; RT throttling before Linux 6.12) then stops
    /// every real-time process for up to 50 ms a second (measured: docs/process-set.md).
    pub fn spin_warning(
        &self,
        controllers: usize,
        plants: usize,
        plant: ProcessKind,
    ) -> Option<String> {
        let mut spinners = 0;
        let mut cpus = std::collections::BTreeSet::new();
        let mut anywhere = false;
        for (kind, n) in [(ProcessKind::Controller, controllers), (plant, plants)] {
            let req = self.request(kind);
            if req.priority.is_some_and(|p| p > 0) {
                spinners += n;
                match req.cpus {
                    Some(c) => cpus.extend(c),
                    None => anywhere = true,
                }
            }
        }
        let n = if anywhere { machine_cpus() } else { cpus.len() };
        (spinners > 0 && spinners >= n).then(|| {
            format!(
                "{spinners} process(es) poll without sleeping at SCHED_FIFO on {n} CPU(s): they starve every normal task, and the kernel then stops every real-time process for up to 50 ms a second; use ipc.wake = \"hybrid\" (realtime), or a CPU per polling process and one more"
            )
        })
    }
}

/// CPUs this machine has (configured, online or not).
fn machine_cpus() -> usize {
    let n = nix::unistd::sysconf(nix::unistd::SysconfVar::_NPROCESSORS_CONF);
    if let Ok(Some(n)) = n.map(|n| n.filter(|n| *n > 0)) {
        n as usize
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }
}

impl RealtimeToml {
    /// Check every request: priorities 0 to 99, CPUs this machine has.
    pub fn validate(&self, p: &mut Problems) {
        let cpus = machine_cpus();
        for (key, req) in [
            ("realtime", Some(self.base())),
            ("realtime.reference_gen", self.reference_gen.clone()),
            ("realtime.controller", self.controller.clone()),
            ("realtime.plant_sim", self.plant_sim.clone()),
            ("realtime.servo_bridge", self.servo_bridge.clone()),
            ("realtime.hand", self.hand.clone()),
        ] {
            let Some(req) = req else { continue };
            if req.priority.is_some_and(|p| p > 99) {
                p.add(
                    format!("{key}.priority"),
                    "must be 0 (normal scheduling) or 1 to 99 (SCHED_FIFO)",
                );
            }
            if let Some(bad) = req
                .cpus
                .as_ref()
                .and_then(|c| c.iter().find(|c| **c >= cpus))
            {
                p.add(
                    format!("{key}.cpus"),
                    format!(
                        "CPU {bad} does not exist: this machine has CPUs 0 to {}",
                        cpus - 1
                    ),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polling_at_sched_fifo_on_too_few_cpus_is_warned_of() {
        let plant = ProcessKind::PlantSim;
        let mut rt = RealtimeToml::default();
        assert_eq!(
            rt.spin_warning(5, 5, plant),
            None,
            "normal scheduling: no warning"
        );
        rt.priority = Some(80);
        rt.cpus = Some(vec![0, 1]);
        let w = rt
            .spin_warning(1, 1, plant)
            .expect("2 polling processes on 2 CPUs");
        assert!(
            w.contains("2 process(es)") && w.contains("on 2 CPU(s)"),
            "{w}"
        );
        rt.cpus = Some(vec![0, 1, 2]);
        let w = rt
            .spin_warning(1, 1, plant)
            .expect("split: each on a CPU of its own, both of them taken");
        assert!(w.contains("on 2 CPU(s)"), "{w}");
        rt.layout = Some(Layout::Free);
        assert_eq!(
            rt.spin_warning(1, 1, plant),
            None,
            "a CPU left for the system"
        );
        // Only the SCHED_FIFO ones count: the plant at normal priority.
        rt.plant_sim = Some(RtRequest {
            priority: Some(0),
            ..RtRequest::default()
        });
        rt.cpus = Some(vec![0]);
        let w = rt
            .spin_warning(1, 1, plant)
            .expect("the controller alone on one CPU");
        assert!(w.contains("1 process(es)"), "{w}");
    }

    #[test]
    fn the_split_layout_pins_the_chain_and_the_plant_side_apart_at_sched_fifo_only() {
        use ProcessKind::*;
        let split = Layout::Split;
        assert_eq!(split.cpus_of(ReferenceGen, &[0, 1]), Some(vec![1]));
        assert_eq!(split.cpus_of(Controller, &[0, 1]), Some(vec![1]));
        assert_eq!(split.cpus_of(PlantSim, &[0, 1]), Some(vec![0]));
        assert_eq!(split.cpus_of(ServoBridge, &[0, 2, 5, 7]), Some(vec![5]));
        assert_eq!(split.cpus_of(Controller, &[0, 2, 5, 7]), Some(vec![7]));
        assert_eq!(split.cpus_of(Hand, &[0, 1]), None, "hand is left alone");
        assert_eq!(split.cpus_of(Controller, &[3]), None, "one CPU: free");
        assert_eq!(split.cpus_of(Controller, &[]), None);
        assert_eq!(Layout::Free.cpus_of(Controller, &[0, 1]), None);
        // Within realtime.cpus, at SCHED_FIFO only, a process's own CPUs first.
        let mut rt = RealtimeToml {
            cpus: Some(vec![2, 3, 4]),
            ..RealtimeToml::default()
        };
        assert_eq!(rt.request(Controller).cpus, Some(vec![2, 3, 4]), "no FIFO");
        rt.priority = Some(80);
        assert_eq!(rt.request(Controller).cpus, Some(vec![4]));
        assert_eq!(rt.request(PlantSim).cpus, Some(vec![3]));
        assert!(rt.laid_out(PlantSim) && !rt.laid_out(Hand));
        assert_eq!(
            rt.request(Hand),
            RtRequest::default(),
            "hand: its own section alone"
        );
        rt.hand = Some(RtRequest {
            priority: Some(5),
            ..RtRequest::default()
        });
        assert_eq!(
            (rt.request(Hand).priority, rt.request(Hand).cpus),
            (Some(5), None)
        );
        rt.plant_sim = Some(RtRequest {
            cpus: Some(vec![2]),
            ..RtRequest::default()
        });
        assert_eq!(rt.request(PlantSim).cpus, Some(vec![2]), "its own section");
        assert!(!rt.laid_out(PlantSim));
        rt.controller = Some(RtRequest {
            priority: Some(0),
            ..RtRequest::default()
        });
        assert_eq!(rt.request(Controller).cpus, Some(vec![2, 3, 4]), "normal");
        rt.layout = Some(Layout::Free);
        assert_eq!(rt.request(ReferenceGen).cpus, Some(vec![2, 3, 4]));
        assert_eq!("split".parse::<Layout>(), Ok(Layout::Split));
        assert!("fast".parse::<Layout>().is_err());
    }
}
