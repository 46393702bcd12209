//! Continuous-time algebraic Riccati equation Aᵀ P + P A − P E P + Q = 0, stabilising solution.
//!
//! Two independent methods:
//! * [`care_sign`]: the matrix sign function of the Hamiltonian with determinant scaling
//!   (Byers 1987), which needs no initial guess;
//! * [`care_newton`]: Newton–Kleinman, a Lyapunov solve per iteration from a stabilising guess,
//!   quadratically convergent. [`bass_initial`] gives such a guess from A and E alone.
//!
//! [`care`] combines them as the controller uses them: a warm Newton start from the previous
//! solution when there is one, the sign function otherwise or when the warm start fails, Newton
//! polishing to a relative residual of 1e-10 or better, and a check that A − E P is Hurwitz.

use super::eig::Spectrum;
use super::lu::{lu_factor, lu_solve, solve, Singular};
use super::lyap::lyap;
use nalgebra::SMatrix;
use thiserror::Error;

/// Relative residual a solution must reach.
pub const RESIDUAL_TOL: f64 = 1e-10;
/// Newton–Kleinman stops once the residual is this far inside the tolerance (one more iteration
/// would only chase rounding).
pub const NEWTON_TARGET: f64 = 1e-11;

/// Why a Riccati solve failed.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum CareError {
    #[error("Riccati input is not finite (NaN or infinity in A, B R⁻¹ Bᵀ or Q)")]
    NotFinite,
    #[error("no stabilising Riccati solution: the pair (A, B) is not stabilisable or (A, Q) has an unobservable mode on the imaginary axis")]
    NotStabilisable,
    #[error("Riccati solver did not converge (relative residual {residual:.2e})")]
    NoConvergence { residual: f64 },
}

/// A stabilising solution with its quality.
#[derive(Debug, Clone, Copy)]
pub struct CareSolution<const N: usize> {
    pub p: SMatrix<f64, N, N>,
    /// ‖Aᵀ P + P A − P E P + Q‖_F / (2‖Aᵀ P‖_F + ‖P E P‖_F + ‖Q‖_F).
    pub residual: f64,
    /// Largest real part of the eigenvalues of A − E P (negative).
    pub abscissa: f64,
    /// Newton iterations taken.
    pub iterations: u32,
    /// True when the sign function was used (no usable warm start).
    pub cold_start: bool,
}

/// Relative residual of P.
pub fn care_residual<const N: usize>(
    a: &SMatrix<f64, N, N>,
    e: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p: &SMatrix<f64, N, N>,
) -> f64 {
    residual_and_pep(a, e, q, p).0
}

/// [`care_residual`] and the P E P it computed (Newton–Kleinman's next right-hand side needs it).
fn residual_and_pep<const N: usize>(
    a: &SMatrix<f64, N, N>,
    e: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p: &SMatrix<f64, N, N>,
) -> (f64, SMatrix<f64, N, N>) {
    let atp = a.transpose() * p;
    let pep = p * e * p;
    let r = atp + atp.transpose() - pep + q;
    let scale = 2.0 * atp.norm() + pep.norm() + q.norm();
    let res = if scale == 0.0 {
        r.norm()
    } else {
        r.norm() / scale
    };
    (res, pep)
}

fn finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
}

fn symmetrize<const N: usize>(p: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (p + p.transpose()) * 0.5
}

/// A Lyapunov solve A X + X Aᵀ + C = 0 with an optional guess of X.
pub type LyapSolve<'a, const N: usize> = dyn FnMut(
        &SMatrix<f64, N, N>,
        &SMatrix<f64, N, N>,
        Option<&SMatrix<f64, N, N>>,
    ) -> Result<SMatrix<f64, N, N>, Singular>
    + 'a;

/// Newton–Kleinman from `p0` (A − E p0 must be Hurwitz for convergence): iterate until the
/// relative residual is below [`NEWTON_TARGET`], stops improving, or `max_iter` is reached.
/// Returns P, its residual and the iterations taken; the caller judges the result.
pub fn care_newton<const N: usize>(
    a: &SMatrix<f64, N, N>,
    e: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p0: &SMatrix<f64, N, N>,
    max_iter: u32,
) -> Result<(SMatrix<f64, N, N>, f64, u32), CareError> {
    newton_with(a, e, q, p0, max_iter, &mut |a, c, _| lyap(a, c), false)
}

