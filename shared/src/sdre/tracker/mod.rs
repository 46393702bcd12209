//! One controller step: SDC model at the current state, Riccati, Lyapunov, exponential, g, torque.

use std::time::Instant;

use nalgebra::{SMatrix, SVector};

use super::horizon::Balanced;
use super::horizon::Horizon;
use super::parts::{Laps, NoLaps, Part};
use super::preview::{preview_integrals_with, state_point, Exponentials};
use super::{SdreError, Variant};
use crate::linalg::care::care_checked;
use crate::linalg::eig::{abscissa_warm, Shifts};
use crate::linalg::lyap::LyapCache;
use crate::linalg::{inverse, Spectrum};
use crate::model::{Dynamics, Finger, MAX_JOINTS};
use crate::reference::RefPoint;

mod ahead;
mod baseline;
pub use ahead::Gains;
pub use baseline::{CtStart, LqrGain, CT_BANDWIDTH, CT_BLEND};

/// Cost weights in SI, diagonal, state order for Q and F (x = [q1, q̇1, q2, q̇2, …]).
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    pub q: Vec<f64>,
    pub r: Vec<f64>,
    pub f: Vec<f64>,
}

impl Weights {
    /// The thesis' thumb weights (R converted to SI: × 1e14), F = I.
    pub fn thesis_thumb() -> Self {
        Weights {
            q: vec![1e15, 1e10, 1e15, 1e10],
            r: vec![1e18, 1e18],
            f: vec![1.0; 4],
        }
    }
    /// The thesis' index weights (R converted to SI), F = I.
    pub fn thesis_index() -> Self {
        Weights {
            q: [0.7e8, 7.7e2].repeat(3),
            r: vec![0.2e-2 * 1e14; 3],
            f: vec![1.0; 6],
        }
    }
}

/// What one step takes.
#[derive(Debug, Clone, Copy)]
pub struct StepInput<'a> {
    /// Time t (s).
    pub t: f64,
    /// Joint angles (rad) and rates (rad/s); the first `joints` entries are used.
    pub q: &'a [f64],
    pub qd: &'a [f64],
    /// Reference at t and at tf.
    pub z: &'a RefPoint,
    pub z_final: &'a RefPoint,
    /// Preview window: points at t, t + spacing, … (the `preview` variant only).
    pub preview: &'a [RefPoint],
    pub spacing: f64,
}

/// Per-step diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Diagnostics {
    /// Largest real part of the eigenvalues of A − E Pss (1/s).
    pub abscissa: f64,
    /// Relative residual of the algebraic Riccati equation.
    pub residual: f64,
    /// Wall time of the step (ns).
    pub solve_ns: u64,
    /// Newton–Kleinman iterations; `cold_start` when the sign function was needed.
    pub newton_iterations: u32,
    pub cold_start: bool,
}

/// Result of one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepOutput {
    /// Joint torques (N m).
    pub tau: [f64; MAX_JOINTS],
    pub diagnostics: Diagnostics,
}

/// The tracker for J joints, N = 2J states, M = 4J (Hamiltonian size), K = N(N+1)/2 (unknowns
/// of a symmetric Lyapunov equation).
#[derive(Debug, Clone)]
pub struct Tracker<const J: usize, const N: usize, const M: usize, const K: usize> {
    dynamics: Dynamics<J>,
    variant: Variant,
    tf: f64,
    q: SVector<f64, N>,
    r_inv: SVector<f64, J>,
    f: SVector<f64, N>,
    /// The last steady-state solutions (newest first, `history` of them valid), for an
    /// extrapolated warm start.
    warm: [SMatrix<f64, N, N>; 3],
    /// The last D solutions, likewise.
    warm_d: [SMatrix<f64, N, N>; 3],
    history: usize,
    /// Lyapunov factorisations kept from period to period: Newton–Kleinman's and D's.
    lyap_newton: LyapCache<N, K>,
    lyap_d: LyapCache<N, K>,
    /// The last closed loop's eigenvalues, the next stability check's first shifts.
    shifts: Shifts<N>,
    /// The `lqr` baseline's gain, once computed.
    lqr: Option<LqrGain<J, N>>,
    /// Where the `computed-torque` baseline started.
    ct_start: Option<CtStart<J>>,
    /// Gains computed ahead for the next period ([`Tracker::prepare`]).
    ahead: Option<Gains<N>>,
}

