//! The bridge of a hand (docs/architecture.md §1.2): one [`Bridge`] per finger (its twin, its fail-safe,
//! its channels and feedback inputs), their pulses merged into one frame for the board, and
//! each finger's share of a written frame taken back out for its own `servo` stream and its
//! measurements. A finger whose commands stop is held and then made safe by its own fail-safe
//! while the others keep tracking in the same frames.

use shared::config::{Config, ConfigError, MAX_FINGERS};
use shared::msg::{OutputState, MAX_CHANNELS};
use shared::process::Resume;

use crate::bridge::{Bridge, Change};
use crate::serial_line::{Frame, Written};

/// Frames whose per-finger shares are remembered until the serial thread gives them back
/// (more than the serial ring holds in flight).
const PARTS_RING: usize = 64;

/// What one finger's share of a frame was: its outputs' state and its twin's period.
#[derive(Debug, Clone, Copy)]
struct Part {
    output: OutputState,
    k: u64,
}

/// Every finger's bridge, and where its channels and feedback inputs sit in the merged frame.
pub struct HandBridge<'c> {
    pub fingers: Vec<Bridge<'c>>,
    /// Per finger: first channel in the frame, and how many.
    channels: Vec<(usize, usize)>,
    /// Per finger: first feedback input in the board's readings, and how many.
    inputs: Vec<(usize, usize)>,
    parts: Box<[[Part; MAX_FINGERS]; PARTS_RING]>,
}

impl<'c> HandBridge<'c> {
    /// The bridges of `fingers`, all started at `now_ns` (so their frames fall due together).
    pub fn new(fingers: &'c [Config], now_ns: u64) -> Self {
        let mut channels = Vec::with_capacity(fingers.len());
        let mut inputs = Vec::with_capacity(fingers.len());
        let (mut c0, mut i0) = (0, 0);
        for cfg in fingers {
            let c = cfg.servo.channels.len();
            let i = cfg.servo.feedback.as_ref().map_or(0, |f| f.inputs.len());
            channels.push((c0, c));
            inputs.push((i0, i));
            c0 += c;
            i0 += i;
        }
        let blank = Part {
            output: OutputState::TRACK,
            k: 0,
        };
        HandBridge {
            fingers: fingers.iter().map(|c| Bridge::new(c, now_ns)).collect(),
            channels,
            inputs,
            parts: Box::new([[blank; MAX_FINGERS]; PARTS_RING]),
        }
    }

    /// Start the named fingers' twins and outputs from the given states ([`Bridge::resume`]).
    /// Checked first by [`check_resume`].
    pub fn resume(&mut self, states: &[Resume]) {
        for r in states {
            if let Some(b) = self.fingers.iter_mut().find(|b| b.finger() == r.finger) {
                b.resume(&r.q, &r.qd);
                tracing::info!("{}: twin and outputs resumed from {r}", r.finger);
            }
        }
    }

    /// Every finger's feedback inputs, in the order the board is asked for them.
    pub fn inputs(fingers: &[Config]) -> Vec<u8> {
        fingers
            .iter()
            .filter_map(|c| c.servo.feedback.as_ref())
            .flat_map(|f| f.inputs.iter().copied())
            .collect()
    }

    /// The frame due at `now_ns`, if one is: every finger's pulses, in finger order, with each
    /// finger's change of output state (`changes[i]`). A hand of one gives its bridge's frame.
    pub fn frame(
        &mut self,
        now_ns: u64,
        changes: &mut [Option<Change>; MAX_FINGERS],
    ) -> Option<Frame> {
        let mut merged: Option<Frame> = None;
        for (i, change_of) in changes.iter_mut().enumerate().take(self.fingers.len()) {
            let Some((f, change)) = self.fingers[i].frame(now_ns) else {
                continue;
            };
            *change_of = change;
            merged = Some(self.merge(merged, i, &f));
        }
        merged
    }

    /// The safe frame of every finger (released or parked), as one.
    pub fn safe_frame(&mut self) -> Frame {
        let mut merged: Option<Frame> = None;
        for i in 0..self.fingers.len() {
            let f = self.fingers[i].safe_frame();
            merged = Some(self.merge(merged, i, &f));
        }
        merged.unwrap_or_else(|| self.fingers[0].safe_frame())
    }

    /// `f` (finger `i`'s frame) added to `merged`; its share remembered by frame index.
    fn merge(&mut self, merged: Option<Frame>, i: usize, f: &Frame) -> Frame {
        let slot = (f.frame % PARTS_RING as u64) as usize;
        if let Some(p) = self.parts[slot].get_mut(i) {
            *p = Part {
                output: f.output,
                k: f.k,
            };
        }
        let Some(mut m) = merged else {
            return *f;
        };
        let (start, len) = self.channels[i];
        let len = len.min(MAX_CHANNELS.saturating_sub(start)).min(f.channels);
        m.pulses[start..start + len].copy_from_slice(&f.pulses[..len]);
        m.excess_us[start..start + len].copy_from_slice(&f.excess_us[..len]);
        m.channels = m.channels.max(start + len);
        // The frame's own state is the least safe finger's (tracking beats holding).
        m.output = OutputState(m.output.0.min(f.output.0));
        m
    }

