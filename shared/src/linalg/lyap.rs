//! Algebraic Lyapunov equation A X + X Aᵀ + C = 0 for symmetric C and X.
//!
//! The symmetric unknowns (N(N+1)/2 of them, at most 36 for the 8-state model) form one
//! Kronecker system, solved by the fixed-size LU with partial pivoting on the stack. For the sizes of a
//! finger this is as fast as Bartels–Stewart and has no Schur form to get wrong.

use super::lu::{solve, Singular};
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
    debug_assert!(M == N * (N + 1) / 2);
    let mut k = SMatrix::<f64, M, M>::zeros();
    let mut rhs = SVector::<f64, M>::zeros();
    for i in 0..N {
        for j in i..N {
            let r = sym_index(N, i, j);
            // (A X)_ij = Σ_k A_ik X_kj ; (X Aᵀ)_ij = Σ_k X_ik A_jk.
            for q in 0..N {
                k[(r, sym_index(N, q, j))] += a[(i, q)];
                k[(r, sym_index(N, i, q))] += a[(j, q)];
            }
            rhs[r] = -0.5 * (c[(i, j)] + c[(j, i)]);
        }
    }
    let sol = solve(&k, &rhs)?;
    let mut x = SMatrix::<f64, N, N>::zeros();
    for i in 0..N {
        for j in i..N {
            let v = sol[sym_index(N, i, j)];
            x[(i, j)] = v;
            x[(j, i)] = v;
        }
    }
    Ok(x)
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
    fn singular_equation_is_an_error() {
        // Eigenvalues +1 and -1 sum to zero.
        let a = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -2.0);
        assert!(lyap(&a, &Matrix3::identity()).is_err());
    }
}