/// Quadratic extrapolation from the newest three values (fewer when fewer are known).
fn extrapolate<const N: usize>(
    h: &[SMatrix<f64, N, N>; 3],
    known: usize,
) -> Option<SMatrix<f64, N, N>> {
    let [p1, p2, p3] = h;
    match known {
        0 => None,
        1 => Some(*p1),
        2 => Some(p1 * 2.0 - p2),
        _ => Some(p1 * 3.0 - p2 * 3.0 + p3),
    }
}

impl<const J: usize, const N: usize, const M: usize, const K: usize> Tracker<J, N, M, K>
where
    SMatrix<f64, N, N>: Spectrum,
{
    /// Weights are scaled by their common largest entry (docs/architecture.md §5); `weights` must have
    /// N, J and N entries, all finite, Q and F ≥ 0, R > 0 (validated by the configuration).
    pub fn new(finger: &Finger, weights: &Weights, variant: Variant, tf: f64) -> Self {
        const { assert!(N == 2 * J && M == 4 * J) };
        let scale = weights
            .q
            .iter()
            .chain(&weights.r)
            .chain(&weights.f)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = if scale > 0.0 { scale } else { 1.0 };
        Tracker {
            dynamics: finger.dynamics::<J>(),
            variant,
            tf,
            q: SVector::from_fn(|i, _| weights.q[i] / scale),
            r_inv: SVector::from_fn(|i, _| scale / weights.r[i]),
            f: SVector::from_fn(|i, _| weights.f[i] / scale),
            warm: [SMatrix::zeros(); 3],
            warm_d: [SMatrix::zeros(); 3],
            history: 0,
            lyap_newton: LyapCache::new(),
            lyap_d: LyapCache::new(),
            shifts: Shifts::default(),
            lqr: None,
            ct_start: None,
            ahead: None,
        }
    }

    /// Lyapunov factorisations so far (Newton–Kleinman's, D's); the rest were refinements.
    pub fn factorisations(&self) -> (u64, u64) {
        (self.lyap_newton.factorisations, self.lyap_d.factorisations)
    }

    /// Forget the warm start (a new run).
    pub fn reset(&mut self) {
        self.history = 0;
        self.lqr = None;
        self.ct_start = None;
        self.ahead = None;
        self.lyap_newton.invalidate();
        self.lyap_d.invalidate();
        self.shifts = Shifts::default();
    }

    /// The SDC pair at a state: A(x), B(x), E = B R⁻¹ Bᵀ, and G(q).
    #[allow(clippy::type_complexity)]
    pub fn sdc(
        &self,
        q: &SVector<f64, J>,
        qd: &SVector<f64, J>,
    ) -> Result<
        (
            SMatrix<f64, N, N>,
            SMatrix<f64, N, J>,
            SMatrix<f64, N, N>,
            SVector<f64, J>,
        ),
        SdreError,
    > {
        let (m, c, g) = self.dynamics.terms(q, qd);
        let minv = inverse(&m).map_err(|_| SdreError::SingularInertia)?;
        let mc = minv * c;
        let mut a = SMatrix::<f64, N, N>::zeros();
        let mut b = SMatrix::<f64, N, J>::zeros();
        for k in 0..J {
            a[(2 * k, 2 * k + 1)] = 1.0;
            for j in 0..J {
                a[(2 * k + 1, 2 * j + 1)] = -mc[(k, j)];
                b[(2 * k + 1, j)] = minv[(k, j)];
            }
        }
        let mut e = SMatrix::<f64, N, N>::zeros();
        for k in 0..J {
            for j in 0..J {
                let mut v = 0.0;
                for l in 0..J {
                    v += minv[(k, l)] * self.r_inv[l] * minv[(j, l)];
                }
                e[(2 * k + 1, 2 * j + 1)] = v;
            }
        }
        Ok((a, b, e, g))
    }

    /// Scaled diagonal weights (Q, R⁻¹, F).
    pub fn scaled_weights(&self) -> (SVector<f64, N>, SVector<f64, J>, SVector<f64, N>) {
        (self.q, self.r_inv, self.f)
    }

    /// P(t) and g(t) of the finite-horizon variants at `input`, with the closed loop `acl`,
    /// Pss and E of this step; `known` warm solutions of D are extrapolated.
    fn finite_horizon(
        &mut self,
        input: &StepInput,
        (acl, bal): (&SMatrix<f64, N, N>, Option<Balanced<N>>),
        pss: &SMatrix<f64, N, N>,
        e: &SMatrix<f64, N, N>,
        known: usize,
        laps: &mut impl Laps,
    ) -> Result<(SMatrix<f64, N, N>, SVector<f64, N>), SdreError> {
        let tau = (self.tf - input.t).max(0.0);
        let fm = SMatrix::<f64, N, N>::from_diagonal(&self.f);
        let d_guess = extrapolate(&self.warm_d, known);
        let d = self
            .lyap_d
            .solve(acl, &(-e), d_guess.as_ref())
            .map_err(|_| SdreError::Lyapunov)?;
        let [d1, d2, _] = self.warm_d;
        self.warm_d = [d, d1, d2];
        self.history = (known + 1).min(3);
        laps.lap(Part::Lyapunov);
        if self.variant == Variant::Preview {
            let bal = match bal {
                Some(b) => b,
                None => Balanced::new(acl)?,
            };
            return self.preview(input, (acl, bal), pss, &fm, tau, &d, laps);
        }
        let hz = Horizon::with_d(acl, pss, &fm, tau, &d)?;
        laps.lap(Part::Horizon);
        let (z, _) = state_point::<N>(input.z);
        let (zf, _) = state_point::<N>(input.z_final);
        let qz = self.q.component_mul(&z);
        let fzf = self.f.component_mul(&zf);
        let g = match self.variant {
            Variant::Thesis => hz.g_thesis(&qz, &fzf)?,
            Variant::Exact => hz.g_exact(&qz, &fzf)?,
            // `preview` returned above, with its own exponentials.
            Variant::Regulator
            | Variant::Preview
            | Variant::Infinite
            | Variant::ComputedTorque
            | Variant::Feedforward
            | Variant::Lqr => SVector::<f64, N>::zeros(),
        };
        laps.lap(Part::Tracking);
        Ok((hz.p, g))
    }

    /// P(t) and g(t) of the `preview` variant: the window's exponentials first (they give Φ
    /// as well), then the horizon, then the integrals.
    #[allow(clippy::too_many_arguments)]
    fn preview(
        &self,
        input: &StepInput,
        (acl, bal): (&SMatrix<f64, N, N>, Balanced<N>),
        pss: &SMatrix<f64, N, N>,
        fm: &SMatrix<f64, N, N>,
        tau: f64,
        d: &SMatrix<f64, N, N>,
        laps: &mut impl Laps,
    ) -> Result<(SMatrix<f64, N, N>, SVector<f64, N>), SdreError> {
        let (points, h) = (input.preview, input.spacing);
        if points.len() < 2 || !(h.is_finite() && h > 0.0) {
            return Err(SdreError::Preview);
        }
        let ex = Exponentials::new(&bal.b, tau, points.len() - 1, h)?;
        let phi = bal.unbalance(&ex.phi);
        let hz = Horizon::with_phi(acl, pss, fm, tau, d, bal, &phi)?;
        laps.lap(Part::Horizon);
        let (zf, _) = state_point::<N>(input.z_final);
        let fzf = self.f.component_mul(&zf);
        let (ia, ib) = preview_integrals_with(&hz, &ex, &self.q, points, h)?;
        let g = hz.g_from(&fzf, &ia, &ib);
        laps.lap(Part::Tracking);
        Ok((hz.p, g))
    }

    /// One controller step.
    pub fn step(&mut self, input: &StepInput) -> Result<StepOutput, SdreError> {
        self.step_with(input, &mut NoLaps)
    }

    /// One controller step, marking the end of each part on `laps`.
    pub fn step_with(
        &mut self,
        input: &StepInput,
        laps: &mut impl Laps,
    ) -> Result<StepOutput, SdreError> {
        let start = Instant::now();
        self.ahead = None;
        let (q, qd) = state_of::<J>(input)?;
        match self.variant {
            Variant::ComputedTorque | Variant::Feedforward => {
                let (torque, d) = self.computed_torque(input, &q, &qd);
                return finish(&torque, d, start);
            }
            Variant::Lqr => {
                let (torque, d) = self.lqr(input, &interleave(&q, &qd), &q, &qd)?;
                return finish(&torque, d, start);
            }
            _ => {}
        }
        let (a, b, e, grav) = self.sdc(&q, &qd)?;
        laps.lap(Part::Model);
        let gains = self.gains(input, &a, &e, laps)?;
        let x = interleave(&q, &qd);
        let u = -(b.transpose() * (gains.p * x - gains.g)).component_mul(&self.r_inv);
        let out = finish(&(u + grav), gains.diagnostics, start);
        laps.lap(Part::Law);
        out
    }

    /// P and g of the SDRE variants at `input` for the SDC pair (`a`, `e`) of its state.
    fn gains(
        &mut self,
        input: &StepInput,
        a: &SMatrix<f64, N, N>,
        e: &SMatrix<f64, N, N>,
        laps: &mut impl Laps,
    ) -> Result<Gains<N>, SdreError> {
        let qm = SMatrix::<f64, N, N>::from_diagonal(&self.q);
        // Warm start: the last solutions extrapolated quadratically (the state moves smoothly
        // from period to period, so one Newton–Kleinman iteration then reaches rounding level);
        // a poor guess only costs the cold solve.
        let guess = extrapolate(&self.warm, self.history);
        let cache = &mut self.lyap_newton;
        let shifts = &mut self.shifts;
        // The stability check forms and balances the closed loop; the horizon reuses both.
        let mut balanced: Option<(SMatrix<f64, N, N>, Balanced<N>)> = None;
        let sol = care_checked::<N, M>(
            a,
            e,
            &qm,
            guess.as_ref(),
            &mut |a, c, g| cache.solve(a, c, g),
            &mut |acl| {
                let b = Balanced::new(acl).ok()?;
                let s = abscissa_warm(&b.b, shifts);
                balanced = Some((*acl, b));
                s
            },
        )?;
        let known = if sol.cold_start { 0 } else { self.history };
        let [p1, p2, _] = self.warm;
        self.warm = [sol.p, p1, p2];
        let pss = sol.p;
        let (acl, balanced) = match balanced {
            Some((acl, b)) => (acl, Some(b)),
            None => (a - e * pss, None),
        };
        if sol.abscissa >= 0.0 {
            return Err(SdreError::Unstable(sol.abscissa));
        }
        laps.lap(Part::Riccati);
        let (p, g) = if self.variant == Variant::Infinite {
            self.history = (known + 1).min(3);
            let (z, _) = state_point::<N>(input.z);
            let qz = self.q.component_mul(&z);
            let gss =
                -crate::linalg::solve(&acl.transpose(), &qz).map_err(|_| SdreError::Horizon)?;
            laps.lap(Part::Tracking);
            (pss, gss)
        } else {
            self.finite_horizon(input, (&acl, balanced), &pss, e, known, laps)?
        };
        let diagnostics = Diagnostics {
            abscissa: sol.abscissa,
            residual: sol.residual,
            solve_ns: 0,
            newton_iterations: sol.iterations,
            cold_start: sol.cold_start,
        };
        Ok(Gains { p, g, diagnostics })
    }
}

