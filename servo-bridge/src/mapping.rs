//! Joint angles → servo pulse (docs/architecture.md §6): each channel drives a weighted sum of joint angles
//! (a tendon): angle = Σ wᵢ qᵢ + offset; pulse = neutral + direction · gain · angle, clamped to
//! [min, max] µs, then rate-limited. Non-finite values never produce a pulse.

use shared::config::servo::ChannelMap;

/// The channel's angle Σ wᵢ qᵢ + offset (rad) that a feedback reading (0–1023) says, by the
/// calibration line through (at_min, min) and (at_max, max); `None` without feedback.
pub fn angle_of_reading(c: &ChannelMap, reading: f64) -> Option<f64> {
    let f = c.feedback.as_ref()?;
    let p = c.min + (reading - f.at_min) / (f.at_max - f.at_min) * (c.max - c.min);
    let angle = (p - c.neutral) / (c.direction * c.gain);
    angle.is_finite().then_some(angle)
}

/// The reading a feedback potentiometer gives with the servo at `pulse` (what an emulated
/// board answers), 0 to 1023.
pub fn reading_of_pulse(c: &ChannelMap, pulse: f64) -> Option<f64> {
    line_reading(c, pulse).map(|r| r.round().clamp(0.0, 1023.0))
}

/// The calibration line's reading at `pulse`, neither rounded nor clamped.
pub fn line_reading(c: &ChannelMap, pulse: f64) -> Option<f64> {
    let f = c.feedback.as_ref()?;
    Some(f.at_min + (pulse - c.min) / (c.max - c.min) * (f.at_max - f.at_min))
}

/// The clamped pulse (µs) for joint angles `q`; `None` if anything is not finite.
pub fn pulse(c: &ChannelMap, q: &[f64]) -> Option<f64> {
    raw_pulse(c, q).map(|p| p.clamp(c.min, c.max))
}

/// The pulse (µs) the mapping asks for `q` before the limits clamp it.
pub fn raw_pulse(c: &ChannelMap, q: &[f64]) -> Option<f64> {
    let angle: f64 = c.weights.iter().zip(q).map(|(w, q)| w * q).sum::<f64>() + c.offset;
    let p = c.neutral + c.direction * c.gain * angle;
    p.is_finite().then_some(p)
}

/// How far (µs) the asked pulse `raw` lies past the channel's limits: below `min` negative,
/// above `max` positive, 0 within.
pub fn excess(c: &ChannelMap, raw: f64) -> f64 {
    if raw > c.max {
        raw - c.max
    } else if raw < c.min {
        raw - c.min
    } else {
        0.0
    }
}

/// Rate limiting of one channel's pulse.
#[derive(Debug, Clone, Copy, Default)]
pub struct RateLimiter {
    last: Option<f64>,
}

impl RateLimiter {
    /// A limiter whose last pulse is `pulse` (the next step moves from there).
    pub fn at(pulse: f64) -> Self {
        RateLimiter { last: Some(pulse) }
    }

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
    use shared::config::servo::Feedback;

    fn map() -> ChannelMap {
        ChannelMap {
            channel: 3,
            finger: None,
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
        let p = pulse(&m, &q).unwrap(); // 1250 µs (direction −1)
        let r = reading_of_pulse(&m, p).unwrap();
        assert_eq!(r, 700.0, "900 + (1250 − 1000)/1000 · (100 − 900)");
        // The angle the reading says is the channel's angle Σ wq + offset = 0.5 rad.
        assert!((angle_of_reading(&m, r).unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(angle_of_reading(&map(), 500.0), None);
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
        assert_eq!(pulse(&m, &[0.2, 0.4]), Some(1750.0));
        let rev = ChannelMap {
            direction: -1.0,
            ..m.clone()
        };
        assert_eq!(pulse(&rev, &[0.2, 0.4]), Some(1250.0));
    }

    #[test]
    fn clamping_and_non_finite() {
        let m = map();
        assert_eq!(pulse(&m, &[10.0, 0.0]), Some(2000.0));
        assert_eq!(pulse(&m, &[-10.0, 0.0]), Some(1000.0));
        assert_eq!(pulse(&m, &[f64::NAN, 0.0]), None);
        assert_eq!(pulse(&m, &[f64::INFINITY, 0.0]), None);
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
        assert_eq!(pulse(&f, &[0.3, 0.0]), Some(1520.0), "follows joint 2 only");
        assert!(
            (pulse(&f, &[0.0, 60f64.to_radians()]).unwrap() - 2100.0).abs() < 1e-9,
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
