//! What the monitor knows: the last seconds of every stream, fed sample by sample (live, or from
//! a recording in tests).

use std::collections::VecDeque;

use shared::model::MAX_JOINTS;
use shared::msg::{CommandSample, ReferenceSample, ServoSample, Stamp, StateSample};

/// Seconds of history the charts show.
pub const WINDOW_S: f64 = 5.0;
/// Points kept per series (decimated to stay light).
const MAX_POINTS: usize = 2000;

/// The servo bridge's newest frame.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct ServoView {
    pub frames: u64,
    /// What the outputs were doing.
    pub output: shared::msg::OutputState,
    /// (channel, µs) of the newest frame.
    pub pulses: Vec<(u32, f64)>,
    /// Beside each pulse: how far its asked pulse lay past the channel's limits (µs; 0 not
    /// clipped).
    pub excess: Vec<f64>,
    /// Frames so far with a clipped channel.
    pub clipped_frames: u64,
    /// Serial write and flush of the newest frame that reached the port (µs).
    pub write_us: Option<f64>,
    pub serial_failures: u64,
}

#[derive(Debug, Default)]
pub struct MonitorState {
    /// The newest frame of the servo bridge (runs with it).
    pub servo: Option<ServoView>,
    /// `source` of the newest state (simulated, estimated, measured).
    pub state_source: Option<shared::msg::Source>,
    pub joints: usize,
    /// (t, desired angle, deg) and (t, actual angle, deg) per joint.
    pub desired: [VecDeque<(f64, f64)>; MAX_JOINTS],
    pub actual: [VecDeque<(f64, f64)>; MAX_JOINTS],
    /// (t, z − q in deg) per joint, from states joined with the reference at the same period.
    pub error: [VecDeque<(f64, f64)>; MAX_JOINTS],
    /// (t, µs): controller step time, end-to-end latency, reference-gen jitter.
    pub step_us: VecDeque<(f64, f64)>,
    pub e2e_us: VecDeque<(f64, f64)>,
    pub jitter_us: VecDeque<(f64, f64)>,
    pub reference_misses: u64,
    pub controller_misses: u64,
    pub lost_by_chain: u64,
    pub lost_by_monitor: u64,
    pub samples: u64,
    pub last_t: f64,
    /// z and the deadline (0: none) of recent periods, to join with states.
    recent_z: VecDeque<(u64, [f64; MAX_JOINTS], u64)>,
    /// Stride of decimation (1 = every sample).
    stride: u64,
}

fn push(q: &mut VecDeque<(f64, f64)>, p: (f64, f64)) {
    if q.back().is_some_and(|b| p.0 < b.0) {
        q.clear(); // time went backwards: a new run
    }
    q.push_back(p);
    while q.len() > MAX_POINTS || q.front().is_some_and(|f| p.0 - f.0 > WINDOW_S) {
        q.pop_front();
    }
}

impl MonitorState {
    pub fn new(period_hint: f64) -> Self {
        // Keep about MAX_POINTS points over the window.
        let per_window = (WINDOW_S / period_hint.max(1e-6)) as u64;
        MonitorState {
            stride: (per_window / MAX_POINTS as u64).max(1),
            ..Default::default()
        }
    }

    fn keep(&self, k: u64) -> bool {
        k.is_multiple_of(self.stride)
    }

    pub fn on_reference(&mut self, stamp: &Stamp, r: &ReferenceSample) {
        self.samples += 1;
        self.joints = r.joints as usize;
        self.reference_misses = r.deadline_misses;
        self.last_t = self.last_t.max(r.t);
        let z = r.preview[0].q;
        self.recent_z.push_back((r.k, z, r.scheduled_ns));
        while self.recent_z.len() > 64 {
            self.recent_z.pop_front();
        }
        if r.scheduled_ns != 0 {
            // Negative for a reference sent ahead of its deadline (`ipc.lead`).
            let signed = stamp.published_ns as f64 - r.scheduled_ns as f64;
            push(&mut self.jitter_us, (r.t, signed / 1e3));
        }
        if self.keep(r.k) {
            let n = self.joints.min(MAX_JOINTS);
            for (series, zj) in self.desired.iter_mut().zip(z).take(n) {
                push(series, (r.t, zj.to_degrees()));
            }
        }
    }

    pub fn on_state(&mut self, stamp: &Stamp, s: &StateSample) {
        self.samples += 1;
        self.joints = s.joints as usize;
        self.state_source = Some(s.source);
        // From the deadline of the period answered at the earliest (a reference sent ahead).
        let due = self
            .recent_z
            .iter()
            .rev()
            .find(|(k, _, _)| k + 1 == s.k)
            .map_or(0, |(_, _, d)| *d);
        let from = s.origin_ns.max(due);
        if s.origin_ns != 0 && stamp.published_ns >= from {
            push(
                &mut self.e2e_us,
                (s.t, (stamp.published_ns - from) as f64 / 1e3),
            );
        }
        if !self.keep(s.k) {
            return;
        }
        let z = self
            .recent_z
            .iter()
            .rev()
            .find(|(k, _, _)| *k == s.k)
            .map(|(_, z, _)| *z);
        for j in 0..self.joints.min(MAX_JOINTS) {
            push(&mut self.actual[j], (s.t, s.q[j].to_degrees()));
            if let Some(z) = z {
                push(&mut self.error[j], (s.t, (z[j] - s.q[j]).to_degrees()));
            }
        }
    }

    /// Make every series one contiguous slice (before drawing).
    pub fn compact(&mut self) {
        for j in 0..MAX_JOINTS {
            self.desired[j].make_contiguous();
            self.actual[j].make_contiguous();
            self.error[j].make_contiguous();
        }
        self.step_us.make_contiguous();
        self.e2e_us.make_contiguous();
        self.jitter_us.make_contiguous();
    }

    pub fn on_servo(&mut self, _stamp: &Stamp, s: &ServoSample) {
        self.samples += 1;
        let v = self.servo.get_or_insert_with(ServoView::default);
        v.frames = s.frame + 1;
        v.output = s.output;
        v.serial_failures = s.serial_failures;
        v.pulses.clear();
        v.pulses.extend(
            s.used_channels()
                .iter()
                .copied()
                .zip(s.used_pulses().iter().copied()),
        );
        let used = s.used_pulses().len();
        v.excess.clear();
        v.excess.extend_from_slice(&s.excess_us[..used]);
        v.clipped_frames += v.excess.iter().any(|e| *e != 0.0) as u64;
        if s.write_done_ns != 0 && s.write_done_ns >= s.write_started_ns {
            v.write_us = Some((s.write_done_ns - s.write_started_ns) as f64 / 1e3);
        }
    }

    pub fn on_command(&mut self, _stamp: &Stamp, c: &CommandSample) {
        self.samples += 1;
        self.controller_misses = c.deadline_misses;
        self.lost_by_chain = c.references_lost + c.states_lost;
        push(&mut self.step_us, (c.t, c.solve_ns as f64 / 1e3));
    }
}
