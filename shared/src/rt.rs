//! Real-time setup of a process, applied once at start (docs/architecture.md §3, issue "hand bench"):
//! SCHED_FIFO priority (thread-priority), CPU affinity and `mlockall`. Each request is tried
//! independently; what was granted is read back from the kernel and reported in one line, and a
//! refusal (no privilege) degrades to normal scheduling with a warning instead of failing.

use nix::sched::{sched_getaffinity, sched_setaffinity, CpuSet};
use nix::sys::mman::{mlockall, MlockAllFlags};
use nix::unistd::Pid;
use serde::{Deserialize, Serialize};
use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ThreadPriority,
    ThreadPriorityValue, ThreadSchedulePolicy,
};

/// What one process asks for.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RtRequest {
    /// SCHED_FIFO priority 1..=99 (absent or 0: normal scheduling).
    #[serde(default)]
    pub priority: Option<u8>,
    /// CPUs to pin the process to (absent: any).
    #[serde(default)]
    pub cpus: Option<Vec<usize>>,
    /// Lock all current and future memory (`mlockall`).
    #[serde(default)]
    pub lock_memory: Option<bool>,
}

impl RtRequest {
    /// `self` with the fields `over` sets replaced.
    pub fn merged(&self, over: Option<&RtRequest>) -> RtRequest {
        match over {
            None => self.clone(),
            Some(o) => RtRequest {
                priority: o.priority.or(self.priority),
                cpus: o.cpus.clone().or_else(|| self.cpus.clone()),
                lock_memory: o.lock_memory.or(self.lock_memory),
            },
        }
    }
}

/// What was granted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RtOutcome {
    /// "SCHED_FIFO 80", "SCHED_OTHER", …, as the kernel reports after the request.
    pub scheduling: String,
    pub fifo_granted: bool,
    /// CPUs the process may run on after the request.
    pub cpus: Vec<usize>,
    pub memory_locked: bool,
    /// One line per refusal: what was asked and why it was not granted.
    pub warnings: Vec<String>,
    /// The one-line report.
    pub line: String,
}

fn errno_text(code: i32) -> String {
    std::io::Error::from_raw_os_error(code).to_string()
}

fn current_policy() -> (String, bool) {
    match thread_priority::unix::thread_schedule_policy_param(thread_native_id()) {
        Ok((ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo), p)) => {
            (format!("SCHED_FIFO {}", p.sched_priority), true)
        }
        Ok((ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::RoundRobin), p)) => {
            (format!("SCHED_RR {}", p.sched_priority), false)
        }
        Ok((ThreadSchedulePolicy::Normal(p), _)) => {
            (format!("SCHED_{}", format!("{p:?}").to_uppercase()), false)
        }
        Ok((p, _)) => (format!("policy {p:?}"), false),
        Err(_) => ("unknown".into(), false),
    }
}

/// Whether the calling thread runs at SCHED_FIFO.
pub fn is_fifo() -> bool {
    current_policy().1
}

/// The CPUs the calling thread may run on (empty if the kernel does not say).
pub fn allowed_cpus() -> Vec<usize> {
    match sched_getaffinity(Pid::from_raw(0)) {
        Ok(set) => (0..CpuSet::count())
            .filter(|c| set.is_set(*c).unwrap_or(false))
            .collect(),
        Err(_) => Vec::new(),
    }
}

/// SCHED_FIFO at priority `p` for the calling thread; the warning if it is refused.
fn set_fifo(p: u8) -> Result<(), String> {
    let prio = ThreadPriorityValue::try_from(p);
    let result = match prio {
        Ok(v) => set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Crossplatform(v),
            ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
        ),
        Err(_) => Err(thread_priority::Error::Priority("priority must be 1 to 99")),
    };
    if let Err(e) = result {
        let why = match e {
            thread_priority::Error::OS(code) => errno_text(code),
            other => format!("{other:?}"),
        };
        return Err(format!(
            "SCHED_FIFO {p} not granted ({why}); needs root, CAP_SYS_NICE or an rtprio limit"
        ));
    }
    Ok(())
}

