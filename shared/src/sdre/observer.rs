//! Disturbance rejection: a generalized-momentum observer (De Luca and Mattone, 2003).
//!
//! A real finger is never the model: its masses, friction and actuator differ. Whatever the
//! model does not explain is lumped into one joint torque τ_d:
//! M(q) q̈ + C(q, q̇) q̇ + b q̇ + G(q) = τ + τ_d. With the generalized momentum p = M(q) q̇ and
//! Ṁ = C + Cᵀ (C is the Christoffel matrix), ṗ = τ + τ_d + β(q, q̇), β = Cᵀ q̇ − b q̇ − G(q)
//! (less the model's Coulomb friction, when its links have one):
//! no acceleration is needed. Over one period [t₀, t₁] with τ held (the zero-order hold of the
//! loop), the mean disturbance is
//!
//! ```text
//! d_raw = (p(t₁) − p(t₀)) / Δt − τ − (β(t₀) + β(t₁)) / 2      (β by the trapezoid rule)
//! ```
//!
//! and the estimate follows it through the exact discretisation of the first-order filter
//! ṙ = K (τ_d − r) of bandwidth K: r ← r + (1 − e^{−K Δt}) (d_raw − r), stable for any K and
//! Δt. The controller sends τ = τ_law − r: the estimate is cancelled in the law, the gains (and
//! those computed ahead) are untouched. The observer is fed the torque actually sent (after the
//! controller's torque limit), so a saturated actuator does not wind it up. It starts at zero
//! (no kick) and needs one period to begin.

use nalgebra::SVector;

use crate::model::{Dynamics, Finger, COULOMB_SMOOTHING, MAX_JOINTS};

/// The periods after which a gap in the samples re-seeds the observer (the estimate is kept,
/// the momentum difference over the gap is not trusted).
pub const MAX_GAP_PERIODS: f64 = 5.0;

/// One measured sample: time, momentum and β.
#[derive(Debug, Clone, Copy)]
struct Sample<const J: usize> {
    t: f64,
    p: SVector<f64, J>,
    beta: SVector<f64, J>,
}

/// The observer of a J-joint finger. No allocation.
#[derive(Debug, Clone)]
pub struct MomentumObserver<const J: usize> {
    dynamics: Dynamics<J>,
    /// K (rad/s).
    bandwidth: f64,
    period: f64,
    estimate: SVector<f64, J>,
    last: Option<Sample<J>>,
}

impl<const J: usize> MomentumObserver<J> {
    /// An observer of `finger`'s model with bandwidth `bandwidth` (rad/s) for a loop of
    /// `period` (s).
    pub fn new(finger: &Finger, bandwidth: f64, period: f64) -> Self {
        MomentumObserver {
            dynamics: finger.dynamics::<J>(),
            bandwidth,
            period,
            estimate: SVector::zeros(),
            last: None,
        }
    }

    /// Momentum p = M q̇ and β = Cᵀ q̇ − b q̇ − G at a state.
    fn sample(&self, t: f64, q: &SVector<f64, J>, qd: &SVector<f64, J>) -> Sample<J> {
        // terms() folds the friction into the velocity matrix: C_b = C + diag(b), so
        // Cᵀ q̇ − b q̇ = C_bᵀ q̇ − 2 b q̇.
        let (m, cb, g) = self.dynamics.terms(q, qd);
        let mut beta = cb.transpose() * qd - g;
        for k in 0..J {
            beta[k] -= 2.0 * self.dynamics.friction[k] * qd[k]
                + self.dynamics.coulomb[k] * (qd[k] / COULOMB_SMOOTHING).tanh();
        }
        Sample { t, p: m * qd, beta }
    }

    /// Take the state (`q`, `qd`) measured at `t`, `tau` having been sent since the last
    /// update; returns the estimate (N m). A state that is not finite is skipped (the next
    /// one re-seeds); a time that does not advance, or advances by more than
    /// [`MAX_GAP_PERIODS`] periods, re-seeds.
    pub fn update(&mut self, t: f64, q: &[f64], qd: &[f64], tau: &[f64]) -> &SVector<f64, J> {
        let qv = SVector::<f64, J>::from_fn(|i, _| q[i]);
        let qdv = SVector::<f64, J>::from_fn(|i, _| qd[i]);
        if !(t.is_finite() && qv.iter().chain(qdv.iter()).all(|v| v.is_finite())) {
            self.last = None;
            return &self.estimate;
        }
        let now = self.sample(t, &qv, &qdv);
        if let Some(last) = self.last {
            let dt = t - last.t;
            if dt > 0.0 && dt <= MAX_GAP_PERIODS * self.period {
                let tau = SVector::<f64, J>::from_fn(|i, _| tau[i]);
                let raw = (now.p - last.p) / dt - tau - (last.beta + now.beta) * 0.5;
                if raw.iter().all(|v| v.is_finite()) {
                    let alpha = -(-self.bandwidth * dt).exp_m1();
                    self.estimate += (raw - self.estimate) * alpha;
                }
            }
        }
        self.last = Some(now);
        &self.estimate
    }

    /// The current estimate of τ_d (N m).
    pub fn estimate(&self) -> &SVector<f64, J> {
        &self.estimate
    }

    /// Back to zero, unseeded (a new run).
    pub fn reset(&mut self) {
        self.estimate = SVector::zeros();
        self.last = None;
    }
}

/// An observer for any supported joint count.
#[derive(Debug, Clone)]
pub enum AnyObserver {
    J1(MomentumObserver<1>),
    J2(MomentumObserver<2>),
    J3(MomentumObserver<3>),
    J4(MomentumObserver<4>),
}

