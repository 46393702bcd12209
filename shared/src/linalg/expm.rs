//! Matrix exponential by scaling and squaring with Padé approximants (Higham 2005), on stack
//! matrices, with no allocation.
//!
//! nalgebra's `exp` would do, but it needs typenum bounds that const-generic code cannot state and
//! it unwraps its internal solve; this one returns an error for non-finite input and is checked
//! against nalgebra's in the tests.

use super::lu::{solve, Singular};
use nalgebra::SMatrix;

const THETA: [f64; 5] = [
    1.495_585_217_958_292e-2,
    2.539_398_330_063_23e-1,
    9.504_178_996_162_932e-1,
    2.097_847_961_257_068e0,
    5.371_920_351_148_152e0,
];
const B3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const B5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const B7: [f64; 8] = [
    17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
];
const B9: [f64; 10] = [
    17643225600.0,
    8821612800.0,
    2075673600.0,
    302702400.0,
    30270240.0,
    2162160.0,
    110880.0,
    3960.0,
    90.0,
    1.0,
];
const B13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];

/// The 1-norm (largest absolute column sum).
pub fn norm1<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// e^A. Fails only when A is not finite.
pub fn expm<const N: usize>(a: &SMatrix<f64, N, N>) -> Result<SMatrix<f64, N, N>, Singular> {
    if !a.iter().all(|v| v.is_finite()) {
        return Err(Singular);
    }
    let id = SMatrix::<f64, N, N>::identity();
    let norm = norm1(a);
    let a2 = a * a;
    // Low orders for small norms (no scaling needed).
    let low = |b: &[f64]| -> Result<SMatrix<f64, N, N>, Singular> {
        let mut pow = id;
        let mut u = id * b[1];
        let mut v = id * b[0];
        let mut k = 2;
        while k < b.len() {
            pow *= a2;
            v += pow * b[k];
            if k + 1 < b.len() {
                u += pow * b[k + 1];
            }
            k += 2;
        }
        let u = a * u;
        solve(&(v - u), &(v + u))
    };
    if norm <= THETA[0] {
        return low(&B3);
    }
    if norm <= THETA[1] {
        return low(&B5);
    }
    if norm <= THETA[2] {
        return low(&B7);
    }
    if norm <= THETA[3] {
        return low(&B9);
    }
    let s = (norm / THETA[4]).log2().ceil().max(0.0) as i32;
    let scale = 0.5f64.powi(s);
    let a1 = a * scale;
    let a2 = a2 * (scale * scale);
    let a4 = a2 * a2;
    let a6 = a4 * a2;
    let b = &B13;
    let u_inner =
        a6 * (a6 * b[13] + a4 * b[11] + a2 * b[9]) + a6 * b[7] + a4 * b[5] + a2 * b[3] + id * b[1];
    let u = a1 * u_inner;
    let v =
        a6 * (a6 * b[12] + a4 * b[10] + a2 * b[8]) + a6 * b[6] + a4 * b[4] + a2 * b[2] + id * b[0];
    let mut r = solve(&(v - u), &(v + u))?;
    for _ in 0..s {
        r = r * r;
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Matrix4};

    #[test]
    fn matches_nalgebra_over_many_scales() {
        let base = Matrix4::new(
            -3.0, 1.0, 0.2, 0.0, -50.0, -12.0, 3.0, 0.1, 0.0, 0.5, -1.0, 1.0, 4.0, 0.0, -80.0, -9.0,
        );
        for &t in &[0.0, 1e-6, 1e-3, 0.01, 0.1, 0.5, 1.0, 3.0, 10.0] {
            let a = base * t;
            let ours = expm(&a).unwrap();
            let theirs = a.exp();
            let err = (ours - theirs).norm() / theirs.norm();
            assert!(err < 1e-12, "t = {t}: relative difference {err}");
        }
    }

    #[test]
    fn closed_forms() {
        // Rotation generator: e^{[[0, w], [-w, 0]]} = [[cos w, sin w], [-sin w, cos w]].
        let w = 2.5;
        let r = expm(&Matrix2::new(0.0, w, -w, 0.0)).unwrap();
        let exact = Matrix2::new(w.cos(), w.sin(), -w.sin(), w.cos());
        assert!((r - exact).norm() < 1e-14);
        // Nilpotent: e^{[[0, 1], [0, 0]] t} = [[1, t], [0, 1]].
        let n = expm(&Matrix2::new(0.0, 7.0, 0.0, 0.0)).unwrap();
        assert!((n - Matrix2::new(1.0, 7.0, 0.0, 1.0)).norm() < 1e-13);
        assert_eq!(expm(&Matrix2::zeros()).unwrap(), Matrix2::identity());
        assert!(expm(&Matrix2::new(f64::NAN, 0.0, 0.0, 0.0)).is_err());
    }

    #[test]
    fn stiff_decay_does_not_overflow() {
        let a = Matrix2::new(-300.0, 1.0, 0.0, -5.0) * 1e4;
        let r = expm(&a).unwrap();
        assert!(r.iter().all(|v| v.is_finite() && v.abs() < 1e-100));
    }
}
