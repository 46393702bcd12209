//! A hobby servo's horn as the emulated board moves it: it follows the target pulse through a
//! deadband, a first-order lag and the servo's speed limit, and sits short of the target by the
//! droop of its load (load torque over the servo's stiffness). Positions are in pulse µs (the
//! pulse that would hold the horn there), so the model needs no channel table.
//!
//! The motion is integrated in closed form between events, so it does not depend on how often
//! the board looks: with the error e = target − droop − x outside the deadband d,
//! ẋ = clamp((e − sign(e)·d) / τ, −v, v): at the speed limit v until the remaining distance to
//! the deadband edge is v·τ, then exponentially with time constant τ. Inside the deadband the
//! motor is off and the horn stays. A released channel (target 0) drives nothing.

/// The servo's parameters. The defaults are a Futaba S3114 at 4.8 V on the default channel
/// table (600 µs per 60°): its datasheet's 0.10 s/60° is 6000 µs/s; the lag, deadband and
/// stiffness are typical of a micro servo, not datasheet figures (docs/servo-bridge.md, The emulated board).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoParams {
    /// No-load speed limit (µs of pulse per second).
    pub speed_us_s: f64,
    /// First-order time constant of the position loop (s); 0: speed-limited only.
    pub lag_s: f64,
    /// Half-width of the deadband (µs): an error this small does not move the horn.
    pub deadband_us: f64,
    /// How far the horn sits short of its target under its static load (µs): load torque over
    /// stiffness, times the channel's µs per radian.
    pub droop_us: f64,
    /// Standard deviation of the feedback potentiometer's noise (counts of 0–1023).
    pub noise_counts: f64,
}

impl Default for ServoParams {
    fn default() -> Self {
        ServoParams {
            speed_us_s: 6000.0,
            lag_s: 0.02,
            deadband_us: 2.0,
            droop_us: 0.0,
            noise_counts: 0.5,
        }
    }
}

impl ServoParams {
    /// The parameters' problems, if any (each must be finite and ≥ 0, the speed > 0).
    pub fn check(&self) -> Result<(), String> {
        let p = self;
        let finite = [
            p.speed_us_s,
            p.lag_s,
            p.deadband_us,
            p.droop_us,
            p.noise_counts,
        ]
        .iter()
        .all(|v| v.is_finite() && *v >= 0.0);
        if !finite || p.speed_us_s <= 0.0 {
            return Err(format!(
                "servo model parameters must be finite and ≥ 0 with a speed > 0, got {p:?}"
            ));
        }
        Ok(())
    }
}

/// One channel's horn.
#[derive(Debug, Clone, Copy)]
pub struct Horn {
    p: ServoParams,
    /// Where the horn is (µs); `None` before the first target (the board does not know).
    at: Option<f64>,
    /// The target (µs; 0 released).
    target: f64,
    /// When `at` was last brought up to date (CLOCK_MONOTONIC ns).
    since_ns: u64,
}

impl Horn {
    pub fn new(p: ServoParams) -> Self {
        Horn {
            p,
            at: None,
            target: 0.0,
            since_ns: 0,
        }
    }

    /// The horn's position at `now_ns` (µs), `None` if it never had a target.
    pub fn position(&mut self, now_ns: u64) -> Option<f64> {
        self.advance(now_ns);
        self.at
    }

    /// A new target at `now_ns` (0 releases: the horn stays where it is). The first target
    /// places the horn on it (a servo powered on moves there before anything is measured).
    pub fn set_target(&mut self, target: f64, now_ns: u64) {
        self.advance(now_ns);
        if self.at.is_none() && target > 0.0 {
            self.at = Some(target - self.p.droop_us);
        }
        self.target = target;
    }

    fn advance(&mut self, now_ns: u64) {
        let dt = now_ns.saturating_sub(self.since_ns) as f64 * 1e-9;
        self.since_ns = self.since_ns.max(now_ns);
        if let Some(x) = self.at.filter(|_| self.target > 0.0) {
            self.at = Some(follow(&self.p, x, self.target, dt));
        }
    }
}

