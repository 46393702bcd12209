//! The usual alternatives to the SDRE tracker, stepped by the same [`Tracker`] so that a run
//! compares them on the same model, reference and loop (`controller.variant`):
//!
//! * `computed-torque`: the model's inverse dynamics at the measured state, τ = M(q) v +
//!   (C(q, q̇) + diag(b)) q̇ + G(q), with v = z̈ + Kd (ż − q̇) + Kp (z − q). With the exact model
//!   every joint's error obeys ë + Kd ė + Kp e = 0; Kp = ω², Kd = 2ω place both of its poles at
//!   −ω, ω = [`CT_BANDWIDTH`] (critically damped, settling ≈ 6/ω). It starts where the finger
//!   is: over the first [`CT_BLEND`] seconds it tracks z + δ, where δ joins the initial error
//!   (angle and rate) to zero with a cubic Hermite segment, so the PD sees no step in the error
//!   at the start (which otherwise costs a torque kick of 2ω M per rad/s of initial rate error).
//! * `feedforward`: the same PD and start on the inverse dynamics *along the reference*,
//!   τ = M(z)(z̈ + Kd ė + Kp e) + (C(z, ż) + diag(b)) ż + G(z): the model is evaluated where
//!   the finger should be, not where it is (the PD gains scaled by M(z) place the poles of the
//!   error dynamics linearised about the reference at −ω).
//! * `lqr`: one LQ gain, from the SDC model frozen at the first step's reference (z(0), at
//!   rest) with the configured Q and R, never recomputed: u = −R⁻¹ B₀ᵀ P₀ (x − x_ref) and
//!   τ = u + G(q) (gravity cancelled at the measured state, as the SDRE variants do).

use nalgebra::{SMatrix, SVector};

use super::{state_point, Diagnostics, StepInput, Tracker};
use crate::linalg::care::care_with;
use crate::linalg::Spectrum;
use crate::sdre::SdreError;

/// Bandwidth ω (rad/s) of the computed-torque baseline's error dynamics.
pub const CT_BANDWIDTH: f64 = 40.0;

/// Seconds over which computed torque joins the reference from the initial state.
pub const CT_BLEND: f64 = 0.5;

/// Where computed torque started: the time and the initial angle and rate errors x(t0) − z(t0).
#[derive(Debug, Clone, Copy)]
pub struct CtStart<const J: usize> {
    pub t0: f64,
    pub angle: SVector<f64, J>,
    pub rate: SVector<f64, J>,
}

impl<const J: usize> CtStart<J> {
    /// δ, δ̇, δ̈ at t: the initial error carried to zero by t0 + [`CT_BLEND`].
    fn offset(&self, t: f64) -> (SVector<f64, J>, SVector<f64, J>, SVector<f64, J>) {
        let h = CT_BLEND;
        let s = ((t - self.t0) / h).clamp(0.0, 1.0);
        // Cubic Hermite basis: h00 carries the angle, h10 the rate (scaled by h).
        let (h00, h10) = (
            2.0 * s.powi(3) - 3.0 * s * s + 1.0,
            s.powi(3) - 2.0 * s * s + s,
        );
        let (d00, d10) = ((6.0 * s * s - 6.0 * s) / h, 3.0 * s * s - 4.0 * s + 1.0);
        let (dd00, dd10) = ((12.0 * s - 6.0) / (h * h), (6.0 * s - 4.0) / h);
        let live = if s < 1.0 { 1.0 } else { 0.0 };
        (
            (self.angle * h00 + self.rate * (h * h10)) * live,
            (self.angle * d00 + self.rate * d10) * live,
            (self.angle * dd00 + self.rate * dd10) * live,
        )
    }
}

/// The LQ gain K = R⁻¹ B₀ᵀ P₀ (J × N) and its closed loop's diagnostics.
#[derive(Debug, Clone, Copy)]
pub struct LqrGain<const J: usize, const N: usize> {
    pub k: SMatrix<f64, J, N>,
    pub abscissa: f64,
    pub residual: f64,
}

