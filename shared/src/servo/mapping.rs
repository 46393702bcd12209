//! Joint angles → servo pulse (DESIGN.md §6): each channel drives a weighted sum of joint angles
//! (a tendon): angle = Σ wᵢ qᵢ + offset; pulse = neutral + direction · gain · angle, clamped to
//! [min, max] µs, then rate-limited. Non-finite values never produce a pulse.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::model::MAX_JOINTS;

/// One channel's calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelMap {
    /// Board channel.
    pub channel: u8,
    /// Weight of each joint angle (rad) in the channel's angle.
    pub weights: Vec<f64>,
    /// Angle offset (rad).
    #[serde(default)]
    pub offset: f64,
    /// Microseconds of pulse per radian.
    pub gain: f64,
    /// +1 or −1.
    #[serde(default = "one")]
    pub direction: f64,
    /// Pulse at angle 0 (µs).
    pub neutral: f64,
    /// Pulse limits (µs).
    pub min: f64,
    pub max: f64,
    /// Largest pulse change per second (µs/s); absent: unlimited.
    #[serde(default)]
    pub rate_limit: Option<f64>,
    /// Maestro Set Speed for the channel (0.25 µs / 10 ms units), sent when the port opens.
    #[serde(default)]
    pub speed: Option<u16>,
    /// Maestro Set Acceleration for the channel (0.25 µs / 10 ms / 80 ms units, ≤ 255).
    #[serde(default)]
    pub acceleration: Option<u16>,
    /// A feedback servo's position potentiometer read on a Maestro analog input.
    #[serde(default)]
    pub feedback: Option<Feedback>,
}

/// Where a channel's measured position comes from: a Maestro input channel (analog, 0–11)
/// wired to the servo's feedback potentiometer, read with Get Position (0–1023 for 0–5 V), and
/// its two calibration readings, taken with the servo held at the channel's `min` and `max`
/// pulse (`hand servo --pulse … ` then `hand servo --read INPUT`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feedback {
    pub input: u8,
    pub at_min: f64,
    pub at_max: f64,
}

fn one() -> f64 {
    1.0
}

/// A calibration that cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MappingError {
    #[error("channel {channel}: {what}")]
    Invalid { channel: u8, what: String },
}

impl ChannelMap {
    /// A Futaba S3114 micro servo on `channel` following `joint` (0-based): 50 Hz frame,
    /// 900–2100 µs, neutral 1520 µs, about 600 µs per 60° (573 µs/rad), 0.10 s per 60° at
    /// 4.8 V (6000 µs/s).
    pub fn futaba_s3114(channel: u8, joint: usize, joints: usize) -> Self {
        let mut weights = vec![0.0; joints];
        if joint < joints {
            weights[joint] = 1.0;
        }
        ChannelMap {
            channel,
            weights,
            offset: 0.0,
            gain: 600.0 / 60f64.to_radians(),
            direction: 1.0,
            neutral: 1520.0,
            min: 900.0,
            max: 2100.0,
            rate_limit: Some(6000.0),
            speed: None,
            acceleration: None,
            feedback: None,
        }
    }

