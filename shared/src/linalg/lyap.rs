//! Algebraic Lyapunov equation A X + X Aᵀ + C = 0 for symmetric C and X.
//!
//! The symmetric unknowns (N(N+1)/2 of them, at most 36 for the 8-state model) form one
//! Kronecker system, solved by LU with partial pivoting in a stack buffer. For the sizes of a
//! finger this is as fast as Bartels–Stewart and has no Schur form to get wrong.

use super::lu::{lu_factor, lu_solve, Singular, MAX_DIM};
use nalgebra::SMatrix;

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
    let m = N * (N + 1) / 2;
    assert!(m <= MAX_DIM, "Lyapunov solver supports at most 8 states");
    let mut k = [0.0f64; MAX_DIM * MAX_DIM];
    let mut rhs = [0.0f64; MAX_DIM];
    let mut piv = [0usize; MAX_DIM];
    let ld = m;
    for i in 0..N {
        for j in i..N {
            let r = sym_index(N, i, j);
            // (A X)_ij = Σ_k A_ik X_kj ; (X Aᵀ)_ij = Σ_k X_ik A_jk.
            for q in 0..N {
                k[sym_index(N, q, j) * ld + r] += a[(i, q)];
                k[sym_index(N, i, q) * ld + r] += a[(j, q)];
            }
            rhs[r] = -0.5 * (c[(i, j)] + c[(j, i)]);
        }
    }
    lu_factor(&mut k[..m * ld], m, ld, &mut piv[..m])?;
    lu_solve(&k[..m * ld], m, ld, &piv[..m], &mut rhs[..m]);
    let mut x = SMatrix::<f64, N, N>::zeros();
    for i in 0..N {
        for j in i..N {
            let v = rhs[sym_index(N, i, j)];
            x[(i, j)] = v;
            x[(j, i)] = v;
        }
    }
    if x.iter().all(|v| v.is_finite()) {
        Ok(x)
    } else {
        Err(Singular)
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
        let h = 1e-3;
        let step = super::super::expm::expm(&(a * h)).unwrap();
        let mut e = Matrix3::identity();
        let mut sum = c * 0.5 * h;
        for _ in 0..40_000 {
            e = step * e;
            sum += e * c * e.transpose() * h;
        }
        assert!((sum - x).norm() / x.norm() < 1e-6);
    }

    #[test]
    fn singular_equation_is_an_error() {
        // Eigenvalues +1 and -1 sum to zero.
        let a = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -2.0);
        assert!(lyap(&a, &Matrix3::identity()).is_err());
    }
}
