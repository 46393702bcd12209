//! LU factorisation with partial pivoting on stack storage.
//!
//! One elimination serves every square solve of the crate: the runtime-sized Kronecker systems
//! of the Lyapunov solver and the sign function in caller buffers, and (with every bound fixed
//! at compile time, the same operations in the same order) the fixed-size `SMatrix` systems.
//! Everything is column-major on the stack, so nothing here allocates.

use nalgebra::{SMatrix, SVector};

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

/// [`lu_factor`] for a fixed-size matrix: the same operations in the same order (so the same
/// factors, bit for bit), with every loop bound known to the compiler.
#[inline(always)]
fn factor_fixed<const N: usize>(
    a: &mut SMatrix<f64, N, N>,
    piv: &mut [usize; N],
) -> Result<(), Singular> {
    for k in 0..N {
        let mut p = k;
        let mut best = a[(k, k)].abs();
        for i in k + 1..N {
            if a[(i, k)].abs() > best {
                best = a[(i, k)].abs();
                p = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return Err(Singular);
        }
        piv[k] = p;
        if p != k {
            a.swap_rows(k, p);
        }
        let inv = 1.0 / a[(k, k)];
        for i in k + 1..N {
            a[(i, k)] *= inv;
        }
        for j in k + 1..N {
            let f = a[(k, j)];
            if f != 0.0 {
                for i in k + 1..N {
                    let l = a[(i, k)];
                    a[(i, j)] -= l * f;
                }
            }
        }
    }
    Ok(())
}

/// [`lu_solve`] for all K right-hand sides at once, on their transpose: each elimination step
/// is one operation on a contiguous row of K values (what [`lu_solve`] does to each column in
/// turn, so the same values; only the sign of a zero may differ, as this one does not skip a
/// zero multiplier) and the K divisions by a pivot are independent.
#[inline(always)]
fn substitute_fixed<const N: usize, const K: usize>(
    lu: &SMatrix<f64, N, N>,
    piv: &[usize; N],
    b: &SMatrix<f64, N, K>,
) -> SMatrix<f64, N, K> {
    let mut xt = b.transpose();
    for (k, &p) in piv.iter().enumerate() {
        if p != k {
            xt.swap_columns(k, p);
        }
    }
    for j in 0..N {
        let xj = xt.column(j).into_owned();
        for i in j + 1..N {
            let mut xi = xt.column_mut(i);
            xi -= xj * lu[(i, j)];
        }
    }
    for j in (0..N).rev() {
        let mut xj = xt.column_mut(j);
        xj /= lu[(j, j)];
        let xj = xj.into_owned();
        for i in 0..j {
            let mut xi = xt.column_mut(i);
            xi -= xj * lu[(i, j)];
        }
    }
    xt.transpose()
}

/// The reciprocals of U's diagonal in factors from [`lu_factor`], for [`lu_solve_recip`].
pub fn pivot_reciprocals<const M: usize>(lu: &SMatrix<f64, M, M>) -> [f64; M] {
    std::array::from_fn(|k| 1.0 / lu[(k, k)])
}

/// [`lu_solve`] for a fixed-size system with U's diagonal given as reciprocals
/// ([`pivot_reciprocals`]): the back substitution's chain from one unknown to the next is then
/// a product, not a division (within a rounding of the quotient per unknown).
pub fn lu_solve_recip<const M: usize>(
    lu: &SMatrix<f64, M, M>,
    recip: &[f64; M],
    piv: &[usize; M],
    b: &mut SVector<f64, M>,
) {
    for (k, &p) in piv.iter().enumerate() {
        b.swap_rows(k, p);
    }
    for j in 0..M {
        let bj = b[j];
        if bj != 0.0 {
            for i in j + 1..M {
                b[i] -= lu[(i, j)] * bj;
            }
        }
    }
    for j in (0..M).rev() {
        b[j] *= recip[j];
        let bj = b[j];
        for i in 0..j {
            b[i] -= lu[(i, j)] * bj;
        }
    }
}

/// X = A⁻¹ B for fixed-size matrices (LU with partial pivoting).
pub fn solve<const N: usize, const K: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, K>,
) -> Result<SMatrix<f64, N, K>, Singular> {
    let mut lu = *a;
    let mut piv = [0usize; N];
    factor_fixed(&mut lu, &mut piv)?;
    let x = substitute_fixed(&lu, &piv, b);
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
    use rand::{RngExt, SeedableRng};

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

    /// The fixed-size solve gives the runtime-sized elimination's values, column by column
    /// (pivoting on every step: the matrices are not diagonally dominant).
    #[test]
    fn fixed_size_solve_is_the_runtime_elimination() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut next = || rng.random::<f64>() - 0.5;
        for _ in 0..200 {
            let a = SMatrix::<f64, 6, 6>::from_fn(|_, _| next());
            let b = SMatrix::<f64, 6, 4>::from_fn(|_, _| next() * 10.0);
            let mut lu = a;
            let mut piv = [0usize; 6];
            lu_factor(lu.as_mut_slice(), 6, 6, &mut piv).unwrap();
            let mut expected = b;
            for j in 0..4 {
                lu_solve(
                    lu.as_slice(),
                    6,
                    6,
                    &piv,
                    expected.column_mut(j).as_mut_slice(),
                );
            }
            assert_eq!(solve(&a, &b).unwrap(), expected);
            let one = SMatrix::<f64, 6, 1>::from(b.column(0));
            assert_eq!(solve(&a, &one).unwrap(), expected.column(0));
        }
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
