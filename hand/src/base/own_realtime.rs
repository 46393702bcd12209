//! `[realtime.hand]`: `hand`'s own real-time request (docs/configuration.md). It is applied to
//! the thread that polls the recorders when a set starts; every child `hand` starts gets back
//! what `hand` itself was started with before it runs (its scheduling and CPUs; memory locks
//! are never inherited), so a child takes only its own request, and so do the threads `hand`
//! starts for itself after it (the echo of a child's standard error).

use std::sync::OnceLock;

use nix::sched::{sched_getaffinity, sched_setaffinity, CpuSet};
use nix::unistd::Pid;
use shared::config::RealtimeToml;

/// What `hand` ran with before it first applied its own request.
struct Started {
    policy: libc::c_int,
    param: libc::sched_param,
    cpus: Option<CpuSet>,
}

static STARTED: OnceLock<Started> = OnceLock::new();

impl Started {
    fn now() -> Started {
        // SAFETY: sched_getscheduler and sched_getparam only read the calling thread's
        // scheduling into the value given.
        let (policy, param) = unsafe {
            let mut param: libc::sched_param = std::mem::zeroed();
            let policy = libc::sched_getscheduler(0);
            if policy < 0 || libc::sched_getparam(0, &mut param) != 0 {
                (libc::SCHED_OTHER, std::mem::zeroed())
            } else {
                (policy, param)
            }
        };
        Started {
            policy,
            param,
            cpus: sched_getaffinity(Pid::from_raw(0)).ok(),
        }
    }

    /// Back to this scheduling and these CPUs (async-signal-safe: two system calls on values
    /// already in memory, nothing allocated).
    fn restore(&self) {
        // SAFETY: sched_setscheduler reads the parameter given, for the calling thread.
        unsafe {
            libc::sched_setscheduler(0, self.policy, &self.param);
        }
        if let Some(cpus) = &self.cpus {
            let _ = sched_setaffinity(Pid::from_raw(0), cpus);
        }
    }
}

/// `hand`'s own request in force on the thread that applied it; dropped (on every way out),
/// that thread returns to what `hand` was started with.
#[must_use = "the request is undone when this is dropped"]
pub struct Applied(());

impl Drop for Applied {
    fn drop(&mut self) {
        restore_started();
    }
}

/// Apply `realtime.hand` (that section alone: the defaults above it are the set's) to the
/// calling thread and print its report line; without the section nothing is applied or
/// printed.
pub fn apply(rt: &RealtimeToml) -> Applied {
    if rt.hand.is_some() {
        STARTED.get_or_init(Started::now);
        let req = rt.request(shared::config::ProcessKind::Hand);
        eprintln!("{}", shared::rt::apply("hand", &req).line);
    }
    Applied(())
}

/// What `hand` was started with, for the calling thread: a child between fork and exec, or a
/// thread `hand` starts. Nothing when `hand` never applied a request of its own.
/// Async-signal-safe (it allocates nothing and takes no lock).
pub fn restore_started() {
    if let Some(s) = STARTED.get() {
        s.restore();
    }
}