/// Newton–Kleinman with a given Lyapunov solver; with `refine` each inner solve is offered the
/// current iterate as its guess.
pub fn newton_with<const N: usize>(
    a: &SMatrix<f64, N, N>,
    e: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p0: &SMatrix<f64, N, N>,
    max_iter: u32,
    solve: &mut LyapSolve<N>,
    refine: bool,
) -> Result<(SMatrix<f64, N, N>, f64, u32), CareError> {
    let mut p = *p0;
    let (mut res, mut pep) = residual_and_pep(a, e, q, &p);
    let mut it = 0;
    while it < max_iter {
        if res <= NEWTON_TARGET {
            break;
        }
        let ak = a - e * p;
        let c = q + pep;
        let next = match solve(&ak.transpose(), &c, refine.then_some(&p)) {
            Ok(x) => symmetrize(&x),
            Err(Singular) => break,
        };
        let (next_res, next_pep) = residual_and_pep(a, e, q, &next);
        it += 1;
        if !next_res.is_finite() {
            break;
        }
        // Quadratic convergence stalls at rounding level; keep the better iterate.
        if next_res >= res && res <= RESIDUAL_TOL {
            break;
        }
        p = next;
        res = next_res;
        pep = next_pep;
    }
    Ok((p, res, it))
}

/// A stabilising initial guess for Newton–Kleinman (Bass' method): with β > ‖A‖ so that
/// −(A + βI) is Hurwitz, Z solves (A + βI) Z + Z (A + βI)ᵀ = 2E, and A − E Z⁻¹ is Hurwitz when
/// (A, B) is controllable. Returns Z⁻¹.
pub fn bass_initial<const N: usize>(
    a: &SMatrix<f64, N, N>,
    e: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, CareError> {
    let beta = a.norm() + 1.0;
    let shifted = a + SMatrix::<f64, N, N>::identity() * beta;
    let z = lyap(&shifted, &(e * -2.0)).map_err(|_| CareError::NotStabilisable)?;
    let p0 = super::lu::inverse(&z).map_err(|_| CareError::NotStabilisable)?;
    Ok(symmetrize(&p0))
}

/// Stabilising solution by the matrix sign function of H = [[A, −E], [−Q, −Aᵀ]] (M = 2N),
/// unpolished: P from the least-squares solution of [W12; W22 + I] P = −[W11 + I; W21].
pub fn care_sign<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    e: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, CareError> {
    const { assert!(M == 2 * N, "the Hamiltonian is 2N × 2N") };
    if !(finite(a) && finite(e) && finite(q)) {
        return Err(CareError::NotFinite);
    }
    let mut z = SMatrix::<f64, M, M>::zeros();
    z.fixed_view_mut::<N, N>(0, 0).copy_from(a);
    z.fixed_view_mut::<N, N>(0, N).copy_from(&(-e));
    z.fixed_view_mut::<N, N>(N, 0).copy_from(&(-q));
    z.fixed_view_mut::<N, N>(N, N).copy_from(&(-a.transpose()));
    let id = SMatrix::<f64, M, M>::identity();
    let mut converged = false;
    let mut scaling = true;
    for _ in 0..100 {
        let mut lu = z;
        let mut piv = [0usize; M];
        lu_factor(lu.as_mut_slice(), M, M, &mut piv).map_err(|_| CareError::NotStabilisable)?;
        let mut inv = id;
        for j in 0..M {
            lu_solve(lu.as_slice(), M, M, &piv, inv.column_mut(j).as_mut_slice());
        }
        let c = if scaling {
            let log_det: f64 = (0..M).map(|k| lu[(k, k)].abs().ln()).sum();
            (-log_det / M as f64).exp()
        } else {
            1.0
        };
        let next = (z * c + inv * (1.0 / c)) * 0.5;
        if !finite(&next) {
            return Err(CareError::NotStabilisable);
        }
        let change = super::expm::norm1(&(next - z)) / super::expm::norm1(&next);
        z = next;
        if change < 1e-2 {
            scaling = false;
        }
        if change < 1e-13 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(CareError::NotStabilisable);
    }
    let w11 = z.fixed_view::<N, N>(0, 0).into_owned();
    let w12 = z.fixed_view::<N, N>(0, N).into_owned();
    let w21 = z.fixed_view::<N, N>(N, 0).into_owned();
    let w22 = z.fixed_view::<N, N>(N, N).into_owned();
    let idn = SMatrix::<f64, N, N>::identity();
    let lhs_top = w12;
    let lhs_bot = w22 + idn;
    let rhs_top = -(w11 + idn);
    let rhs_bot = -w21;
    let normal = lhs_top.transpose() * lhs_top + lhs_bot.transpose() * lhs_bot;
    let rhs = lhs_top.transpose() * rhs_top + lhs_bot.transpose() * rhs_bot;
    let p = solve(&normal, &rhs).map_err(|_| CareError::NotStabilisable)?;
    Ok(symmetrize(&p))
}

/// The stabilising solution as the controller needs it (see the module documentation).
/// `warm` is a previous solution for a nearby problem, if any.
pub fn care<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    e: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    warm: Option<&SMatrix<f64, N, N>>,
) -> Result<CareSolution<N>, CareError>
where
    SMatrix<f64, N, N>: Spectrum,
{
    care_with::<N, M>(a, e, q, warm, &mut |a, c, _| lyap(a, c))
}

