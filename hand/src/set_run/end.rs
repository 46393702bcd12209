//! How a run of the set ended, and what that makes of it: success, or the failure that says why.

use std::process::ExitStatus;

use anyhow::anyhow;
use shared::process::ProcessKind;

use crate::base::failure::{runtime, usage, Failure};
use crate::bridge_watch;
use crate::report::Report;
use crate::supervise::{describe, Member, ProcessSet};

/// How a process run ended.
pub enum End {
    Complete,
    Interrupted,
    /// A child ended and was not restarted (why not, when the policy would restart).
    ChildDied(Member, ExitStatus, String),
    Stalled(f64),
    /// No frame from the servo bridge for this long (s): killed, the safe frame written.
    BridgeHung(f64),
    /// A stream (service name) published by a process outside the set (PID), and the samples
    /// of outside processes dropped by then.
    Foreign(String, u32, u64),
}

/// The outcome of a run from how it ended and how its processes exited.
pub fn conclude(
    end: End,
    reports: Vec<Report>,
    statuses: &[(Member, ExitStatus)],
    last_words: &[String],
    set: &mut ProcessSet,
    max_untracked: f64,
) -> Result<Vec<Report>, Failure> {
    match end {
        End::Complete => completed(reports, statuses, set, max_untracked),
        End::Interrupted => {
            let st: Vec<String> = statuses
                .iter()
                .map(|(n, s)| format!("{n} {}", describe(s)))
                .collect();
            Err(crate::base::failure::Failure::Interrupted(anyhow!(
                "interrupted; stopped the process set ({})",
                st.join(", ")
            )))
        }
        End::ChildDied(name, status, why) => {
            let mut msg = format!(
                "{name} {} during the run; stopped the others",
                describe(&status)
            );
            if !why.is_empty() {
                msg += &format!(" (not restarted: {why})");
            }
            if !last_words.is_empty() {
                msg += &format!("\n{name}'s last words:\n  {}", last_words.join("\n  "));
            }
            // A child that refused its configuration (exit 2, e.g. a serial port that does not
            // open) makes the run a configuration error too.
            if status.code() == Some(2) {
                Err(usage(anyhow!(msg)))
            } else {
                Err(runtime(anyhow!(msg)))
            }
        }
        End::Stalled(s) => Err(runtime(anyhow!(
            "the run stalled: no sample for {s:.1} s; stopped the process set"
        ))),
        End::BridgeHung(s) => Err(runtime(anyhow!(
            "the servo bridge wrote no frame for {:.0} ms (servo.watchdog): hand killed it, \
             wrote the safe frame to the board itself and stopped the set",
            s * 1e3
        ))),
        End::Foreign(stream, pid, dropped) => Err(runtime(anyhow!(
            "{stream} is published by PID {pid}, a process outside this set (it took the \
             publisher slot, e.g. while a member restarted): hand stopped the set; the \
             samples of that process are not recorded ({dropped} dropped by then)"
        ))),
    }
}

/// A run that completed: a success unless a process failed, steps failed or the outputs were
/// not tracking for too much of it.
fn completed(
    reports: Vec<Report>,
    statuses: &[(Member, ExitStatus)],
    set: &mut ProcessSet,
    max_untracked: f64,
) -> Result<Vec<Report>, Failure> {
    // A controller whose steps failed exits 1 for that reason: the run says why.
    let failed: usize = reports.iter().map(|r| r.failed_steps).sum();
    let bad: Vec<String> = statuses
        .iter()
        .filter(|(k, s)| {
            let explained = failed > 0 && k.kind == ProcessKind::Controller && s.code() == Some(1);
            !(s.success() || explained)
        })
        .map(|(n, s)| {
            let words = set.last_words(n);
            format!(
                "{n} {}; its last words:\n  {}",
                describe(s),
                words.join("\n  ")
            )
        })
        .collect();
    let mut problems = bridge_watch::untracked(&reports, max_untracked);
    if failed > 0 {
        problems.push(format!("{failed} controller steps failed"));
    }
    if !bad.is_empty() {
        problems.push(format!("the run completed but {}", bad.join("\n")));
    }
    if !problems.is_empty() {
        return Err(runtime(anyhow!(problems.join("; "))));
    }
    Ok(reports)
}
