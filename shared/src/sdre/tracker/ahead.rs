//! Gains computed ahead of the sample (`controller.schedule = "predicted"`): while it waits for
//! the next period, the controller solves the SDRE at the state it predicts for that period
//! ([`Tracker::prepare`]); when the measured state arrives only the control law remains
//! ([`Tracker::apply`]): u = −R⁻¹ B(q)ᵀ (P x − g) + G(q) with B and G at the measured angles,
//! a mass matrix, its inverse and a few matrix-vector products.

use std::time::Instant;

use nalgebra::{SMatrix, SVector};

use super::{finish, interleave, state_of, Diagnostics, StepInput, StepOutput, Tracker};
use crate::linalg::{inverse, Spectrum};
use crate::model::MAX_JOINTS;
use crate::sdre::parts::{Laps, NoLaps, Part};
use crate::sdre::{SdreError, Variant};

/// What the SDRE part of a step gives the control law: P(t), g(t) and the diagnostics of the
/// solve.
#[derive(Debug, Clone, Copy)]
pub struct Gains<const N: usize> {
    pub p: SMatrix<f64, N, N>,
    pub g: SVector<f64, N>,
    pub diagnostics: Diagnostics,
}

impl<const J: usize, const N: usize, const M: usize, const K: usize> Tracker<J, N, M, K>
where
    SMatrix<f64, N, N>: Spectrum,
{
    /// Whether this variant solves an SDRE whose gains can be computed ahead (the baselines
    /// are cheaper than the control law alone and always step on the measured state).
    pub fn computes_ahead(&self) -> bool {
        !matches!(
            self.variant,
            Variant::ComputedTorque | Variant::Feedforward | Variant::Lqr
        )
    }

    /// Solve the SDRE for `input` (a predicted state and the next period's reference) and keep
    /// the gains for [`Tracker::apply`]. Nothing is kept for a baseline or when the solve fails
    /// (the error is returned; the next step then solves in full).
    pub fn prepare(&mut self, input: &StepInput) -> Result<(), SdreError> {
        self.prepare_with(input, &mut NoLaps)
    }

    /// [`Tracker::prepare`], marking the end of each part on `laps`.
    pub fn prepare_with(
        &mut self,
        input: &StepInput,
        laps: &mut impl Laps,
    ) -> Result<(), SdreError> {
        self.ahead = None;
        if !self.computes_ahead() {
            return Ok(());
        }
        let (q, qd) = state_of::<J>(input)?;
        let (a, _, e, _) = self.sdc(&q, &qd)?;
        laps.lap(Part::Model);
        self.ahead = Some(self.gains(input, &a, &e, laps)?);
        Ok(())
    }

    /// Drop the gains computed ahead.
    pub fn discard_gains(&mut self) {
        self.ahead = None;
    }

    /// The torque from the gains computed ahead at the measured state (`q`, `qd`); `None` when
    /// there are none (the caller then steps in full). The gains are used once.
    pub fn apply(&mut self, q: &[f64], qd: &[f64]) -> Option<Result<StepOutput, SdreError>> {
        let start = Instant::now();
        let gains = self.ahead.take()?;
        let q = SVector::<f64, J>::from_fn(|i, _| q[i]);
        let qd = SVector::<f64, J>::from_fn(|i, _| qd[i]);
        if !q.iter().chain(qd.iter()).all(|v| v.is_finite()) {
            return Some(Err(SdreError::NotFinite("state")));
        }
        Some(self.law(&q, &qd, &gains, start))
    }

    /// u = −R⁻¹ B(q)ᵀ (P x − g) + G(q) at the measured state.
    fn law(
        &self,
        q: &SVector<f64, J>,
        qd: &SVector<f64, J>,
        gains: &Gains<N>,
        start: Instant,
    ) -> Result<StepOutput, SdreError> {
        let minv =
            inverse(&self.dynamics.mass_matrix(q)).map_err(|_| SdreError::SingularInertia)?;
        let grav = self.dynamics.gravity(q);
        let v = gains.p * interleave::<J, N>(q, qd) - gains.g;
        // Bᵀ v with B = [0; M⁻¹] interleaved: only the rate rows of v enter.
        let u = SVector::<f64, J>::from_fn(|j, _| {
            let mut s = 0.0;
            for k in 0..J {
                s += minv[(k, j)] * v[2 * k + 1];
            }
            -s * self.r_inv[j]
        });
        finish(&(u + grav), gains.diagnostics, start)
    }
}

impl<const J: usize, const N: usize, const M: usize, const K: usize> Tracker<J, N, M, K> {
    /// The model's state `dt` ahead of (`q`, `qd`) under the torques `tau` held: one step of
    /// the plant's integrator on the controller's model.
    pub fn predict(
        &self,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        dt: f64,
    ) -> Option<([f64; MAX_JOINTS], [f64; MAX_JOINTS])> {
        let (mut qo, mut qdo, mut t) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        qo[..J].copy_from_slice(&q[..J]);
        qdo[..J].copy_from_slice(&qd[..J]);
        t[..J].copy_from_slice(&tau[..J]);
        crate::plant::advance(&self.dynamics, &mut qo, &mut qdo, &t, dt, 1).then_some((qo, qdo))
    }
}
