//! Algebraic Lyapunov equation A X + X Aᵀ + C = 0 for symmetric C and X.
//!
//! The symmetric unknowns (N(N+1)/2 of them, at most 36 for the 8-state model) form one
//! Kronecker system, solved by LU with partial pivoting on the stack. For the sizes of a finger
//! this is as fast as Bartels–Stewart and has no Schur form to get wrong; [`LyapCache`] keeps the
//! factors for the next, nearby operator.

use super::lu::{lu_factor, lu_solve_recip, pivot_reciprocals, Singular};
use nalgebra::{SMatrix, SVector};

#[inline]
fn sym_index(n: usize, i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    // Row-major packing of the upper triangle.
    i * n - i * (i + 1) / 2 + j
}

/// Solve A X + X Aᵀ + C = 0. Fails when A has eigenvalues λi + λj = 0 (the equation is singular)
/// or the input is not finite.
pub fn lyap<const N: usize>(
    a: &SMatrix<f64, N, N>,
    c: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, Singular> {
    // The Kronecker buffer is sized for this N (zeroing a buffer for 8 states on every call of a
    // 2-state problem would cost more than the solve).
    match N {
        1 => lyap_in::<N, 1>(a, c),
        2 => lyap_in::<N, 3>(a, c),
        3 => lyap_in::<N, 6>(a, c),
        4 => lyap_in::<N, 10>(a, c),
        5 => lyap_in::<N, 15>(a, c),
        6 => lyap_in::<N, 21>(a, c),
        7 => lyap_in::<N, 28>(a, c),
        8 => lyap_in::<N, 36>(a, c),
        _ => panic!("Lyapunov solver supports at most 8 states"),
    }
}

/// The Kronecker system of M = N(N+1)/2 unknowns, solved by the fixed-size LU.
fn lyap_in<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    c: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, Singular> {
    let mut cache = LyapCache::<N, M>::new();
    cache.solve(a, c, None)
}

fn kronecker<const N: usize, const M: usize>(a: &SMatrix<f64, N, N>) -> SMatrix<f64, M, M> {
    let mut k = SMatrix::<f64, M, M>::zeros();
    for i in 0..N {
        for j in i..N {
            let r = sym_index(N, i, j);
            // (A X)_ij = Σ_k A_ik X_kj ; (X Aᵀ)_ij = Σ_k X_ik A_jk.
            for q in 0..N {
                k[(r, sym_index(N, q, j))] += a[(i, q)];
                k[(r, sym_index(N, i, q))] += a[(j, q)];
            }
        }
    }
    k
}

fn pack<const N: usize, const M: usize>(x: &SMatrix<f64, N, N>) -> SVector<f64, M> {
    let mut v = SVector::<f64, M>::zeros();
    for i in 0..N {
        for j in i..N {
            v[sym_index(N, i, j)] = 0.5 * (x[(i, j)] + x[(j, i)]);
        }
    }
    v
}

fn unpack<const N: usize, const M: usize>(v: &SVector<f64, M>) -> SMatrix<f64, N, N> {
    let mut x = SMatrix::<f64, N, N>::zeros();
    for i in 0..N {
        for j in i..N {
            let e = v[sym_index(N, i, j)];
            x[(i, j)] = e;
            x[(j, i)] = e;
        }
    }
    x
}

/// Relative residual a refined solution must reach (a direct solve gets close to rounding).
pub const REFINE_TOL: f64 = 1e-13;

/// Corrections after which a refined solve leaves its factors for the next call to replace: the
/// operator has drifted so far from the factored one that each correction gains only about three
/// digits, and a fresh factorisation (the cost of about three corrections) pays for itself within
/// a few periods. Measured on the thesis' thumb and index (`preview`, 40,000 steps): 4.2–4.3
/// residuals per solve and a refactorisation every 200–290 solves without it, 3.0 and one
/// every 20–30 with it, the step 5–6 % faster.
pub const REFACTOR_AFTER: usize = 3;

/// A Lyapunov solver for an operator that changes slowly from call to call (the controller's,
/// period after period). It keeps the LU factors of the last Kronecker matrix it built and
/// answers a nearby problem by iterative refinement from a guess with those factors; when
/// refinement does not reach [`REFINE_TOL`] in a few sweeps it refactors for the new operator,
/// and after a solve that took [`REFACTOR_AFTER`] corrections the next call refactors first.
/// Either way the returned X meets the tolerance or is a direct solve.
#[derive(Debug, Clone)]
pub struct LyapCache<const N: usize, const M: usize> {
    lu: SMatrix<f64, M, M>,
    piv: [usize; M],
    /// The reciprocals of U's diagonal.
    recip: [f64; M],
    valid: bool,
    /// Factorisations performed (for diagnostics and tests).
    pub factorisations: u64,
    /// Corrections the last refined solve took (0 when it factored instead).
    pub corrections: usize,
}

impl<const N: usize, const M: usize> Default for LyapCache<N, M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const M: usize> LyapCache<N, M> {
    pub fn new() -> Self {
        debug_assert!(M == N * (N + 1) / 2, "M must be N(N+1)/2");
        LyapCache {
            lu: SMatrix::zeros(),
            piv: [0; M],
            recip: [0.0; M],
            valid: false,
            factorisations: 0,
            corrections: 0,
        }
    }

    /// Forget the factorisation.
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    fn residual(
        a: &SMatrix<f64, N, N>,
        c: &SMatrix<f64, N, N>,
        x: &SMatrix<f64, N, N>,
    ) -> (SMatrix<f64, N, N>, f64) {
        let ax = a * x;
        let r = ax + ax.transpose() + c;
        let scale = 2.0 * ax.norm() + c.norm();
        (
            r,
            if scale > 0.0 {
                r.norm() / scale
            } else {
                r.norm()
            },
        )
    }

    /// Solve A X + X Aᵀ + C = 0, refining `guess` with the kept factors when there are any.
    pub fn solve(
        &mut self,
        a: &SMatrix<f64, N, N>,
        c: &SMatrix<f64, N, N>,
        guess: Option<&SMatrix<f64, N, N>>,
    ) -> Result<SMatrix<f64, N, N>, Singular> {
        if let (true, Some(g)) = (self.valid, guess) {
            let mut x = *g;
            // Up to four corrections, each checked.
            for sweep in 0..5 {
                let (r, rel) = Self::residual(a, c, &x);
                if rel <= REFINE_TOL {
                    // Slow convergence: the next call factors its own operator.
                    self.valid = sweep < REFACTOR_AFTER;
                    self.corrections = sweep;
                    return Ok(x);
                }
                if sweep == 4 || !rel.is_finite() {
                    break;
                }
                let mut d = pack::<N, M>(&r);
                lu_solve_recip(&self.lu, &self.recip, &self.piv, &mut d);
                x -= unpack::<N, M>(&d);
            }
        }
        let mut lu = kronecker::<N, M>(a);
        let mut piv = [0usize; M];
        self.valid = false;
        self.corrections = 0;
        lu_factor(lu.as_mut_slice(), M, M, &mut piv)?;
        self.lu = lu;
        self.piv = piv;
        self.recip = pivot_reciprocals(&lu);
        self.valid = true;
        self.factorisations += 1;
        let mut rhs = -pack::<N, M>(c);
        lu_solve_recip(&self.lu, &self.recip, &self.piv, &mut rhs);
        let x = unpack::<N, M>(&rhs);
        if x.iter().all(|v| v.is_finite()) {
            Ok(x)
        } else {
            Err(Singular)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn residual_is_rounding_level() {
        let a = Matrix3::new(-2.0, 1.0, 0.0, 0.3, -4.0, 2.0, 0.0, -1.0, -0.5);
        let c = Matrix3::new(2.0, 0.5, 0.1, 0.5, 1.0, 0.0, 0.1, 0.0, 3.0);
        let x = lyap(&a, &c).unwrap();
        let res = a * x + x * a.transpose() + c;
        assert!(res.norm() < 1e-13 * c.norm(), "residual {}", res.norm());
        assert_eq!(x, x.transpose());
    }

    #[test]
    fn matches_integral_definition() {
        // For Hurwitz A, X = ∫₀^∞ e^{At} C e^{Aᵀt} dt; check with a fine trapezoidal sum.
        let a = Matrix3::new(-1.0, 0.5, 0.0, 0.0, -2.0, 1.0, 0.2, 0.0, -3.0);
        let c = Matrix3::identity();
        let x = lyap(&a, &c).unwrap();
        let h = 2.5e-4;
        let step = super::super::expm::expm(&(a * h)).unwrap();
        let mut e = Matrix3::identity();
        let mut sum = c * 0.5 * h;
        for _ in 0..160_000 {
            e = step * e;
            sum += e * c * e.transpose() * h;
        }
        let err = (sum - x).norm() / x.norm();
        assert!(err < 1e-6, "integral differs by {err}");
    }

    #[test]
    fn cache_refines_nearby_problems_without_refactoring() {
        let a = Matrix3::new(-2.0, 1.0, 0.0, 0.3, -4.0, 2.0, 0.0, -1.0, -0.5);
        let c = Matrix3::new(2.0, 0.5, 0.1, 0.5, 1.0, 0.0, 0.1, 0.0, 3.0);
        let mut cache = LyapCache::<3, 6>::new();
        let x0 = cache.solve(&a, &c, None).unwrap();
        assert_eq!(cache.factorisations, 1);
        let a1 = a * 1.001;
        let x1 = cache.solve(&a1, &c, Some(&x0)).unwrap();
        assert_eq!(
            cache.factorisations, 1,
            "refinement, not a new factorisation"
        );
        let direct = lyap(&a1, &c).unwrap();
        assert!((x1 - direct).norm() <= 1e-12 * direct.norm());
        // A far-away operator falls back to factorising.
        let x2 = cache.solve(&(a * 3.0), &c, Some(&x1)).unwrap();
        assert_eq!(cache.factorisations, 2);
        assert!((x2 - lyap(&(a * 3.0), &c).unwrap()).norm() <= 1e-12 * x2.norm());
    }

    /// A refined solve that needed [`REFACTOR_AFTER`] corrections leaves the next call to
    /// factor its own operator; one that needed fewer keeps the factors.
    #[test]
    fn a_slow_refinement_refactors_on_the_next_call() {
        let a = Matrix3::new(-2.0, 1.0, 0.0, 0.3, -4.0, 2.0, 0.0, -1.0, -0.5);
        let c = Matrix3::new(2.0, 0.5, 0.1, 0.5, 1.0, 0.0, 0.1, 0.0, 3.0);
        let perturbed = |d: f64| a + Matrix3::new(d, 0.0, 0.0, 0.0, 0.0, d, 0.0, d, 0.0);
        let mut seen = [false; 2];
        for k in 0..200 {
            let d = 1e-6 * 1.1f64.powi(k);
            let mut cache = LyapCache::<3, 6>::new();
            let x0 = cache.solve(&a, &c, None).unwrap();
            let x1 = cache.solve(&perturbed(d), &c, Some(&x0)).unwrap();
            let (took, before) = (cache.corrections, cache.factorisations);
            if took == 0 {
                break; // refinement gave up and factored
            }
            cache.solve(&perturbed(d * 1.001), &c, Some(&x1)).unwrap();
            let refactored = cache.factorisations > before;
            assert_eq!(
                refactored,
                took >= REFACTOR_AFTER,
                "{took} corrections at {d:e}"
            );
            seen[usize::from(took >= REFACTOR_AFTER)] = true;
        }
        assert_eq!(
            seen,
            [true, true],
            "both a fast and a slow refinement were seen"
        );
    }

    #[test]
    fn singular_equation_is_an_error() {
        // Eigenvalues +1 and -1 sum to zero.
        let a = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -2.0);
        assert!(lyap(&a, &Matrix3::identity()).is_err());
    }
}