/// Leave real-time scheduling for the calling thread once its periodic loop is over: the
/// teardown (lingering, iceoryx2's clean-up, flushing the log) then never competes at
/// SCHED_FIFO with the other processes' loops nor starves the supervisor and the signal
/// thread. Nothing happens to a thread that was not real-time.
pub fn leave() {
    use thread_priority::NormalThreadSchedulePolicy;
    let is_fifo = thread_priority::thread_schedule_policy()
        .is_ok_and(|p| matches!(p, ThreadSchedulePolicy::Realtime(_)));
    if is_fifo {
        let _ = set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Min,
            ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other),
        );
    }
}

/// Leaves real-time scheduling ([`leave`]) when dropped: declared after a process's services,
/// it goes before them on every way out of the function, so their teardown runs at normal
/// priority.
pub struct LeaveOnDrop;

impl Drop for LeaveOnDrop {
    fn drop(&mut self) {
        leave();
    }
}

/// Pin the calling thread (only it, and the threads it starts after) to `cpus`; the warning
/// if the kernel refuses. [`allowed_cpus`] then tells what was granted.
pub fn pin_thread(cpus: &[usize]) -> Result<(), String> {
    let mut set = CpuSet::new();
    for c in cpus {
        // A CPU beyond the set's size is left out; the report lists the CPUs granted.
        let _ = set.set(*c);
    }
    sched_setaffinity(Pid::from_raw(0), &set)
        .map_err(|e| format!("CPUs {cpus:?} not granted ({})", e.desc()))
}

/// Apply `req` to the calling process (its main thread) and report.
pub fn apply(process: &str, req: &RtRequest) -> RtOutcome {
    let mut warnings = Vec::new();
    let mut asked = Vec::new();
    if let Some(p) = req.priority.filter(|p| *p > 0) {
        asked.push(format!("SCHED_FIFO {p}"));
        if let Err(w) = set_fifo(p) {
            warnings.push(w);
        }
    }
    if let Some(cpus) = req.cpus.as_ref().filter(|c| !c.is_empty()) {
        asked.push(format!("CPUs {cpus:?}"));
        if let Err(w) = pin_thread(cpus) {
            warnings.push(w);
        }
    }
    let mut memory_locked = false;
    if req.lock_memory == Some(true) {
        asked.push("mlockall".into());
        match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
            Ok(()) => memory_locked = true,
            Err(e) => warnings.push(format!(
                "mlockall not granted ({}); needs root, CAP_IPC_LOCK or a memlock limit",
                e.desc()
            )),
        }
    }
    let (scheduling, fifo_granted) = current_policy();
    let cpus = allowed_cpus();
    let asked_text = if asked.is_empty() {
        "nothing asked".to_string()
    } else {
        format!("asked {}", asked.join(", "))
    };
    let mut line = format!(
        "{process}: real-time: {asked_text}; running {scheduling} on CPUs {cpus:?}, memory {}",
        if memory_locked {
            "locked"
        } else {
            "not locked"
        }
    );
    for w in &warnings {
        line += &format!("; warning: {w}");
    }
    RtOutcome {
        scheduling,
        fifo_granted,
        cpus,
        memory_locked,
        warnings,
        line,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_asked_changes_nothing() {
        let before = current_policy();
        let out = apply("test", &RtRequest::default());
        assert_eq!(out.scheduling, before.0);
        assert!(out.warnings.is_empty());
        assert!(out.line.contains("nothing asked"));
        assert!(!out.cpus.is_empty());
    }

    #[test]
    fn a_refused_request_degrades_with_a_warning() {
        // CPU 1000 does not exist: the request is refused, the process keeps running.
        let out = apply(
            "test",
            &RtRequest {
                priority: None,
                cpus: Some(vec![1000]),
                lock_memory: None,
            },
        );
        assert_eq!(out.warnings.len(), 1, "{}", out.line);
        assert!(
            out.line.contains("warning: CPUs [1000] not granted"),
            "{}",
            out.line
        );
        assert!(!out.cpus.is_empty());
    }

    #[test]
    fn merge_takes_the_override_field_by_field() {
        let base = RtRequest {
            priority: Some(70),
            cpus: Some(vec![0]),
            lock_memory: Some(true),
        };
        let over = RtRequest {
            priority: Some(90),
            cpus: None,
            lock_memory: None,
        };
        let m = base.merged(Some(&over));
        assert_eq!(
            (m.priority, m.cpus, m.lock_memory),
            (Some(90), Some(vec![0]), Some(true))
        );
    }
}
