//! Closed-form finite-horizon solution for a frozen (linear) model, in the overflow-free form of
//! docs/architecture.md §5.
//!
//! With Acl = A − E Pss Hurwitz, D solving Acl D + D Aclᵀ = E, Φ = e^{Acl τ} and W = F − Pss:
//!
//! * P(t) − Pss = Φᵀ S⁻¹ Φ with S = W⁻¹ − D + Φ D Φᵀ. We write S⁻¹ = Y = (I + W G)⁻¹ W with the
//!   finite-horizon Gramian G = Φ D Φᵀ − D ⪰ 0, which is the same quantity but needs no inverse of
//!   W, so F = Pss (W = 0, P(t) = Pss) and singular F − Pss are exact cases, not failures.
//! * The tracking vector's transition matrix Ψ(t, σ) = L e^{Aclᵀ(σ−t)} + Φᵀ Y e^{Acl(tf−σ)} D with
//!   L = I − (P(t) − Pss) D, so
//!   g(t) = L (Φᵀ F z_f + a) + Φᵀ Y (D F z_f + b),
//!   a = ∫₀^τ e^{Aclᵀ s} Q z(t+s) ds,  b = ∫₀^τ e^{Acl(τ−s)} D Q z(t+s) ds.
//!
//! Only decaying exponentials appear. The matrix exponentials are taken of the balanced Acl
//! (an exact power-of-two diagonal similarity), which keeps the scaling-and-squaring short.

use crate::linalg::{expm, lu::solve, lyap};
use nalgebra::{SMatrix, SVector};

use super::SdreError;

/// Balanced closed loop: `b = T⁻¹ Acl T` with `T = diag(t)` of powers of two.
#[derive(Debug, Clone, Copy)]
pub struct Balanced<const N: usize> {
    pub b: SMatrix<f64, N, N>,
    pub t: SVector<f64, N>,
}

impl<const N: usize> Balanced<N> {
    pub fn new(acl: &SMatrix<f64, N, N>) -> Result<Self, SdreError> {
        if !acl.iter().all(|v| v.is_finite()) {
            return Err(SdreError::NotFinite("closed-loop matrix"));
        }
        let mut b = *acl;
        let t = crate::linalg::balance::balance(&mut b);
        Ok(Balanced { b, t })
    }

    /// e^{Acl s} for s ≥ 0 (in original coordinates).
    pub fn exp(&self, s: f64) -> Result<SMatrix<f64, N, N>, SdreError> {
        let e = expm(&(self.b * s)).map_err(|_| SdreError::NotFinite("matrix exponential"))?;
        Ok(self.unbalance(&e))
    }

    /// T X T⁻¹.
    pub fn unbalance(&self, x: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
        SMatrix::from_fn(|i, j| x[(i, j)] * self.t[i] / self.t[j])
    }
}

/// Everything of the frozen finite-horizon problem at horizon τ = tf − t.
#[derive(Debug, Clone, Copy)]
pub struct Horizon<const N: usize> {
    pub tau: f64,
    pub pss: SMatrix<f64, N, N>,
    pub acl: SMatrix<f64, N, N>,
    pub bal: Balanced<N>,
    /// Solution of Acl D + D Aclᵀ = E.
    pub d: SMatrix<f64, N, N>,
    /// e^{Acl τ}.
    pub phi: SMatrix<f64, N, N>,
    /// S⁻¹ = (I + W G)⁻¹ W.
    pub y: SMatrix<f64, N, N>,
    /// P(t).
    pub p: SMatrix<f64, N, N>,
    /// L = I − (P(t) − Pss) D.
    pub l: SMatrix<f64, N, N>,
}

fn sym<const N: usize>(m: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (m + m.transpose()) * 0.5
}

impl<const N: usize> Horizon<N> {
    /// Build the horizon quantities from the steady-state solution `pss` (with `acl = A − E Pss`).
    pub fn new(
        acl: &SMatrix<f64, N, N>,
        e: &SMatrix<f64, N, N>,
        pss: &SMatrix<f64, N, N>,
        f: &SMatrix<f64, N, N>,
        tau: f64,
    ) -> Result<Self, SdreError> {
        let d = lyap(acl, &(-e)).map_err(|_| SdreError::Lyapunov)?;
        Self::with_d(acl, pss, f, tau, &d)
    }

