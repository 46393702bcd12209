//! One servo channel of the `[servo]` table: the joints it follows and its calibration
//! (docs/architecture.md §6), and its own checks.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::servo::{MAESTRO_ANALOG_INPUTS, MAESTRO_MAX};
use crate::model::MAX_JOINTS;

/// One channel's calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ChannelMap {
    /// Board channel.
    pub channel: u8,
    /// The finger whose joints the channel follows (required when the hand has several).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finger: Option<String>,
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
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
            finger: None,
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
        if self.speed.is_some_and(|v| v > MAESTRO_MAX) {
            return bad("speed must be 0 to 16383".into());
        }
        if self.rate_limit.is_some_and(|r| !(r.is_finite() && r > 0.0)) {
            return bad("rate_limit must be a positive number of µs/s".into());
        }
        if let Some(f) = &self.feedback {
            if f.input > MAESTRO_ANALOG_INPUTS {
                return bad(format!(
                    "feedback.input {} is not an analog input (0 to {})",
                    f.input, MAESTRO_ANALOG_INPUTS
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
}
