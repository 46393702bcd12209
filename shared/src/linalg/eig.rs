//! Eigenvalue facts the controller needs: the spectral abscissa (largest real part) of a small
//! stack matrix, every period, on the critical path.
//!
//! The eigenvalues only (no Schur vectors): balancing (Parlett–Reinsch), reduction to upper
//! Hessenberg form by stabilised elementary similarity transformations, then the Francis
//! double-shift QR iteration on the Hessenberg matrix, as EISPACK's `balanc`, `elmhes` and
//! `hqr` (Press et al., Numerical Recipes, 2nd ed., §11.5–11.6). For the 4 to 8 states of a
//! finger this is about a fifth of the cost of a full real Schur decomposition; the tests check
//! it against nalgebra's Schur-based eigenvalues.

use nalgebra::SMatrix;

/// Spectral abscissa of a square stack matrix.
pub trait Spectrum {
    /// Largest real part of the eigenvalues; `None` when the matrix is not finite (or, never
    /// seen in practice, the QR iteration does not converge).
    fn spectral_abscissa(&self) -> Option<f64>;
}

impl<const N: usize> Spectrum for SMatrix<f64, N, N> {
    fn spectral_abscissa(&self) -> Option<f64> {
        abscissa(self)
    }
}

/// Largest real part of the eigenvalues of `a`.
pub fn abscissa<const N: usize>(a: &SMatrix<f64, N, N>) -> Option<f64> {
    // Balancing leaves what is not finite as it is; the balanced matrix is checked below.
    let mut b = *a;
    super::balance::balance(&mut b);
    abscissa_balanced(&b)
}

/// Largest real part of the eigenvalues of a matrix already balanced (the tracker's
/// [`crate::sdre::horizon::Balanced`]); `None` as [`abscissa`].
pub fn abscissa_balanced<const N: usize>(b: &SMatrix<f64, N, N>) -> Option<f64> {
    abscissa_warm(b, &mut Shifts::default())
}

/// The eigenvalues of the last call of [`abscissa_warm`], by the position at which the QR
/// iteration found them. For a nearby matrix (the closed loop of the next period) they are
/// the first shifts of each block, which then deflates in about one sweep instead of two or
/// three; any shift is valid, so a poor one costs a sweep, never the result.
#[derive(Debug, Clone, Copy)]
pub struct Shifts<const N: usize> {
    re: [f64; N],
    im: [f64; N],
    known: bool,
}

impl<const N: usize> Default for Shifts<N> {
    fn default() -> Self {
        Shifts {
            re: [0.0; N],
            im: [0.0; N],
            known: false,
        }
    }
}

impl<const N: usize> Shifts<N> {
    /// The shift quantities (x, y, w) of [`shifts`] for the eigenvalues last found at the
    /// one-based positions nn − 1 and nn, less the shift `t` already taken out of the diagonal:
    /// x + y their sum and x y − w their product.
    fn pair(&self, nn: usize, t: f64) -> (f64, f64, f64) {
        let (ra, ia) = (self.re[nn - 2] - t, self.im[nn - 2]);
        let (rb, ib) = (self.re[nn - 1] - t, self.im[nn - 1]);
        let sum = ra + rb;
        let product = ra * rb - ia * ib;
        let half = 0.5 * sum;
        (half, half, half * half - product)
    }
}

