//! The recorder's per-stream counts and its latency stages.

use crate::latency::Stage;
use serde::Serialize;
use shared::msg::ServoSample;

/// Per-stream counts for the summary.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StreamStats {
    pub stream: String,
    /// Samples the publisher sent (its last sequence number + 1).
    pub sent: u64,
    /// Samples the recorder received, and sequence gaps it saw.
    pub received: u64,
    pub lost: u64,
    /// Samples the chain's consumer of this stream missed (sequence gaps).
    pub lost_by_consumer: u64,
    /// Samples the chain's consumer rejected (non-finite, out of range, stale, repeated or
    /// out of order).
    pub rejected_by_consumer: u64,
    /// Deadline misses of the producer (realtime mode).
    pub deadline_misses: u64,
}

/// Indices of the latency stages.
pub mod stage {
    pub const REF_TO_CONTROLLER: usize = 0;
    pub const CONTROLLER_STEP: usize = 1;
    pub const CONTROLLER_TOTAL: usize = 2;
    pub const CONTROLLER_BESIDES: usize = 3;
    pub const COMMAND_TO_PLANT: usize = 4;
    pub const PLANT: usize = 5;
    pub const END_TO_END: usize = 6;
    pub const DEADLINE_TO_PLANT: usize = 7;
    pub const JITTER: usize = 8;
    pub const SERIAL_WRITE: usize = 9;
}

pub(super) fn stages() -> Vec<Stage> {
    vec![
        Stage::new(
            "reference → controller",
            "reference published until the controller received it",
        ),
        Stage::new(
            "controller step",
            "the SDRE step alone (model, Riccati, Lyapunov, exponentials, g)",
        ),
        Stage::new(
            "controller total",
            "reference received until the command was published",
        ),
        Stage::new(
            "controller, not the step",
            "controller total less the step: the state's receipt and checks, the command's loan, fill and publication, the loop's bookkeeping",
        ),
        Stage::new(
            "command → plant",
            "command published until the plant (or bridge) received it",
        ),
        Stage::new(
            "plant",
            "command received until the plant published the next state",
        ),
        Stage::new(
            "end to end",
            "reference published until the state answering it was published",
        ),
        Stage::new(
            "deadline → plant",
            "the reference's absolute deadline until the state answering it was published (realtime): reference-gen's jitter, the fingers served before this one, and end to end",
        ),
        Stage::new(
            "reference-gen jitter",
            "reference published after its absolute deadline (realtime)",
        ),
        Stage::new(
            "bridge serial write",
            "one servo frame written and flushed to the serial port (servo bridge)",
        ),
    ]
}

/// One channel's written frames whose pulse was clipped at a limit, and the largest excess.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChannelClip {
    pub channel: u32,
    pub at_min: u64,
    pub at_max: u64,
    /// The largest |excess| of the asked pulse over the limit (µs).
    pub largest_us: f64,
}

/// Frames of each output state, and frames that never reached the board.
#[derive(Debug, Clone, Copy, Default)]
pub struct OutputCounts {
    /// Per channel of the frames (in their order), the clipped frames that were written.
    pub clip: [ChannelClip; shared::msg::MAX_CHANNELS],
    pub track: u64,
    pub hold: u64,
    pub safe: u64,
    pub frames: u64,
    pub not_written: u64,
    /// Tracking frames among those not written (the board kept an older pulse).
    pub track_not_written: u64,
    /// Publish stamps of the first and the newest frame (CLOCK_MONOTONIC ns; 0 before any).
    pub first_ns: u64,
    pub last_ns: u64,
}

impl OutputCounts {
    pub(super) fn add(&mut self, s: &ServoSample, published_ns: u64) {
        use shared::msg::OutputState;
        match s.output {
            OutputState::TRACK => self.track += 1,
            OutputState::HOLD => self.hold += 1,
            _ => self.safe += 1,
        }
        self.frames += 1;
        let unwritten = s.write_done_ns == 0;
        self.not_written += unwritten as u64;
        self.track_not_written += (unwritten && s.output == OutputState::TRACK) as u64;
        if self.first_ns == 0 {
            self.first_ns = published_ns;
        }
        let used = (s.channels as usize).min(shared::msg::MAX_CHANNELS);
        for (i, c) in self.clip[..used].iter_mut().enumerate() {
            c.channel = s.channel[i];
            let e = s.excess_us[i];
            if unwritten || e == 0.0 {
                continue;
            }
            c.at_min += (e < 0.0) as u64;
            c.at_max += (e > 0.0) as u64;
            c.largest_us = c.largest_us.max(e.abs());
        }
        self.last_ns = published_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::msg::OutputState;

    /// Frames at 50 Hz: 100 tracking, then 150 frames' worth of silence (a stopped bridge),
    /// then 20 tracking frames of which 5 were not written, then 10 released.
    #[test]
    fn silence_and_unwritten_frames_count_as_not_tracking() {
        let mut c = OutputCounts::default();
        let period = 20_000_000u64;
        let mut t = 1_000_000_000u64;
        let frame = |c: &mut OutputCounts, t: &mut u64, out: OutputState, written: bool| {
            let mut s: ServoSample = shared::msg::blank();
            s.output = out;
            s.write_done_ns = written as u64;
            c.add(&s, *t);
            *t += period;
        };
        for _ in 0..100 {
            frame(&mut c, &mut t, OutputState::TRACK, true);
        }
        t += 150 * period;
        for i in 0..20 {
            frame(&mut c, &mut t, OutputState::TRACK, i >= 5);
        }
        for _ in 0..10 {
            frame(&mut c, &mut t, OutputState::SAFE, true);
        }
        let cfg = shared::config::builtin_default();
        let o = crate::report::OutputTimes::of(&c, &cfg);
        // Span: 280 frame periods; tracked and written: 115 frames.
        assert!((o.silent_s - 3.0).abs() < 1e-9, "{o:?}");
        assert!((o.untracked_s - 165.0 * 0.02).abs() < 1e-9, "{o:?}");
        assert!((o.untracked_share - 165.0 / 280.0).abs() < 1e-9, "{o:?}");
        assert_eq!(o.frames_not_written, 5);
    }
}