    /// Check the calibration against a finger of `joints` joints.
    pub fn validate(&self, joints: usize) -> Result<(), MappingError> {
        let bad = |what: String| {
            Err(MappingError::Invalid {
                channel: self.channel,
                what,
            })
        };
        if self.weights.len() != joints || joints > MAX_JOINTS {
            return bad(format!(
                "weights: expected {joints} entries, got {}",
                self.weights.len()
            ));
        }
        if !self
            .weights
            .iter()
            .chain([&self.offset, &self.gain, &self.neutral])
            .all(|v| v.is_finite())
        {
            return bad("weights, offset, gain and neutral must be finite".into());
        }
        if self.gain <= 0.0 {
            return bad(format!("gain must be > 0 µs/rad, got {}", self.gain));
        }
        if self.direction != 1.0 && self.direction != -1.0 {
            return bad(format!("direction must be 1 or -1, got {}", self.direction));
        }
        if !(self.min.is_finite()
            && self.max.is_finite()
            && self.min < self.neutral
            && self.neutral < self.max)
        {
            return bad(format!(
                "need min < neutral < max, got {} < {} < {}",
                self.min, self.neutral, self.max
            ));
        }
        if self.min < 0.0 || self.max > 4095.0 {
            return bad(format!(
                "pulses must lie in 0..4095 µs, got [{}, {}]",
                self.min, self.max
            ));
        }
        if self.acceleration.is_some_and(|a| a > 255) {
            return bad("acceleration must be 0 to 255".into());
        }
        if self.speed.is_some_and(|v| v > super::protocol::MAESTRO_MAX) {
            return bad("speed must be 0 to 16383".into());
        }
        if self.rate_limit.is_some_and(|r| !(r.is_finite() && r > 0.0)) {
            return bad("rate_limit must be a positive number of µs/s".into());
        }
        if let Some(f) = &self.feedback {
            if f.input > super::protocol::MAESTRO_ANALOG_INPUTS {
                return bad(format!(
                    "feedback.input {} is not an analog input (0 to {})",
                    f.input,
                    super::protocol::MAESTRO_ANALOG_INPUTS
                ));
            }
            let ok = |v: f64| v.is_finite() && (0.0..=1023.0).contains(&v);
            if !(ok(f.at_min) && ok(f.at_max)) || (f.at_max - f.at_min).abs() < 1.0 {
                return bad(format!(
                    "feedback.at_min and feedback.at_max must be distinct readings in 0..1023, got {} and {}",
                    f.at_min, f.at_max
                ));
            }
        }
        Ok(())
    }

    /// The channel's angle Σ wᵢ qᵢ + offset (rad) that a feedback reading (0–1023) says, by the
    /// calibration line through (at_min, min) and (at_max, max); `None` without feedback.
    pub fn angle_of_reading(&self, reading: f64) -> Option<f64> {
        let f = self.feedback.as_ref()?;
        let p = self.min + (reading - f.at_min) / (f.at_max - f.at_min) * (self.max - self.min);
        let angle = (p - self.neutral) / (self.direction * self.gain);
        angle.is_finite().then_some(angle)
    }

    /// The reading a feedback potentiometer gives with the servo at `pulse` (what an emulated
    /// board answers), 0 to 1023.
    pub fn reading_of_pulse(&self, pulse: f64) -> Option<f64> {
        let f = self.feedback.as_ref()?;
        let r = f.at_min + (pulse - self.min) / (self.max - self.min) * (f.at_max - f.at_min);
        Some(r.round().clamp(0.0, 1023.0))
    }

    /// The clamped pulse (µs) for joint angles `q`; `None` if anything is not finite.
    pub fn pulse(&self, q: &[f64]) -> Option<f64> {
        let angle: f64 = self.weights.iter().zip(q).map(|(w, q)| w * q).sum::<f64>() + self.offset;
        let p = self.neutral + self.direction * self.gain * angle;
        p.is_finite().then(|| p.clamp(self.min, self.max))
    }
}

/// Rate limiting of one channel's pulse.
#[derive(Debug, Clone, Copy, Default)]
pub struct RateLimiter {
    last: Option<f64>,
}

impl RateLimiter {
    /// Move from the last pulse toward `target` by at most `limit · dt` (the first call passes
    /// the target through).
    pub fn step(&mut self, target: f64, dt: f64, limit: Option<f64>) -> f64 {
        let next = match (self.last, limit) {
            (Some(last), Some(l)) => {
                let d = l * dt;
                target.clamp(last - d, last + d)
            }
            _ => target,
        };
        self.last = Some(next);
        next
    }

