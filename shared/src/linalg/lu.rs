//! LU factorisation with partial pivoting on stack storage.
//!
//! One routine serves every square solve of the crate: fixed-size `SMatrix` systems and the
//! runtime-sized Kronecker systems of the Lyapunov solver, all stored column-major in caller
//! buffers, so nothing here allocates.

use nalgebra::SMatrix;

/// Largest system the runtime-sized solver accepts (the symmetric Lyapunov system of an 8-state
/// model has 8·9/2 = 36 unknowns).
pub const MAX_DIM: usize = 36;

/// The matrix has a zero or non-finite pivot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Singular;

/// Factor the `n`×`n` column-major matrix in `a` (leading dimension `ld`) in place: on success
/// `a` holds L (unit lower, below the diagonal) and U, and `piv[k]` the row swapped with row k.
pub fn lu_factor(a: &mut [f64], n: usize, ld: usize, piv: &mut [usize]) -> Result<(), Singular> {
    for k in 0..n {
        let mut p = k;
        let mut best = a[k * ld + k].abs();
        for i in k + 1..n {
            let v = a[k * ld + i].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return Err(Singular);
        }
        piv[k] = p;
        if p != k {
            for j in 0..n {
                a.swap(j * ld + k, j * ld + p);
            }
        }
        let inv = 1.0 / a[k * ld + k];
        for i in k + 1..n {
            a[k * ld + i] *= inv;
        }
        for j in k + 1..n {
            let f = a[j * ld + k];
            if f != 0.0 {
                for i in k + 1..n {
                    a[j * ld + i] -= a[k * ld + i] * f;
                }
            }
        }
    }
    Ok(())
}

/// Solve with a factorisation from [`lu_factor`]; `b` (length `n`) is overwritten by x.
pub fn lu_solve(a: &[f64], n: usize, ld: usize, piv: &[usize], b: &mut [f64]) {
    for k in 0..n {
        b.swap(k, piv[k]);
    }
    for j in 0..n {
        let bj = b[j];
        if bj != 0.0 {
            for i in j + 1..n {
                b[i] -= a[j * ld + i] * bj;
            }
        }
    }
    for j in (0..n).rev() {
        b[j] /= a[j * ld + j];
        let bj = b[j];
        for i in 0..j {
            b[i] -= a[j * ld + i] * bj;
        }
    }
}

/// X = A⁻¹ B for fixed-size matrices.
pub fn solve<const N: usize, const K: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, K>,
) -> Result<SMatrix<f64, N, K>, Singular> {
    let mut lu = *a;
    let mut piv = [0usize; N];
    lu_factor(lu.as_mut_slice(), N, N, &mut piv)?;
    let mut x = *b;
    for j in 0..K {
        lu_solve(lu.as_slice(), N, N, &piv, x.column_mut(j).as_mut_slice());
    }
    if x.iter().all(|v| v.is_finite()) {
        Ok(x)
    } else {
        Err(Singular)
    }
}

/// A⁻¹ for a fixed-size matrix.
pub fn inverse<const N: usize>(a: &SMatrix<f64, N, N>) -> Result<SMatrix<f64, N, N>, Singular> {
    solve(a, &SMatrix::<f64, N, N>::identity())
}

/// Cholesky test: true when the symmetric part of `a` is positive definite.
pub fn is_positive_definite<const N: usize>(a: &SMatrix<f64, N, N>) -> bool {
    let mut l = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let mut d = 0.5 * (a[(j, j)] + a[(j, j)]);
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in j + 1..N {
            let mut s = 0.5 * (a[(i, j)] + a[(j, i)]);
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / d;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    #[test]
    fn solves_against_nalgebra() {
        let a = Matrix3::new(0.0, 2.0, 1.0, 1.0, -1.0, 4.0, 3.0, 0.5, 2.0);
        let b = SMatrix::<f64, 3, 1>::from(Vector3::new(1.0, -2.0, 0.25));
        let x = solve(&a, &b).unwrap();
        let reference = a.lu().solve(&b).unwrap();
        assert!((x - reference).norm() < 1e-14);
        let inv = inverse(&a).unwrap();
        assert!((inv * a - Matrix3::identity()).norm() < 1e-14);
    }

    #[test]
    fn singular_and_nan_are_errors() {
        let a = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 1.0);
        assert_eq!(inverse(&a), Err(Singular));
        let mut b = Matrix3::identity();
        b[(1, 1)] = f64::NAN;
        assert_eq!(inverse(&b), Err(Singular));
    }

    #[test]
    fn cholesky_test() {
        assert!(is_positive_definite(&Matrix3::new(
            4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0
        )));
        assert!(!is_positive_definite(&Matrix3::new(
            1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0
        )));
    }
}