/// Where a horn at `x` is after `dt` seconds of following `target` (µs), in closed form.
pub fn follow(p: &ServoParams, x: f64, target: f64, dt: f64) -> f64 {
    let e = target - p.droop_us - x;
    if e.abs() <= p.deadband_us || dt <= 0.0 {
        return x;
    }
    let s = e.signum();
    // The deadband's edge, where the motor stops.
    let goal = target - p.droop_us - s * p.deadband_us;
    let d = (goal - x).abs();
    let (v, tau) = (p.speed_us_s, p.lag_s);
    // At the speed limit while d / τ > v, i.e. down to a remaining distance of v·τ.
    let linear = (d - v * tau).max(0.0);
    let t1 = linear / v;
    if dt <= t1 {
        return x + s * v * dt;
    }
    let rest = d - linear;
    if tau == 0.0 {
        return goal;
    }
    goal - s * rest * (-(dt - t1) / tau).exp()
}

/// A small deterministic noise source for the potentiometer (xorshift64*, Box–Muller).
#[derive(Debug, Clone, Copy)]
pub struct Noise(u64);

impl Noise {
    pub fn new(seed: u64) -> Self {
        Noise(seed | 1)
    }

    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        ((r >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A standard normal sample.
    pub fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ integrated by explicit Euler in 1 µs steps, straight from the definition.
    fn euler(p: &ServoParams, mut x: f64, target: f64, dt: f64) -> f64 {
        let h = 1e-6;
        for _ in 0..(dt / h).round() as u64 {
            let e = target - p.droop_us - x;
            if e.abs() <= p.deadband_us {
                continue;
            }
            let drive = (e - e.signum() * p.deadband_us) / p.lag_s;
            x += h * drive.clamp(-p.speed_us_s, p.speed_us_s);
        }
        x
    }

    #[test]
    fn closed_form_equals_brute_force_integration() {
        let p = ServoParams {
            droop_us: 3.0,
            ..Default::default()
        };
        for (x, target) in [
            (1000.0, 2000.0),
            (2000.0, 1000.0),
            (1500.0, 1530.0),
            (1500.0, 1504.0),
        ] {
            for dt in [0.001, 0.01, 0.05, 0.1, 0.2, 0.5] {
                let (ours, brute) = (follow(&p, x, target, dt), euler(&p, x, target, dt));
                assert!(
                    (ours - brute).abs() < 0.05,
                    "{x} → {target} after {dt} s: {ours} vs {brute}"
                );
            }
        }
    }

    /// The documented step response: 1000 → 2000 µs at 6000 µs/s takes
    /// (1000 − 2 − 6000·0.02)/6000 + 3τ ≈ 0.206 s to within 5 % of the step.
    #[test]
    fn step_response_has_the_documented_speed_and_lag() {
        let p = ServoParams::default();
        let mut h = Horn::new(p);
        h.set_target(1000.0, 0);
        h.set_target(2000.0, 0);
        let at = |h: &mut Horn, s: f64| h.position((s * 1e9) as u64).unwrap();
        // Speed-limited: 6000 µs/s, so 300 µs in 50 ms.
        assert!((at(&mut h, 0.05) - 1300.0).abs() < 1e-4);
        // The linear part ends when 120 µs (v·τ) are left: at (998 − 120)/6000 s.
        let t1 = (998.0 - 120.0) / 6000.0;
        assert!((at(&mut h, t1) - 1878.0).abs() < 1e-4);
        // Then e^(−t/τ): one time constant later 63 % of the rest is done.
        let one_tau = at(&mut h, t1 + 0.02);
        assert!((one_tau - (1998.0 - 120.0 * (-1f64).exp())).abs() < 1e-4);
        // It settles at the deadband's edge, 2 µs short.
        assert!((at(&mut h, 2.0) - 1998.0).abs() < 1e-6);
        // Inside the deadband nothing moves.
        h.set_target(1999.5, 2_000_000_000);
        assert_eq!(at(&mut h, 3.0), at(&mut h, 2.5));
        // A release leaves the horn where it is.
        h.set_target(0.0, 3_000_000_000);
        assert_eq!(at(&mut h, 4.0), at(&mut h, 3.0));
    }

    #[test]
    fn noise_is_standard_normal() {
        let mut n = Noise::new(42);
        let xs: Vec<f64> = (0..100_000).map(|_| n.normal()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(
            mean.abs() < 0.02 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
    }
}
