//! The restart policy of a run (`[supervise]`): which failed process is started again, within
//! what budget, and the record of every restart for the report.

use std::collections::VecDeque;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use shared::config::{Config, Mode, Restart};
use shared::ipc::Stream;
use shared::process::ProcessKind;

use crate::report::RestartRecord;
use crate::supervise::{describe, Member};

/// What to do about a process that ended during the run.
pub enum Decision {
    Restart,
    /// End the run; why no restart (empty when the policy is `never`).
    End(String),
}

pub struct Restarts {
    policy: Restart,
    mode: Mode,
    budget: usize,
    recent: VecDeque<Instant>,
    pub records: Vec<RestartRecord>,
    /// The restart waiting for its stream: record index, stream, end (CLOCK_MONOTONIC ns).
    waiting: Vec<(usize, Stream, Option<String>, u64)>,
}

/// The stream a restartable process publishes.
fn stream_of(kind: ProcessKind) -> Option<Stream> {
    match kind {
        ProcessKind::Controller => Some(Stream::Command),
        ProcessKind::ServoBridge => Some(Stream::State),
        _ => None,
    }
}

impl Restarts {
    pub fn new(cfg: &Config) -> Self {
        Restarts {
            policy: cfg.supervise.restart,
            mode: cfg.mode,
            budget: cfg.supervise.max_restarts_per_minute as usize,
            recent: VecDeque::new(),
            records: Vec::new(),
            waiting: Vec::new(),
        }
    }

    /// Whether `kind`, ended with `status`, is started again.
    pub fn decide(&mut self, member: &Member, status: &ExitStatus) -> Decision {
        let kind = member.kind;
        if self.policy == Restart::Never || status.success() {
            return Decision::End(String::new());
        }
        if stream_of(kind).is_none() {
            return Decision::End(format!("{kind} is never restarted"));
        }
        if self.mode == Mode::Lockstep {
            return Decision::End("nothing is restarted in lockstep".into());
        }
        if status.code() == Some(2) {
            return Decision::End("it refused its configuration (exit 2)".into());
        }
        let minute = Duration::from_secs(60);
        while self.recent.front().is_some_and(|t| t.elapsed() > minute) {
            self.recent.pop_front();
        }
        if self.recent.len() >= self.budget {
            return Decision::End(format!(
                "the restart budget ({} per minute, supervise.max_restarts_per_minute) is spent",
                self.budget
            ));
        }
        Decision::Restart
    }

    /// A restart made: `kind` ended with `status` at `at_s` into the run, now runs as `pid`.
    pub fn record(&mut self, member: &Member, status: &ExitStatus, at_s: f64, pid: u32) {
        self.recent.push_back(Instant::now());
        if let Some(stream) = stream_of(member.kind) {
            let ended_ns = shared::clock::monotonic_ns();
            let finger = member.finger.clone();
            self.waiting
                .push((self.records.len(), stream, finger, ended_ns));
        }
        self.records.push(RestartRecord {
            process: member.to_string(),
            at_s,
            ended: describe(status),
            pid,
            down_s: None,
        });
    }

    /// Close the restarts whose stream has a sample published after their end
    /// (`published(stream)`: the publish stamp of the stream's newest sample).
    pub fn watch(&mut self, published: impl Fn(Option<&str>, Stream) -> Option<u64>) {
        let records = &mut self.records;
        self.waiting.retain(|(i, stream, finger, ended)| {
            match published(finger.as_deref(), *stream) {
                Some(p) if p > *ended => {
                    records[*i].down_s = Some((p - ended) as f64 / 1e9);
                    false
                }
                _ => true,
            }
        });
    }
}