/// The state of a step's input, checked finite.
fn state_of<const J: usize>(
    input: &StepInput,
) -> Result<(SVector<f64, J>, SVector<f64, J>), SdreError> {
    let q = SVector::<f64, J>::from_fn(|i, _| input.q[i]);
    let qd = SVector::<f64, J>::from_fn(|i, _| input.qd[i]);
    if !(input.t.is_finite() && q.iter().chain(qd.iter()).all(|v| v.is_finite())) {
        return Err(SdreError::NotFinite("state"));
    }
    Ok((q, qd))
}

/// The state vector x = [q1, q̇1, q2, q̇2, …].
fn interleave<const J: usize, const N: usize>(
    q: &SVector<f64, J>,
    qd: &SVector<f64, J>,
) -> SVector<f64, N> {
    let mut x = SVector::<f64, N>::zeros();
    for k in 0..J {
        x[2 * k] = q[k];
        x[2 * k + 1] = qd[k];
    }
    x
}

/// The step's output: the torques if finite, with the diagnostics and the step's wall time.
fn finish<const J: usize>(
    torque: &SVector<f64, J>,
    mut diagnostics: Diagnostics,
    start: Instant,
) -> Result<StepOutput, SdreError> {
    if !torque.iter().all(|v| v.is_finite()) {
        return Err(SdreError::NotFinite("torque"));
    }
    let mut out = StepOutput::default();
    for k in 0..J {
        out.tau[k] = torque[k];
    }
    diagnostics.solve_ns = start.elapsed().as_nanos() as u64;
    out.diagnostics = diagnostics;
    Ok(out)
}

