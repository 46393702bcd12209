//! Decimation: one sample per 1/rate of the set's own time, so a lockstep set (faster than the
//! wall clock) and a realtime one are thinned alike, and the reference, command and state of
//! a kept period are all kept (their `t` is the same).

/// Slack on a grid point (s): a sample at k · period lands on it despite rounding.
const SLACK: f64 = 1e-9;

/// Keeps, of the samples it sees, the first at or after each multiple of 1/rate: a sample is
/// kept when a grid point lies in (previous sample, this one]. The first sample seen is kept
/// only on a grid point, so a gateway that attaches in the middle of a run starts on the grid.
#[derive(Debug, Clone, Copy)]
pub struct Decimator {
    /// Hz; 0 keeps every sample.
    rate: f64,
    /// The previous sample's time (s); None before the first.
    previous: Option<f64>,
}

impl Decimator {
    pub fn new(rate_hz: u32) -> Self {
        Decimator {
            rate: f64::from(rate_hz),
            previous: None,
        }
    }

    /// Whether the sample at `t` (s) is kept. Time that goes back is a new run.
    pub fn keep(&mut self, t: f64) -> bool {
        if self.rate <= 0.0 {
            return true;
        }
        let cell = |t: f64| ((t + SLACK) * self.rate).floor();
        let kept = match self.previous {
            Some(p) if t >= p => cell(t) > cell(p),
            // The first sample, or a new run: only on a grid point.
            _ => (t + SLACK) * self.rate - cell(t) < 2.0 * SLACK * self.rate.max(1.0),
        };
        self.previous = Some(t);
        kept
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_every_tenth_millisecond_period_at_100_hz() {
        let mut d = Decimator::new(100);
        let kept: Vec<u64> = (0..10_000u64)
            .filter(|k| d.keep(*k as f64 * 0.001))
            .collect();
        let expect: Vec<u64> = (0..10_000u64).filter(|k| k % 10 == 0).collect();
        assert_eq!(kept, expect);
    }

    #[test]
    fn keeps_the_next_sample_after_a_lost_one_and_restarts_with_a_new_run() {
        let mut d = Decimator::new(100);
        assert!(d.keep(0.0));
        assert!(!d.keep(0.005));
        // 0.010 was lost: 0.011 is the first at or after the grid point.
        assert!(d.keep(0.011));
        assert!(!d.keep(0.019));
        assert!(d.keep(0.020));
        // A new run starts at 0 again.
        assert!(d.keep(0.0));
        assert!(!d.keep(0.001));
        // Attached in the middle of a run: the first sample kept is on the grid.
        let mut late = Decimator::new(100);
        assert!(!late.keep(0.303));
        assert!(!late.keep(0.307));
        assert!(late.keep(0.310));
        assert!(!late.keep(0.311));
    }

    #[test]
    fn rate_zero_keeps_everything_and_a_slow_stream_keeps_each_sample() {
        let mut all = Decimator::new(0);
        assert!((0..100).all(|k| all.keep(k as f64 * 1e-4)));
        let mut d = Decimator::new(100);
        assert!((0..100).all(|k| d.keep(k as f64 * 0.05)));
    }
}