impl<const J: usize, const N: usize, const M: usize, const K: usize> Tracker<J, N, M, K>
where
    SMatrix<f64, N, N>: Spectrum,
{
    /// Computed torque at the measured state; its diagnostics report the error poles.
    pub(super) fn computed_torque(
        &mut self,
        input: &StepInput,
        q: &SVector<f64, J>,
        qd: &SVector<f64, J>,
    ) -> (SVector<f64, J>, Diagnostics) {
        let z = SVector::<f64, J>::from_fn(|i, _| input.z.q[i]);
        let zd = SVector::<f64, J>::from_fn(|i, _| input.z.qd[i]);
        let zdd = SVector::<f64, J>::from_fn(|i, _| input.z.qdd[i]);
        let start = *self.ct_start.get_or_insert(CtStart {
            t0: input.t,
            angle: q - z,
            rate: qd - zd,
        });
        let (d, dd, ddd) = start.offset(input.t);
        let (z, zd, zdd) = (z + d, zd + dd, zdd + ddd);
        if self.variant == crate::sdre::Variant::Feedforward {
            // Along the reference: M(z)(z̈ + Kd ė + Kp e) + (C(z, ż) + diag(b)) ż + G(z).
            let w = CT_BANDWIDTH;
            let v = zdd + (zd - qd) * (2.0 * w) + (z - q) * (w * w);
            let (m, c, g) = self.dynamics.terms(&z, &zd);
            let diagnostics = Diagnostics {
                abscissa: -w,
                ..Diagnostics::default()
            };
            return (m * v + c * zd + g, diagnostics);
        }
        let w = CT_BANDWIDTH;
        let v = zdd + (zd - qd) * (2.0 * w) + (z - q) * (w * w);
        let (m, c, g) = self.dynamics.terms(q, qd);
        let diagnostics = Diagnostics {
            abscissa: -w,
            ..Diagnostics::default()
        };
        (m * v + c * qd + g, diagnostics)
    }

    /// The LQ torque; the gain is computed at the first call after a reset.
    pub(super) fn lqr(
        &mut self,
        input: &StepInput,
        x: &SVector<f64, N>,
        q: &SVector<f64, J>,
        qd: &SVector<f64, J>,
    ) -> Result<(SVector<f64, J>, Diagnostics), SdreError> {
        let cold = self.lqr.is_none();
        let gain = match self.lqr {
            Some(g) => g,
            None => {
                let g = self.lqr_gain(input)?;
                self.lqr = Some(g);
                g
            }
        };
        let (xref, _) = state_point::<N>(input.z);
        let u = -(gain.k * (x - xref));
        let (_, _, grav) = self.dynamics.terms(q, qd);
        let diagnostics = Diagnostics {
            abscissa: gain.abscissa,
            residual: gain.residual,
            cold_start: cold,
            ..Diagnostics::default()
        };
        Ok((u + grav, diagnostics))
    }

    fn lqr_gain(&mut self, input: &StepInput) -> Result<LqrGain<J, N>, SdreError> {
        let z0 = SVector::<f64, J>::from_fn(|i, _| input.z.q[i]);
        let (a, b, e, _) = self.sdc(&z0, &SVector::zeros())?;
        let qm = SMatrix::<f64, N, N>::from_diagonal(&self.q);
        let cache = &mut self.lyap_newton;
        let sol = care_with::<N, M>(&a, &e, &qm, None, &mut |a, c, g| cache.solve(a, c, g))?;
        if sol.abscissa >= 0.0 {
            return Err(SdreError::Unstable(sol.abscissa));
        }
        let bt_p = b.transpose() * sol.p;
        let k = SMatrix::<f64, J, N>::from_fn(|r, c| self.r_inv[r] * bt_p[(r, c)]);
        Ok(LqrGain {
            k,
            abscissa: sol.abscissa,
            residual: sol.residual,
        })
    }
}
