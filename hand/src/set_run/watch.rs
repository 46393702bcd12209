//! Watching a running set: recording, restarting what failed (the policy permitting), and
//! ending on completion, interruption, a death, a stall, a hung bridge or a foreign publisher.

use std::process::ExitStatus;
use std::time::{Duration, Instant};

use shared::config::{Config, Hand};
use shared::process::{ProcessKind, Resume};

use super::end::End;
use super::poll_all;
use crate::base::failure::{runtime, Failure};
use crate::base::signal::interrupted;
use crate::bridge_watch;
use crate::memory::MemoryWatch;
use crate::recorder::Recorder;
use crate::restart::{Decision, Restarts};
use crate::supervise::{describe, Member, ProcessSet};

/// When the memory of a set is first taken: once it is warm (5 % of the run, 0.5 to 10 s).
fn warm_after(cfg: &Config) -> Duration {
    Duration::from_secs_f64((cfg.duration * 0.05).clamp(0.5, 10.0))
}

/// What a run's watch looks after besides the recorder.
pub struct Watched<'a> {
    /// The PIDs of the set's processes, past and present: only their samples are recorded.
    pub members: Vec<u32>,
    pub hand: &'a Hand,
    pub set: &'a mut ProcessSet,
    pub memory: &'a mut MemoryWatch,
    pub restarts: &'a mut Restarts,
    /// The bridge's serial port (runs with the servo bridge).
    pub port: Option<&'a str>,
    /// When the bridge was last (re)started (CLOCK_MONOTONIC ns).
    pub bridge_started_ns: u64,
}

/// A child ended: restart it (the bridge's outputs made safe first, and started from
/// `resume`, the last state of each finger) or end the run.
fn ended(
    w: &mut Watched,
    (name, status): (Member, ExitStatus),
    at_s: f64,
    resume: Vec<Resume>,
) -> Result<Option<End>, Failure> {
    match w.restarts.decide(&name, &status) {
        Decision::End(why) => Ok(Some(End::ChildDied(name, status, why))),
        Decision::Restart => {
            eprintln!(
                "hand: {name} {} at {at_s:.3} s; restarting it",
                describe(&status)
            );
            if let (ProcessKind::ServoBridge, Some(port)) = (name.kind, w.port) {
                bridge_watch::safe_on_the_wire(w.hand, port);
            }
            let pid = w
                .set
                .restart(&name, |args| args.resume = resume)
                .map_err(runtime)?;
            if name.kind == ProcessKind::ServoBridge {
                w.bridge_started_ns = shared::clock::monotonic_ns();
            }
            w.restarts.record(&name, &status, at_s, pid);
            w.members.push(pid);
            Ok(None)
        }
    }
}

/// Each finger's last recorded state, for a restarted bridge to go on from.
fn last_states(hand: &Hand, recorders: &[Recorder]) -> Vec<Resume> {
    hand.fingers
        .iter()
        .zip(recorders)
        .filter_map(|(cfg, r)| {
            let s = r.last_state()?;
            let n = cfg.joints();
            let finite = s.q[..n].iter().chain(&s.qd[..n]).all(|x| x.is_finite());
            finite.then(|| Resume {
                finger: cfg.finger_name.clone(),
                q: s.q[..n].to_vec(),
                qd: s.qd[..n].to_vec(),
            })
        })
        .collect()
}

/// The memory of the set, taken once it is warm.
fn take_memory(w: &mut Watched) {
    let children: Vec<(String, u32)> = w
        .set
        .pids()
        .into_iter()
        .map(|(k, p)| (k.to_string(), p))
        .collect();
    w.memory.snapshot_start(&children);
}

/// Record until every finger's last period's command, an interruption, a child that ended
/// and was not restarted, or a stall; take the set's memory once it is warm.
pub fn watch(hand: &Hand, recorders: &mut [Recorder], w: &mut Watched) -> Result<End, Failure> {
    let cfg = &hand.fingers[0];
    let periods = cfg.steps() + 1;
    let last = cfg.steps() as u64;
    let mut progress = crate::progress::Progress::new(cfg.duration > 1.0, periods as u64);
    let mut last_activity = Instant::now();
    let mut seen = 0u64;
    let stall_after = cfg.peer_timeout + 5.0 + 20.0 * cfg.period;
    let started = Instant::now();
    let end = loop {
        if !w.memory.started() && started.elapsed() >= warm_after(cfg) {
            take_memory(w);
        }
        if let Err(e) = poll_all(recorders, Duration::from_millis(10)) {
            w.set.stop(Duration::from_millis(700));
            return Err(runtime(e));
        }
        let samples: u64 = recorders.iter().map(|r| r.samples).sum();
        if samples != seen {
            seen = samples;
            last_activity = Instant::now();
        }
        let done = |r: &Recorder| r.last_command_k().map_or(0, |k| k + 1);
        let k = recorders.iter().map(done).min().unwrap_or(0);
        progress.update(k, || {
            let st: Vec<_> = recorders.iter().flat_map(|r| r.stats()).collect();
            let lost: u64 = st.iter().map(|s| s.lost + s.lost_by_consumer).sum();
            let misses: u64 = st.iter().map(|s| s.deadline_misses).sum();
            format!(", deadline misses {misses}, samples lost {lost}")
        });
        if recorders.iter().all(|r| r.last_command_k() == Some(last)) {
            break End::Complete;
        }
        if interrupted() {
            break End::Interrupted;
        }
        if let Some((stream, pid)) = recorders
            .iter()
            .find_map(|r| r.foreign_publisher(&w.members))
        {
            let dropped = recorders.iter().map(Recorder::foreign).sum();
            break End::Foreign(stream, pid, dropped);
        }
        if let Some(child) = w.set.ended() {
            let at = started.elapsed().as_secs_f64();
            let resume = match child.0.kind {
                ProcessKind::ServoBridge => last_states(hand, recorders),
                _ => Vec::new(),
            };
            if let Some(end) = ended(w, child, at, resume)? {
                break end;
            }
            for r in recorders.iter_mut() {
                r.trust_only(&w.members);
            }
        }
        w.restarts.watch(|finger, s| {
            let i = finger.and_then(|f| hand.fingers.iter().position(|c| c.finger_name == f));
            recorders[i.unwrap_or(0)].last_published(s)
        });
        if let Some(gap) = w
            .port
            .and_then(|_| bridge_watch::silent(hand, recorders, w.bridge_started_ns))
        {
            break End::BridgeHung(gap);
        }
        if last_activity.elapsed().as_secs_f64() > stall_after {
            break End::Stalled(last_activity.elapsed().as_secs_f64());
        }
    };
    progress.finish();
    Ok(end)
}