/// A tracker for any supported joint count (one per process, so the size spread of the
/// variants does not matter).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum AnyTracker {
    J1(Tracker<1, 2, 4, 3>),
    J2(Tracker<2, 4, 8, 10>),
    J3(Tracker<3, 6, 12, 21>),
    J4(Tracker<4, 8, 16, 36>),
}

macro_rules! each {
    ($s:expr, $t:ident => $e:expr) => {
        match $s {
            AnyTracker::J1($t) => $e,
            AnyTracker::J2($t) => $e,
            AnyTracker::J3($t) => $e,
            AnyTracker::J4($t) => $e,
        }
    };
}

impl AnyTracker {
    /// Weights must already be validated against the joint count.
    pub fn new(finger: &Finger, weights: &Weights, variant: Variant, tf: f64) -> Self {
        match finger.joints() {
            1 => AnyTracker::J1(Tracker::new(finger, weights, variant, tf)),
            2 => AnyTracker::J2(Tracker::new(finger, weights, variant, tf)),
            3 => AnyTracker::J3(Tracker::new(finger, weights, variant, tf)),
            _ => AnyTracker::J4(Tracker::new(finger, weights, variant, tf)),
        }
    }
    pub fn step(&mut self, input: &StepInput) -> Result<StepOutput, SdreError> {
        each!(self, t => t.step(input))
    }
    pub fn step_with(
        &mut self,
        input: &StepInput,
        laps: &mut impl Laps,
    ) -> Result<StepOutput, SdreError> {
        each!(self, t => t.step_with(input, laps))
    }
    pub fn computes_ahead(&self) -> bool {
        each!(self, t => t.computes_ahead())
    }
    pub fn prepare_with(
        &mut self,
        input: &StepInput,
        laps: &mut impl Laps,
    ) -> Result<(), SdreError> {
        each!(self, t => t.prepare_with(input, laps))
    }
    pub fn discard_gains(&mut self) {
        each!(self, t => t.discard_gains())
    }
    pub fn apply(&mut self, q: &[f64], qd: &[f64]) -> Option<Result<StepOutput, SdreError>> {
        each!(self, t => t.apply(q, qd))
    }
    /// The model's state one period `dt` ahead under `tau` (RK4), for a prediction; `None`
    /// when the integration fails.
    pub fn predict(
        &self,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        dt: f64,
    ) -> Option<([f64; MAX_JOINTS], [f64; MAX_JOINTS])> {
        each!(self, t => t.predict(q, qd, tau, dt))
    }
    pub fn reset(&mut self) {
        each!(self, t => t.reset())
    }
}