/// [`care`] with a given Lyapunov solver (the controller passes one that keeps its
/// factorisation from period to period, see [`super::lyap::LyapCache`]).
pub fn care_with<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    e: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    warm: Option<&SMatrix<f64, N, N>>,
    solve: &mut LyapSolve<N>,
) -> Result<CareSolution<N>, CareError>
where
    SMatrix<f64, N, N>: Spectrum,
{
    care_checked::<N, M>(a, e, q, warm, solve, &mut |acl| acl.spectral_abscissa())
}

/// The spectral abscissa of a closed loop A − E P (`None`: not finite).
pub type Abscissa<'a, const N: usize> = dyn FnMut(&SMatrix<f64, N, N>) -> Option<f64> + 'a;

/// [`care_with`] with a given spectral abscissa: it is called on A − E P of every candidate
/// whose residual passes, the accepted solution's last (the tracker keeps the balanced closed
/// loop it computes there for its horizon).
pub fn care_checked<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    e: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    warm: Option<&SMatrix<f64, N, N>>,
    solve: &mut LyapSolve<N>,
    abscissa: &mut Abscissa<N>,
) -> Result<CareSolution<N>, CareError>
where
    SMatrix<f64, N, N>: Spectrum,
{
    if !(finite(a) && finite(e) && finite(q)) {
        return Err(CareError::NotFinite);
    }
    let mut accept = |p: &SMatrix<f64, N, N>, res: f64| -> Option<f64> {
        if res.is_finite() && res <= RESIDUAL_TOL {
            let abscissa = abscissa(&(a - e * p))?;
            (abscissa < 0.0).then_some(abscissa)
        } else {
            None
        }
    };
    if let Some(p0) = warm {
        if let Ok((p, res, it)) = newton_with(a, e, q, p0, 4, solve, true) {
            if let Some(abscissa) = accept(&p, res) {
                return Ok(CareSolution {
                    p,
                    residual: res,
                    abscissa,
                    iterations: it,
                    cold_start: false,
                });
            }
        }
    }
    let p0 = care_sign::<N, M>(a, e, q)?;
    let (p, res, it) = newton_with(a, e, q, &p0, 30, solve, false)?;
    match accept(&p, res) {
        Some(abscissa) => Ok(CareSolution {
            p,
            residual: res,
            abscissa,
            iterations: it,
            cold_start: true,
        }),
        None => {
            let stable = (a - e * p).spectral_abscissa().is_some_and(|s| s < 0.0);
            if stable {
                Err(CareError::NoConvergence { residual: res })
            } else {
                Err(CareError::NotStabilisable)
            }
        }
    }
}
