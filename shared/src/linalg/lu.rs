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
#[inline(always)]
pub fn lu_factor(a: &mut [f64], n: usize, ld: usize, piv: &mut [usize]) -> Result<(), Singular> {
    for k in 0..n {
        let col = &a[k * ld..k * ld + n];
        let mut p = k;
        let mut best = col[k].abs();
        for (i, v) in col.iter().enumerate().skip(k + 1) {
            if v.abs() > best {
                best = v.abs();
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
        let (left, right) = a.split_at_mut((k + 1) * ld);
        let colk = &mut left[k * ld..k * ld + n];
        let inv = 1.0 / colk[k];
        for v in &mut colk[k + 1..n] {
            *v *= inv;
        }
        let colk = &colk[k + 1..n];
        for j in k + 1..n {
            let colj = &mut right[(j - k - 1) * ld..(j - k - 1) * ld + n];
            let f = colj[k];
            if f != 0.0 {
                for (x, l) in colj[k + 1..n].iter_mut().zip(colk) {
                    *x -= l * f;
                }
            }
        }
    }
    Ok(())
}

/// Solve with a factorisation from [`lu_factor`]; `b` (length `n`) is overwritten by x.
#[inline(always)]
pub fn lu_solve(a: &[f64], n: usize, ld: usize, piv: &[usize], b: &mut [f64]) {
    for (k, &p) in piv.iter().enumerate().take(n) {
        b.swap(k, p);
    }
    for j in 0..n {
        let bj = b[j];
        if bj != 0.0 {
            let col = &a[j * ld + j + 1..j * ld + n];
            for (x, l) in b[j + 1..n].iter_mut().zip(col) {
                *x -= l * bj;
            }
        }
    }
    for j in (0..n).rev() {
        b[j] /= a[j * ld + j];
        let bj = b[j];
        let col = &a[j * ld..j * ld + j];
        for (x, u) in b[..j].iter_mut().zip(col) {
            *x -= u * bj;
        }
    }
}

/// X = A⁻¹ B for fixed-size matrices (LU with partial pivoting).
pub fn solve<const N: usize, const K: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, K>,
) -> Result<SMatrix<f64, N, K>, Singular> {
    let mut lu = *a;
    let mut x = *b;
    let mut piv = [0usize; N];
    // Column-major elimination: the inner loops run down contiguous columns.
    lu_factor(lu.as_mut_slice(), N, N, &mut piv)?;
    let l = lu.as_slice();
    for j in 0..K {
        let col = &mut x.as_mut_slice()[j * N..(j + 1) * N];
        lu_solve(l, N, N, &piv, col);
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
