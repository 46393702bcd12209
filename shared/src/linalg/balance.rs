//! Matrix balancing that always ends.
//!
//! The modified Parlett–Reinsch balancing (2-norm, radix 2) of nalgebra's
//! `balance_parlett_reinsch`, with two guards that one lacks: a scaling that would take a row
//! or column norm (or the scale itself) out of the safe floating-point range is not made (the
//! guard of LAPACK's `dgebal`), and at most [`MAX_SWEEPS`] sweeps are made. nalgebra's loops
//! never end once a column norm overflows (`inf / 2 >= inf`): a generated configuration hung
//! there. Where no guard applies the result is nalgebra's, bit for bit (tested).

use nalgebra::{SMatrix, SVector};
use std::ops::{DivAssign, MulAssign};

/// Sweeps over the rows before the balancing is taken as it is (each sweep that scales lowers
/// the sum of the squared norms by at least 5 %, so a matrix in range converges well before).
pub const MAX_SWEEPS: usize = 200;

/// The smallest norm kept (LAPACK's `sfmin`: its reciprocal does not overflow).
const SAFE_MIN: f64 = f64::MIN_POSITIVE / f64::EPSILON;
const SAFE_MAX: f64 = 1.0 / SAFE_MIN;

/// Balance `m` in place, `m ← D⁻¹ m D` with `D = diag(d)` of powers of two; returns `d`.
pub fn balance<const N: usize>(m: &mut SMatrix<f64, N, N>) -> SVector<f64, N> {
    let mut d = SVector::<f64, N>::repeat(1.0);
    for _ in 0..MAX_SWEEPS {
        let mut converged = true;
        for i in 0..N {
            let (c2, r2) = (m.column(i).norm_squared(), m.row(i).norm_squared());
            let s = c2 + r2;
            let (mut c, mut r) = (c2.sqrt(), r2.sqrt());
            if !(s.is_finite() && c > 0.0 && r > 0.0) {
                continue;
            }
            let mut f = 1.0;
            let room = |c: f64, r: f64, f: f64| {
                c.max(r) < SAFE_MAX / 2.0 && c.min(r) > SAFE_MIN * 2.0 && f < SAFE_MAX / 2.0
            };
            while c < r / 2.0 && room(c, r, f) && d[i] * f < SAFE_MAX / 2.0 {
                c *= 2.0;
                r /= 2.0;
                f *= 2.0;
            }
            while c >= r * 2.0 && room(c, r, 1.0 / f) && d[i] * f > SAFE_MIN * 2.0 {
                c /= 2.0;
                r *= 2.0;
                f /= 2.0;
            }
            if c * c + r * r < 0.95 * s {
                converged = false;
                d[i] *= f;
                m.column_mut(i).mul_assign(f);
                m.row_mut(i).div_assign(f);
            }
        }
        if converged {
            break;
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// `D⁻¹ a D` from the diagonal, by the definition.
    fn similar<const N: usize>(a: &SMatrix<f64, N, N>, d: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        SMatrix::from_fn(|i, j| a[(i, j)] / d[i] * d[j])
    }

    fn check<const N: usize>(seed: u64) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        for case in 0..200 {
            let spread = 10f64.powi(case % 12);
            let a = SMatrix::<f64, N, N>::from_fn(|i, j| {
                let v = 2.0 * rng.random::<f64>() - 1.0;
                v * spread.powf(i as f64 / N as f64 - j as f64 / N as f64)
            });
            let (mut ours, mut theirs) = (a, a);
            let d = balance(&mut ours);
            let e = nalgebra::linalg::balancing::balance_parlett_reinsch(&mut theirs);
            assert_eq!(ours, theirs, "N = {N}, case {case}");
            assert_eq!(d, e, "N = {N}, case {case}");
            assert_eq!(ours, similar(&a, &d), "powers of two scale exactly");
        }
    }

    #[test]
    fn equals_nalgebra_in_range() {
        check::<2>(1);
        check::<4>(2);
        check::<6>(3);
    }

    /// Matrices on which nalgebra's balancing never returns (a column norm overflows, or is
    /// pushed out of range): it ends, with a finite scaling and a finite matrix.
    #[test]
    fn ends_at_the_ends_of_the_range() {
        let cases = [
            SMatrix::<f64, 3, 3>::new(1e200, 1.0, 0.0, 1e200, 1.0, 1.0, 0.0, 1e-300, 1.0),
            SMatrix::<f64, 3, 3>::new(1.0, 1e-300, 1e-300, 1e300, 1.0, 0.0, 1e300, 0.0, 1.0),
            SMatrix::<f64, 3, 3>::new(
                f64::MAX,
                1.0,
                0.0,
                1.0,
                f64::MIN_POSITIVE,
                1.0,
                0.0,
                1.0,
                1.0,
            ),
            SMatrix::<f64, 3, 3>::new(5e-324, 1e308, 0.0, 1e-308, 0.0, 1e308, 1e308, 0.0, 5e-324),
        ];
        for a in cases {
            let mut b = a;
            let d = balance(&mut b);
            assert!(d.iter().all(|v| v.is_finite() && *v > 0.0), "{a}: {d}");
            assert!(b.iter().all(|v| v.is_finite()), "{a}: {b}");
        }
    }
}