macro_rules! each {
    ($s:expr, $o:ident => $e:expr) => {
        match $s {
            AnyObserver::J1($o) => $e,
            AnyObserver::J2($o) => $e,
            AnyObserver::J3($o) => $e,
            AnyObserver::J4($o) => $e,
        }
    };
}

/// The first `J` entries of an estimate, the rest zero.
fn padded<const J: usize>(v: &SVector<f64, J>) -> [f64; MAX_JOINTS] {
    let mut out = [0.0; MAX_JOINTS];
    out[..J].copy_from_slice(v.as_slice());
    out
}

impl AnyObserver {
    pub fn new(finger: &Finger, bandwidth: f64, period: f64) -> Self {
        match finger.joints() {
            1 => AnyObserver::J1(MomentumObserver::new(finger, bandwidth, period)),
            2 => AnyObserver::J2(MomentumObserver::new(finger, bandwidth, period)),
            3 => AnyObserver::J3(MomentumObserver::new(finger, bandwidth, period)),
            _ => AnyObserver::J4(MomentumObserver::new(finger, bandwidth, period)),
        }
    }
    /// [`MomentumObserver::update`]; the estimate padded to [`MAX_JOINTS`].
    pub fn update(&mut self, t: f64, q: &[f64], qd: &[f64], tau: &[f64]) -> [f64; MAX_JOINTS] {
        each!(self, o => padded(o.update(t, q, qd, tau)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;
    const K: f64 = 100.0;
    const SUBSTEPS: usize = 20;

    /// A thumb moved by a PD law about a moving pose, with `disturbance(t)` added to the
    /// torques it is sent (held over each of `SUBSTEPS` RK4 sub-steps, the observer never
    /// sees it); returns (t, the observer's estimate, the disturbance) per period.
    fn run(
        periods: usize,
        disturbance: impl Fn(f64) -> [f64; 2],
    ) -> Vec<(f64, SVector<f64, 2>, SVector<f64, 2>)> {
        let finger = Finger::thumb();
        let d = finger.dynamics::<2>();
        let mut obs = MomentumObserver::<2>::new(&finger, K, DT);
        let (mut q, mut qd) = (SVector::<f64, 2>::new(0.4, 0.6), SVector::<f64, 2>::zeros());
        let (mut out, mut sent) = (Vec::new(), SVector::<f64, 2>::zeros());
        for k in 0..periods {
            let t = k as f64 * DT;
            // The torques held over the period that just ended.
            let est = *obs.update(t, q.as_slice(), qd.as_slice(), sent.as_slice());
            let pose = SVector::<f64, 2>::new(0.4 + 0.3 * (2.0 * t).sin(), 0.6);
            let tau = d.gravity(&q) + (pose - q) * 0.05 - qd * 0.002;
            sent = tau;
            out.push((t, est, SVector::from(disturbance(t))));
            let h = DT / SUBSTEPS as f64;
            for s in 0..SUBSTEPS {
                let total = tau + SVector::from(disturbance(t + s as f64 * h));
                (q, qd) = d.rk4(&q, &qd, &total, h).unwrap();
            }
        }
        out
    }

    #[test]
    fn a_constant_and_a_sinusoidal_disturbance_are_followed_as_by_a_first_order_filter() {
        let (c, a, w) = (0.003, 0.002, 5.0);
        let rows = run(3000, |t| [c + a * (w * t).sin(), -c]);
        // The steady state of ṙ = K (τ_d − r), computed independently.
        let gain = K / (K * K + w * w).sqrt();
        let lag = (w / K).atan();
        for (t, est, _) in rows.iter().filter(|r| r.0 >= 0.1) {
            let want0 = c + a * gain * (w * t - lag).sin();
            assert!(
                (est[0] - want0).abs() <= 0.01 * a,
                "t = {t}: {} vs {want0}",
                est[0]
            );
            assert!(
                (est[1] + c).abs() <= 1e-3 * c,
                "t = {t}: {} vs {}",
                est[1],
                -c
            );
        }
        // And it started from zero: the first estimate is zero, the second a fraction of τ_d.
        assert_eq!(rows[0].1, SVector::<f64, 2>::zeros());
        assert!(rows[1].1[1].abs() <= (1.0 - (-K * DT).exp()) * c * 1.01);
    }

    #[test]
    fn on_the_model_itself_the_estimate_stays_at_rounding_level() {
        let rows = run(2000, |_| [0.0, 0.0]);
        let worst = rows.iter().map(|r| r.1.abs().max()).fold(0.0, f64::max);
        // The torques are ~1e-2 N m; the trapezoid rule's error is O(Δt²) of β's change.
        assert!(worst <= 1e-8, "{worst:e} N m");
    }

    #[test]
    fn a_repeated_time_or_a_gap_reseeds_without_moving_the_estimate() {
        let finger = Finger::thumb();
        let mut obs = MomentumObserver::<2>::new(&finger, K, DT);
        let (q, qd, tau) = ([0.4, 0.6], [0.0, 0.0], [0.0, 0.0]);
        obs.update(0.0, &q, &qd, &tau);
        // Zero torque while gravity pulls: the "disturbance" is −G, a nonzero estimate.
        let e1 = *obs.update(DT, &q, &qd, &tau);
        assert!(e1.abs().max() > 0.0);
        assert_eq!(*obs.update(DT, &q, &qd, &tau), e1);
        assert_eq!(*obs.update(DT + 10.0 * DT, &q, &qd, &tau), e1);
        assert_eq!(*obs.update(f64::NAN, &q, &qd, &tau), e1);
        obs.reset();
        assert_eq!(*obs.estimate(), SVector::<f64, 2>::zeros());
    }
}