    pub fn last(&self) -> Option<f64> {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> ChannelMap {
        ChannelMap {
            channel: 3,
            weights: vec![1.0, 0.5],
            offset: 0.1,
            gain: 500.0,
            direction: 1.0,
            neutral: 1500.0,
            min: 1000.0,
            max: 2000.0,
            rate_limit: Some(1000.0),
            speed: None,
            acceleration: None,
            feedback: None,
        }
    }

    #[test]
    fn feedback_readings_invert_the_pulse() {
        let m = ChannelMap {
            feedback: Some(Feedback {
                input: 6,
                at_min: 900.0,
                at_max: 100.0,
            }),
            direction: -1.0,
            ..map()
        };
        m.validate(2).unwrap();
        let q = [0.2, 0.4];
        let p = m.pulse(&q).unwrap(); // 1250 µs (direction −1)
        let r = m.reading_of_pulse(p).unwrap();
        assert_eq!(r, 700.0, "900 + (1250 − 1000)/1000 · (100 − 900)");
        // The angle the reading says is the channel's angle Σ wq + offset = 0.5 rad.
        assert!((m.angle_of_reading(r).unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(map().angle_of_reading(500.0), None);
        let bad = ChannelMap {
            feedback: Some(Feedback {
                input: 12,
                at_min: 0.0,
                at_max: 1000.0,
            }),
            ..map()
        };
        assert!(bad
            .validate(2)
            .unwrap_err()
            .to_string()
            .contains("analog input"));
    }

    #[test]
    fn weights_offset_gain_direction() {
        let m = map();
        m.validate(2).unwrap();
        // angle = 0.2 + 0.5·0.4 + 0.1 = 0.5 rad → 1500 + 250.
        assert_eq!(m.pulse(&[0.2, 0.4]), Some(1750.0));
        let rev = ChannelMap {
            direction: -1.0,
            ..m.clone()
        };
        assert_eq!(rev.pulse(&[0.2, 0.4]), Some(1250.0));
    }

    #[test]
    fn clamping_and_non_finite() {
        let m = map();
        assert_eq!(m.pulse(&[10.0, 0.0]), Some(2000.0));
        assert_eq!(m.pulse(&[-10.0, 0.0]), Some(1000.0));
        assert_eq!(m.pulse(&[f64::NAN, 0.0]), None);
        assert_eq!(m.pulse(&[f64::INFINITY, 0.0]), None);
    }

    #[test]
    fn rate_limit() {
        let mut r = RateLimiter::default();
        assert_eq!(r.step(1500.0, 0.02, Some(1000.0)), 1500.0);
        // 1000 µs/s over 20 ms: at most 20 µs per frame.
        assert_eq!(r.step(1600.0, 0.02, Some(1000.0)), 1520.0);
        assert_eq!(r.step(1400.0, 0.02, Some(1000.0)), 1500.0);
        assert_eq!(r.step(1490.0, 0.02, Some(1000.0)), 1490.0);
        assert_eq!(r.step(2000.0, 0.02, None), 2000.0);
    }

    #[test]
    fn futaba_preset_and_validation() {
        let f = ChannelMap::futaba_s3114(0, 1, 2);
        f.validate(2).unwrap();
        assert_eq!(f.pulse(&[0.3, 0.0]), Some(1520.0), "follows joint 2 only");
        assert!(
            (f.pulse(&[0.0, 60f64.to_radians()]).unwrap() - 2100.0).abs() < 1e-9,
            "clamped at 2100"
        );
        let bad = ChannelMap {
            min: 1600.0,
            ..map()
        };
        assert!(bad
            .validate(2)
            .unwrap_err()
            .to_string()
            .contains("min < neutral < max"));
        assert!(map()
            .validate(3)
            .unwrap_err()
            .to_string()
            .contains("weights"));
        let g = ChannelMap {
            gain: -1.0,
            ..map()
        };
        assert!(g.validate(2).is_err());
    }
}
