//! Whether the servos can follow the reference: each channel's angle Σ wᵢ zᵢ(t) + offset over
//! the whole run, through the channel's mapping (neutral + direction · gain · angle), against
//! its [min, max] pulse. A reference that asks more would be clipped by the bridge, and the
//! finger on a real hand would stop short while the twin's figures look perfect, so it is
//! refused before anything moves, unless `servo.allow_clipping` says to run clipped.

use super::channels::ChannelMap;
use super::problems::Problems;
use super::Config;

/// The worst excess of one channel over the run.
#[derive(Debug, Clone, PartialEq)]
pub struct Overreach {
    /// Index of the channel in the finger's table, its board channel and finger.
    pub channel: u8,
    pub finger: String,
    /// The joint (from 1) with the largest weight in the channel.
    pub joint: usize,
    /// When the excess is largest (s).
    pub t: f64,
    /// The channel's angle the reference asks then (rad), and the pulse it maps to (µs).
    pub angle: f64,
    pub pulse: f64,
    /// The angles the pulse limits allow (rad), low to high.
    pub allowed: (f64, f64),
}

impl Overreach {
    /// Microseconds beyond the limit.
    pub fn excess_us(&self, c: &ChannelMap) -> f64 {
        (c.min - self.pulse).max(self.pulse - c.max)
    }
}

/// The angles (rad) a channel's pulse limits allow, low to high.
pub fn allowed_angles(c: &ChannelMap) -> (f64, f64) {
    let a = (c.min - c.neutral) / (c.direction * c.gain);
    let b = (c.max - c.neutral) / (c.direction * c.gain);
    (a.min(b), a.max(b))
}

/// Every channel of `cfg` that its reference drives past a pulse limit, sampled at every
/// control period, with its worst moment.
pub fn overreach(cfg: &Config) -> Vec<Overreach> {
    let n = cfg.joints();
    let steps = cfg.steps();
    let mut worst: Vec<Option<Overreach>> = vec![None; cfg.servo.channels.len()];
    for k in 0..=steps {
        let t = k as f64 * cfg.period;
        let z = cfg.reference.at(t, n).q;
        for (c, w) in cfg.servo.channels.iter().zip(worst.iter_mut()) {
            let angle: f64 = c.weights.iter().zip(&z).map(|(w, z)| w * z).sum::<f64>() + c.offset;
            let pulse = c.neutral + c.direction * c.gain * angle;
            let excess = (c.min - pulse).max(pulse - c.max);
            let worse = w.as_ref().is_none_or(|o| excess > o.excess_us(c));
            if excess > 1e-9 && worse {
                let joint = c
                    .weights
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                    .map_or(1, |(j, _)| j + 1);
                *w = Some(Overreach {
                    channel: c.channel,
                    finger: cfg.finger_name.clone(),
                    joint,
                    t,
                    angle,
                    pulse,
                    allowed: allowed_angles(c),
                });
            }
        }
    }
    worst.into_iter().flatten().collect()
}

/// One line saying what a channel is asked and what it allows.
pub fn describe(o: &Overreach) -> String {
    format!(
        "channel {} (finger {}, joint {}): the reference asks {:.1}° at t = {:.3} s ({:.0} µs); \
         its pulse limits allow {:.1}° to {:.1}°",
        o.channel,
        o.finger,
        o.joint,
        o.angle.to_degrees(),
        o.t,
        o.pulse,
        o.allowed.0.to_degrees(),
        o.allowed.1.to_degrees()
    )
}

/// The channels the fingers' references drive past their pulse limits: problems, or with
/// `servo.allow_clipping` warnings (returned).
pub(crate) fn check_hand(fingers: &[Config], p: &mut Problems) -> Vec<String> {
    let mut warnings = Vec::new();
    for cfg in fingers {
        for o in overreach(cfg) {
            let line = describe(&o);
            if cfg.servo.allow_clipping {
                warnings.push(format!("servo.allow_clipping: the bridge will clip {line}"));
            } else {
                p.add(
                    "servo.channels",
                    format!(
                        "{line}. Give the channel an offset or gain that reaches the reference (docs/hand.md, The channel table), or set servo.allow_clipping = true to run clipped"
                    ),
                );
            }
        }
    }
    warnings
}