    /// As [`Horizon::new`] with D (the solution of Acl D + D Aclᵀ = E) already known.
    pub fn with_d(
        acl: &SMatrix<f64, N, N>,
        pss: &SMatrix<f64, N, N>,
        f: &SMatrix<f64, N, N>,
        tau: f64,
        d: &SMatrix<f64, N, N>,
    ) -> Result<Self, SdreError> {
        if !(tau.is_finite() && tau >= 0.0) {
            return Err(SdreError::NotFinite("horizon"));
        }
        let bal = Balanced::new(acl)?;
        let phi = bal.exp(tau)?;
        Self::with_phi(acl, pss, f, tau, d, bal, &phi)
    }

    /// As [`Horizon::with_d`] with the balanced closed loop and Φ = e^{Acl τ} (original
    /// coordinates) already known (the preview variant's exponentials give them).
    pub fn with_phi(
        acl: &SMatrix<f64, N, N>,
        pss: &SMatrix<f64, N, N>,
        f: &SMatrix<f64, N, N>,
        tau: f64,
        d: &SMatrix<f64, N, N>,
        bal: Balanced<N>,
        phi: &SMatrix<f64, N, N>,
    ) -> Result<Self, SdreError> {
        let phi = *phi;
        let d = sym(d);
        let id = SMatrix::<f64, N, N>::identity();
        let w = f - pss;
        let gram = sym(&(phi * d * phi.transpose() - d));
        let y = solve(&(id + w * gram), &w).map_err(|_| SdreError::Horizon)?;
        let delta = sym(&(phi.transpose() * y * phi));
        // At τ = 0 the definition P(tf) = F is exact; Pss + (F − Pss) would lose F to rounding
        // when F ≪ Pss (the thesis' F = I is 1e-18 of its R).
        let p = if tau == 0.0 { *f } else { pss + delta };
        let l = id - delta * d;
        if !p.iter().all(|v| v.is_finite()) {
            return Err(SdreError::Horizon);
        }
        Ok(Horizon {
            tau,
            pss: *pss,
            acl: *acl,
            bal,
            d,
            phi,
            y,
            p,
            l,
        })
    }

    /// ∫₀^τ e^{Acl s} ds = Acl⁻¹ (Φ − I).
    pub fn integral(&self) -> Result<SMatrix<f64, N, N>, SdreError> {
        let id = SMatrix::<f64, N, N>::identity();
        solve(&self.acl, &(self.phi - id)).map_err(|_| SdreError::Horizon)
    }

    /// g from the integrals a and b of the module documentation.
    pub fn g_from(
        &self,
        fzf: &SVector<f64, N>,
        a: &SVector<f64, N>,
        b: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.l * (self.phi.transpose() * fzf + a)
            + self.phi.transpose() * (self.y * (self.d * fzf + b))
    }

    /// Steady-state tracking vector gss = −Acl⁻ᵀ Q z.
    pub fn g_steady(&self, qz: &SVector<f64, N>) -> Result<SVector<f64, N>, SdreError> {
        let x = solve(&self.acl.transpose(), qz).map_err(|_| SdreError::Horizon)?;
        Ok(-x)
    }

    /// The thesis' g (with its sign corrected): Φᵀ (F z_f − gss) + gss, evaluated as
    /// Φᵀ F z_f + (∫₀^τ e^{Acl s} ds)ᵀ Q z, the same quantity without the cancellation of gss
    /// against itself near tf.
    pub fn g_thesis(
        &self,
        qz: &SVector<f64, N>,
        fzf: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, SdreError> {
        let ia = self.integral()?;
        Ok(self.phi.transpose() * fzf + ia.transpose() * qz)
    }

    /// The exact g for a reference held at z(t) over [t, tf].
    pub fn g_exact(
        &self,
        qz: &SVector<f64, N>,
        fzf: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, SdreError> {
        let ia = self.integral()?;
        let a = ia.transpose() * qz;
        let b = ia * (self.d * qz);
        Ok(self.g_from(fzf, &a, &b))
    }
}