/// [`abscissa_balanced`], with the last call's eigenvalues as the first shifts (`shifts` then
/// holds this call's).
pub fn abscissa_warm<const N: usize>(
    b: &SMatrix<f64, N, N>,
    shifts: &mut Shifts<N>,
) -> Option<f64> {
    if !b.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut h = *b;
    hessenberg(&mut h);
    let (mut wr, mut wi) = ([0.0; N], [0.0; N]);
    let warm = shifts.known.then_some(&*shifts);
    let found = hqr(&mut h, (&mut wr, &mut wi), warm);
    *shifts = Shifts {
        re: wr,
        im: wi,
        known: found.is_some(),
    };
    found?;
    Some(wr.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

/// One-based access, so the loops read as the published algorithm.
macro_rules! at {
    ($h:ident[$i:expr, $j:expr]) => {
        $h[($i - 1, $j - 1)]
    };
}

/// Upper Hessenberg form by elimination with partial pivoting (`elmhes`); the part below the
/// subdiagonal is zeroed.
fn hessenberg<const N: usize>(h: &mut SMatrix<f64, N, N>) {
    let n = N;
    for m in 2..n {
        let mut x = 0.0f64;
        let mut i = m;
        for j in m..=n {
            if at!(h[j, m - 1]).abs() > x.abs() {
                x = at!(h[j, m - 1]);
                i = j;
            }
        }
        if i != m {
            for j in (m - 1)..=n {
                h.swap((i - 1, j - 1), (m - 1, j - 1));
            }
            for j in 1..=n {
                h.swap((j - 1, i - 1), (j - 1, m - 1));
            }
        }
        if x != 0.0 {
            for i in (m + 1)..=n {
                let mut y = at!(h[i, m - 1]);
                if y != 0.0 {
                    y /= x;
                    at!(h[i, m - 1]) = y;
                    for j in m..=n {
                        at!(h[i, j]) -= y * at!(h[m, j]);
                    }
                    for j in 1..=n {
                        at!(h[j, m]) += y * at!(h[j, i]);
                    }
                }
            }
        }
    }
    for j in 1..=n {
        for i in (j + 2)..=n {
            at!(h[i, j]) = 0.0;
        }
    }
}

/// Iterations allowed per eigenvalue (exceptional shifts at every tenth).
const MAX_ITS: u32 = 60;

/// The eigenvalues (real parts `wr`, imaginary `wi`) of an upper Hessenberg matrix (`hqr`),
/// the first sweep of each block shifted by `warm`'s pair at its position when given; `h` is
/// destroyed. Returns the sweeps taken; `None` when an eigenvalue takes more than [`MAX_ITS`]
/// iterations.
fn hqr<const N: usize>(
    h: &mut SMatrix<f64, N, N>,
    (wr, wi): (&mut [f64; N], &mut [f64; N]),
    warm: Option<&Shifts<N>>,
) -> Option<u32> {
    let mut sweeps = 0;
    let n = N;
    let mut anorm = 0.0;
    for i in 1..=n {
        for j in i.saturating_sub(1).max(1)..=n {
            anorm += at!(h[i, j]).abs();
        }
    }
    let mut nn = n;
    let mut t = 0.0;
    while nn >= 1 {
        let mut its = 0;
        loop {
            // Look for a single small subdiagonal element.
            let mut l = nn;
            while l >= 2 {
                let mut s = at!(h[l - 1, l - 1]).abs() + at!(h[l, l]).abs();
                if s == 0.0 {
                    s = anorm;
                }
                if at!(h[l, l - 1]).abs() + s == s {
                    at!(h[l, l - 1]) = 0.0;
                    break;
                }
                l -= 1;
            }
            let x = at!(h[nn, nn]);
            if l == nn {
                // One root found.
                wr[nn - 1] = x + t;
                wi[nn - 1] = 0.0;
                nn -= 1;
                break;
            }
            let y = at!(h[nn - 1, nn - 1]);
            let w = at!(h[nn, nn - 1]) * at!(h[nn - 1, nn]);
            if l == nn - 1 {
                // Two roots found.
                let p = 0.5 * (y - x);
                let q = p * p + w;
                let z = q.abs().sqrt();
                let x = x + t;
                if q >= 0.0 {
                    let z = p + z.copysign(p);
                    wr[nn - 2] = x + z;
                    wr[nn - 1] = if z != 0.0 { x - w / z } else { x + z };
                    (wi[nn - 2], wi[nn - 1]) = (0.0, 0.0);
                } else {
                    wr[nn - 2] = x + p;
                    wr[nn - 1] = x + p;
                    (wi[nn - 2], wi[nn - 1]) = (z, -z);
                }
                nn -= 2;
                break;
            }
            if its == MAX_ITS {
                return None;
            }
            its += 1;
            sweeps += 1;
            let shift = match warm {
                Some(w) if its == 1 => w.pair(nn, t),
                _ => shifts(h, nn, its, &mut t),
            };
            double_shift_sweep(h, l, nn, shift);
        }
    }
    Some(sweeps)
}

/// The shift quantities x, y, w of the trailing 2 × 2 block, exceptional at every tenth
/// iteration (the shift taken out is added to `t`).
fn shifts<const N: usize>(
    h: &mut SMatrix<f64, N, N>,
    nn: usize,
    its: u32,
    t: &mut f64,
) -> (f64, f64, f64) {
    let mut x = at!(h[nn, nn]);
    let mut y = at!(h[nn - 1, nn - 1]);
    let mut w = at!(h[nn, nn - 1]) * at!(h[nn - 1, nn]);
    if its.is_multiple_of(10) {
        *t += x;
        for i in 1..=nn {
            at!(h[i, i]) -= x;
        }
        let s = at!(h[nn, nn - 1]).abs() + at!(h[nn - 1, nn - 2]).abs();
        x = 0.75 * s;
        y = x;
        w = -0.4375 * s * s;
    }
    (x, y, w)
}

/// Where the sweep starts (two consecutive small subdiagonal elements) and the first column
/// of the double-shift polynomial there, normalised: (m, p, q, r).
fn sweep_start<const N: usize>(
    h: &SMatrix<f64, N, N>,
    l: usize,
    nn: usize,
    (x, y, w): (f64, f64, f64),
) -> (usize, f64, f64, f64) {
    let mut m = nn - 2;
    loop {
        let z = at!(h[m, m]);
        let rr = x - z;
        let s = y - z;
        let mut p = (rr * s - w) / at!(h[m + 1, m]) + at!(h[m, m + 1]);
        let mut q = at!(h[m + 1, m + 1]) - z - rr - s;
        let mut r = at!(h[m + 2, m + 1]);
        let s = p.abs() + q.abs() + r.abs();
        p /= s;
        q /= s;
        r /= s;
        if m == l {
            return (m, p, q, r);
        }
        let u = at!(h[m, m - 1]).abs() * (q.abs() + r.abs());
        let v = p.abs() * (at!(h[m - 1, m - 1]).abs() + z.abs() + at!(h[m + 1, m + 1]).abs());
        if u + v == v {
            return (m, p, q, r);
        }
        m -= 1;
    }
}

/// One Francis double-shift QR sweep on rows and columns l..=nn (one-based) with the shift
/// quantities (x, y, w) of [`shifts`].
fn double_shift_sweep<const N: usize>(
    h: &mut SMatrix<f64, N, N>,
    l: usize,
    nn: usize,
    (x, y, w): (f64, f64, f64),
) {
    let (m, mut p, mut q, mut r) = sweep_start(h, l, nn, (x, y, w));
    let mut x = x;
    for i in (m + 2)..=nn {
        at!(h[i, i - 2]) = 0.0;
        if i != m + 2 {
            at!(h[i, i - 3]) = 0.0;
        }
    }
    for k in m..nn {
        if k != m {
            p = at!(h[k, k - 1]);
            q = at!(h[k + 1, k - 1]);
            r = if k != nn - 1 {
                at!(h[k + 2, k - 1])
            } else {
                0.0
            };
            x = p.abs() + q.abs() + r.abs();
            if x != 0.0 {
                p /= x;
                q /= x;
                r /= x;
            }
        }
        let s = (p * p + q * q + r * r).sqrt().copysign(p);
        if s == 0.0 {
            continue;
        }
        if k == m {
            if l != m {
                at!(h[k, k - 1]) = -at!(h[k, k - 1]);
            }
        } else {
            at!(h[k, k - 1]) = -s * x;
        }
        p += s;
        let (xx, yy, zz) = (p / s, q / s, r / s);
        q /= p;
        r /= p;
        for j in k..=nn {
            let mut p = at!(h[k, j]) + q * at!(h[k + 1, j]);
            if k != nn - 1 {
                p += r * at!(h[k + 2, j]);
                at!(h[k + 2, j]) -= p * zz;
            }
            at!(h[k + 1, j]) -= p * yy;
            at!(h[k, j]) -= p * xx;
        }
        let mmin = nn.min(k + 3);
        for i in l..=mmin {
            let mut p = xx * at!(h[i, k]) + yy * at!(h[i, k + 1]);
            if k != nn - 1 {
                p += zz * at!(h[i, k + 2]);
                at!(h[i, k + 2]) -= p * r;
            }
            at!(h[i, k + 1]) -= p * q;
            at!(h[i, k]) -= p;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn abscissa_of_known_spectra() {
        // Eigenvalues -1 ± 2i.
        let a = Matrix2::new(-1.0, 2.0, -2.0, -1.0);
        assert!((a.spectral_abscissa().unwrap() + 1.0).abs() < 1e-12);
        let b = Matrix2::new(3.0, 0.0, 1.0, -7.0);
        assert!((b.spectral_abscissa().unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(
            Matrix2::new(f64::NAN, 0.0, 0.0, 1.0).spectral_abscissa(),
            None
        );
        let one = SMatrix::<f64, 1, 1>::new(-4.5);
        assert_eq!(one.spectral_abscissa(), Some(-4.5));
    }

    /// Against nalgebra's Schur-based eigenvalues, on random matrices with entries over many
    /// scales (complex pairs, real clusters, badly scaled rows), for one size.
    fn against_schur<const N: usize>(rng: &mut rand_chacha::ChaCha8Rng, cases: usize) {
        for case in 0..cases {
            let spread: f64 = [1.0, 1e3, 1e6][case % 3];
            let a = SMatrix::<f64, N, N>::from_fn(|i, j| {
                let v = 2.0 * rng.random::<f64>() - 1.0;
                let row = spread.powf(i as f64 / N as f64);
                let col = spread.powf(-(j as f64) / N as f64);
                if case % 5 == 4 && i > j + 1 {
                    0.0
                } else {
                    v * row * col
                }
            });
            let ours = abscissa(&a).unwrap();
            let mut b = a;
            super::super::balance::balance(&mut b);
            assert_eq!(abscissa_balanced(&b), Some(ours));
            let ev =
                nalgebra::DMatrix::from_iterator(N, N, a.iter().copied()).complex_eigenvalues();
            let theirs = ev.iter().map(|c| c.re).fold(f64::NEG_INFINITY, f64::max);
            let scale = ev.iter().map(|c| c.norm()).fold(0.0, f64::max).max(1e-300);
            // Both are backward stable; what the difference may be grows with the matrix's
            // imbalance (nalgebra does not balance) and the eigenvalues' condition.
            let tol = if spread > 1e3 { 1e-6 } else { 1e-9 };
            assert!(
                (ours - theirs).abs() <= tol * scale,
                "N = {N}, case {case}: {ours} vs {theirs} (scale {scale})"
            );
        }
    }

    #[test]
    fn matches_schur_on_random_matrices() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        against_schur::<2>(&mut rng, 300);
        against_schur::<3>(&mut rng, 300);
        against_schur::<4>(&mut rng, 300);
        against_schur::<5>(&mut rng, 300);
        against_schur::<6>(&mut rng, 300);
        against_schur::<8>(&mut rng, 300);
    }

    /// Known spectra: S diag-blocks S⁻¹ with random S and a row/column scaling over six
    /// decades (what balancing undoes), real eigenvalues and complex pairs.
    #[test]
    fn known_spectra_through_similarity() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for case in 0..200 {
            let mut d = nalgebra::Matrix6::<f64>::zeros();
            let mut top = f64::NEG_INFINITY;
            for b in 0..3 {
                let re = -1e3 * rng.random::<f64>() + 10.0 * rng.random::<f64>();
                top = top.max(re);
                let (i, j) = (2 * b, 2 * b + 1);
                if case % 2 == 0 {
                    let im = 100.0 * rng.random::<f64>() + 1.0;
                    (d[(i, i)], d[(i, j)], d[(j, i)], d[(j, j)]) = (re, im, -im, re);
                } else {
                    let other = re - 50.0 * rng.random::<f64>() - 1.0;
                    (d[(i, i)], d[(j, j)]) = (re, other);
                }
            }
            let s = nalgebra::Matrix6::from_fn(|i, j| {
                let v = 2.0 * rng.random::<f64>() - 1.0;
                v + if i == j { 3.0 } else { 0.0 }
            });
            let scale = nalgebra::Matrix6::from_fn(|i, j| {
                if i == j {
                    10f64.powi(i as i32 - 3)
                } else {
                    0.0
                }
            });
            let t = scale * s;
            let a = t * d * t.try_inverse().unwrap();
            let got = abscissa(&a).unwrap();
            assert!(
                (got - top).abs() <= 1e-8 * 1e3,
                "case {case}: {got} vs {top}"
            );
        }
    }

    /// Eigenvalues and sweeps of a balanced matrix, warm from `shifts` or cold.
    fn solve6(b: &nalgebra::Matrix6<f64>, shifts: Option<&Shifts<6>>) -> ([f64; 6], u32) {
        let mut h = *b;
        hessenberg(&mut h);
        let (mut wr, mut wi) = ([0.0; 6], [0.0; 6]);
        let sweeps = hqr(&mut h, (&mut wr, &mut wi), shifts).unwrap();
        wr.sort_by(f64::total_cmp);
        (wr, sweeps)
    }

    /// Along a slowly moving closed loop (the controller's, period after period) the last
    /// call's eigenvalues as first shifts give the same spectrum in fewer sweeps; shifts from an
    /// unrelated matrix still give the right spectrum.
    #[test]
    fn warm_shifts_give_the_spectrum_in_fewer_sweeps() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut random =
            || nalgebra::Matrix6::<f64>::from_fn(|_, _| 2.0 * rng.random::<f64>() - 1.0);
        let (a0, a1, unrelated) = (random() * 20.0, random(), random() * 50.0);
        let (mut cold_sweeps, mut warm_sweeps) = (0, 0);
        let mut shifts = Shifts::<6>::default();
        for k in 0..500 {
            let mut b = a0 + a1 * (k as f64 * 1e-3);
            super::super::balance::balance(&mut b);
            let (cold, n_cold) = solve6(&b, None);
            let (warm, n_warm) = solve6(&b, shifts.known.then_some(&shifts));
            let scale = cold.iter().map(|v| v.abs()).fold(1.0, f64::max);
            for (c, w) in cold.iter().zip(&warm) {
                assert!(
                    (c - w).abs() <= 1e-12 * scale,
                    "k = {k}: {cold:?} vs {warm:?}"
                );
            }
            let top = abscissa_warm(&b, &mut shifts).unwrap();
            assert!((top - cold[5]).abs() <= 1e-12 * scale);
            (cold_sweeps, warm_sweeps) = (cold_sweeps + n_cold, warm_sweeps + n_warm);
            let mut far = unrelated;
            super::super::balance::balance(&mut far);
            let mut wrong = Shifts::default();
            abscissa_warm(&far, &mut wrong).unwrap();
            let (odd, _) = solve6(&b, Some(&wrong));
            for (c, w) in cold.iter().zip(&odd) {
                assert!(
                    (c - w).abs() <= 1e-10 * scale,
                    "k = {k}: {cold:?} vs {odd:?}"
                );
            }
        }
        assert!(
            warm_sweeps * 4 < cold_sweeps * 3,
            "warm {warm_sweeps} against cold {cold_sweeps} sweeps"
        );
    }

    #[test]
    fn companion_and_defective_cases() {
        // Jordan block at -2 (defective): abscissa -2.
        let j = nalgebra::Matrix4::new(
            -2.0, 1.0, 0.0, 0.0, 0.0, -2.0, 1.0, 0.0, 0.0, 0.0, -2.0, 1.0, 0.0, 0.0, 0.0, -2.0,
        );
        assert!((abscissa(&j).unwrap() + 2.0).abs() < 1e-3);
        // Companion of (s + 1)(s + 2)(s² + 0.2 s + 100): roots -1, -2, -0.1 ± ~10i.
        let c = [1.0, 3.2, 102.6, 300.4, 200.0];
        let m = nalgebra::Matrix4::new(
            -c[1], -c[2], -c[3], -c[4], 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        );
        assert!((abscissa(&m).unwrap() + 0.1).abs() < 1e-10);
        // Already triangular, and the zero matrix.
        let u = nalgebra::Matrix3::new(-1.0, 5.0, 7.0, 0.0, -3.0, 2.0, 0.0, 0.0, 0.5);
        assert_eq!(abscissa(&u), Some(0.5));
        assert_eq!(abscissa(&nalgebra::Matrix3::zeros()), Some(0.0));
    }
}