    /// Finger `i`'s share of a written frame: its channels, its outputs' state, its twin's
    /// period and its feedback readings.
    pub fn part(&self, w: &Written, i: usize) -> Written {
        let mut out = *w;
        if self.fingers.len() == 1 {
            return out;
        }
        let (start, len) = self.channels[i];
        let len = len.min(w.frame.channels.saturating_sub(start));
        out.frame.pulses[..len].copy_from_slice(&w.frame.pulses[start..start + len]);
        out.frame.excess_us[..len].copy_from_slice(&w.frame.excess_us[start..start + len]);
        out.frame.channels = len;
        let slot = (w.frame.frame % PARTS_RING as u64) as usize;
        if let Some(p) = self.parts[slot].get(i) {
            out.frame.output = p.output;
            out.frame.k = p.k;
        }
        if let (Some(all), Some(r)) = (w.readings, out.readings.as_mut()) {
            let (s, n) = self.inputs[i];
            let n = n.min(MAX_CHANNELS.saturating_sub(s));
            r[..n].copy_from_slice(&all[s..s + n]);
        }
        out
    }
}

/// Every `--resume` names a finger of the hand once, with one angle and rate per joint
/// (non-finite values are refused when parsed); the fingers' configurations.
pub fn check_resume(
    fingers: &[(Config, shared::ipc::Bus)],
    states: &[Resume],
) -> Result<Vec<Config>, ConfigError> {
    let fingers: Vec<Config> = fingers.iter().map(|(c, _)| c.clone()).collect();
    let invalid = |message: String| ConfigError::Invalid {
        path: "--resume".into(),
        key: "resume".into(),
        message,
    };
    for (i, r) in states.iter().enumerate() {
        let Some(cfg) = fingers.iter().find(|c| c.finger_name == r.finger) else {
            let names: Vec<&str> = fingers.iter().map(|c| c.finger_name.as_str()).collect();
            return Err(invalid(format!(
                "`{}` is not a finger of this hand ({})",
                r.finger,
                names.join(", ")
            )));
        };
        if r.q.len() != cfg.joints() {
            return Err(invalid(format!(
                "{} has {} joints, the state gives {}",
                r.finger,
                cfg.joints(),
                r.q.len()
            )));
        }
        if states[..i].iter().any(|o| o.finger == r.finger) {
            return Err(invalid(format!("{} is given twice", r.finger)));
        }
    }
    Ok(fingers)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::msg::CommandSample;

    fn hand() -> Vec<Config> {
        shared::config::parse_hand(
            "[[finger]]\npreset = \"thumb\"\n[[finger]]\npreset = \"index\"\n[reference]\nkind = \"sine\"\n[run]\nduration = 1.0\n",
            std::path::Path::new("t.toml"),
            "t",
        )
        .unwrap()
        .fingers
    }

    fn command(k: u64, joints: u32) -> CommandSample {
        let mut c: CommandSample = shared::msg::blank();
        c.k = k;
        c.joints = joints;
        c
    }

    fn written(frame: Frame) -> Written {
        Written {
            frame,
            stamps: Some((1, 2)),
            failures: 0,
            readings: None,
        }
    }

    #[test]
    fn one_frame_of_every_finger_and_each_fingers_share_back() {
        let cfgs = hand();
        let mut h = HandBridge::new(&cfgs, 0);
        let mut changes = [None; MAX_FINGERS];
        h.fingers[0].command(&command(0, 2), 0);
        h.fingers[1].command(&command(0, 3), 0);
        let f = h.frame(0, &mut changes).expect("due at once");
        let channels: Vec<u8> = f.pulses().iter().map(|p| p.0).collect();
        assert_eq!(channels, [0, 1, 2, 3, 4]);
        let index = h.part(&written(f), 1);
        assert_eq!(index.frame.pulses(), &f.pulses()[2..5]);
        assert_eq!(index.frame.k, 1);
        // The index falls silent, the thumb does not: held apart, in the same frames.
        h.fingers[0].command(&command(1, 2), 21_000_000);
        let f = h.frame(21_000_000, &mut changes).unwrap();
        assert_eq!(h.part(&written(f), 0).frame.output, OutputState::TRACK);
        assert_eq!(h.part(&written(f), 1).frame.output, OutputState::HOLD);
        assert_eq!(
            f.output,
            OutputState::TRACK,
            "the frame is as safe as its least safe finger"
        );
        assert!(changes[1].is_some() && changes[0].is_none());
        let safe = h.safe_frame();
        assert_eq!(safe.channels, 5);
        assert!(safe.pulses().iter().all(|p| p.1 == 0.0), "released");
    }
}
