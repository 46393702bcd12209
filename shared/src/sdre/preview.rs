//! The preview integrals of the `preview` variant: the integrals a and b of
//! [`super::horizon`] over the reference's preview window, exactly for a reference that is a
//! cubic Hermite spline through the window's points (angles and rates, with their rates), and the
//! tail beyond the window closed in form with the last point held.
//!
//! The window [t, t + (K−1)h] is cut into segments of length h. On a segment the reference is a
//! cubic polynomial p(r) = Σ c_k (r/h)^k, so each segment's contribution is Σ M_k c_k with the
//! moments M_k = ∫₀^ℓ e^{Acl u} (u/h)^k du. Both recursions only multiply by the decaying
//! e^{Acl h}: a runs from the end of the window back to t, b from t forward to tf.

use crate::linalg::{expm::norm1, lu::solve};
use crate::reference::RefPoint;
use nalgebra::{SMatrix, SVector};

use super::horizon::Horizon;
use super::SdreError;

/// e^{X ℓ} and the moments M_k = ∫₀^ℓ e^{X u} (u/h)^k du, k = 0..3.
#[derive(Debug, Clone, Copy)]
pub struct Moments<const N: usize> {
    pub e: SMatrix<f64, N, N>,
    pub m: [SMatrix<f64, N, N>; 4],
}

const BINOMIAL: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, 0.0],
    [1.0, 2.0, 1.0, 0.0],
    [1.0, 3.0, 3.0, 1.0],
];

/// Moments by a Taylor series on ℓ/2^s (‖X‖ ℓ/2^s ≤ 1/2) followed by s doublings
/// J_k(2δ) = J_k(δ) + e^{Xδ} Σ_i C(k,i) δ^{k−i} J_i(δ).
///
/// Built for AVX too, chosen at run time for more than four states where the CPU has it: the
/// same operations in the same order, the portable result bit for bit (tested). For four
/// states the AVX build's products were slower (a 4 × 4 product 7.6 → 9.4 ns); for six the
/// index step is 2–5 % faster.
pub fn moments<const N: usize>(x: &SMatrix<f64, N, N>, len: f64, h: f64) -> Moments<N> {
    #[cfg(target_arch = "x86_64")]
    if N > 4 && std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU supports AVX, checked on the line above.
        return unsafe { moments_avx(x, len, h) };
    }
    moments_portable(x, len, h)
}

/// [`moments_portable`] compiled for AVX.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn moments_avx<const N: usize>(x: &SMatrix<f64, N, N>, len: f64, h: f64) -> Moments<N> {
    moments_portable(x, len, h)
}

/// [`moments`] on the baseline instruction set.
#[inline(always)]
fn moments_portable<const N: usize>(x: &SMatrix<f64, N, N>, len: f64, h: f64) -> Moments<N> {
    let id = SMatrix::<f64, N, N>::identity();
    let norm = norm1(x) * len;
    let s = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let delta = len / 2f64.powi(s);
    let xd = x * delta;
    let mut term = id;
    let mut e = id;
    let mut j = [
        id * delta,
        id * (delta * delta / 2.0),
        id * (delta.powi(3) / 3.0),
        id * (delta.powi(4) / 4.0),
    ];
    for m in 1..40 {
        term = term * xd * (1.0 / m as f64);
        e += term;
        let mut dk = delta;
        for (k, jk) in j.iter_mut().enumerate() {
            *jk += term * (dk / (m + k + 1) as f64);
            dk *= delta;
        }
        if norm1(&term) < 1e-18 {
            break;
        }
    }
    let mut d = delta;
    for _ in 0..s {
        let mut next = j;
        for (k, nk) in next.iter_mut().enumerate() {
            let mut acc = SMatrix::<f64, N, N>::zeros();
            for (i, ji) in j.iter().enumerate().take(k + 1) {
                acc += ji * (BINOMIAL[k][i] * d.powi((k - i) as i32));
            }
            *nk += e * acc;
        }
        j = next;
        e = e * e;
        d *= 2.0;
    }
    let mut hk = 1.0;
    for jk in j.iter_mut() {
        *jk *= 1.0 / hk;
        hk *= h;
    }
    Moments { e, m: j }
}

/// A reference point in state order: z = [q1, q̇1, q2, q̇2, …] and its rate ż.
#[inline(always)]
pub fn state_point<const N: usize>(p: &RefPoint) -> (SVector<f64, N>, SVector<f64, N>) {
    let mut z = SVector::<f64, N>::zeros();
    let mut zd = SVector::<f64, N>::zeros();
    for k in 0..N / 2 {
        z[2 * k] = p.q[k];
        z[2 * k + 1] = p.qd[k];
        zd[2 * k] = p.qd[k];
        zd[2 * k + 1] = p.qdd[k];
    }
    (z, zd)
}

/// The cubic Hermite segment between two points, p(r) = Σ_k c_k (r/h)^k with
/// c = [z0, v0, 3(z1 − z0) − 2v0 − v1, 2(z0 − z1) + v0 + v1] (v = h ż), as a linear map of the
/// point data y = [z0, v0, z1, v1]: `HERMITE[k][m]` is c_k's weight on y_m.
const HERMITE: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [-3.0, -2.0, 3.0, -1.0],
    [2.0, 1.0, -2.0, 1.0],
];

/// Weights of the monomials of p(λh − u) in u/h on those of p(r) in r/h, for a segment of length
/// ℓ = λh (the forward integral b runs against the segment's direction):
/// `reflect(λ)[k][i]` is the weight of c_i in the k-th coefficient of the reflected polynomial.
fn reflect(lambda: f64) -> [[f64; 4]; 4] {
    let l2 = lambda * lambda;
    [
        [1.0, lambda, l2, l2 * lambda],
        [0.0, -1.0, -2.0 * lambda, -3.0 * l2],
        [0.0, 0.0, 1.0, 3.0 * lambda],
        [0.0, 0.0, 0.0, -1.0],
    ]
}

/// Σ_k w_k · map[k][m] for each m: weights on monomials turned into weights on what the
/// monomials are made of.
fn fold<const N: usize>(
    w: &[SMatrix<f64, N, N>; 4],
    map: &[[f64; 4]; 4],
) -> [SMatrix<f64, N, N>; 4] {
    let mut out = [SMatrix::<f64, N, N>::zeros(); 4];
    for (k, wk) in w.iter().enumerate() {
        for (m, om) in out.iter_mut().enumerate() {
            if map[k][m] != 0.0 {
                *om += wk * map[k][m];
            }
        }
    }
    out
}

/// One segment's weights in balanced coordinates on the point data [z0, v0, z1, v1] of its two
/// ends: the a side from HA_k = M_kᵀ diag(t∘q), the b side from HB_k = M_k diag(1/t) D diag(q)
/// applied to the reflected segment. Folding the Hermite and reflection maps into the weights
/// once per step leaves matrix-vector products per segment and side.
struct SegmentWeights<const N: usize> {
    e: SMatrix<f64, N, N>,
    et: SMatrix<f64, N, N>,
    pa: [SMatrix<f64, N, N>; 4],
    pb: [SMatrix<f64, N, N>; 4],
}

/// A point's data for the recursions: the state z = [q1, q̇1, …] and v = h ż = h [q̇1, q̈1, …].
type Point<const N: usize> = (SVector<f64, N>, SVector<f64, N>);

impl<const N: usize> SegmentWeights<N> {
    /// Weights of a segment integrated over λh of its length h.
    fn new(m: &Moments<N>, tq: &SVector<f64, N>, db: &SMatrix<f64, N, N>, lambda: f64) -> Self {
        let mut ha = [SMatrix::<f64, N, N>::zeros(); 4];
        let mut hb = ha;
        for k in 0..4 {
            let mt = m.m[k].transpose();
            ha[k] = SMatrix::from_fn(|i, j| mt[(i, j)] * tq[j]);
            hb[k] = m.m[k] * db;
        }
        let hb = fold(&hb, &reflect(lambda));
        SegmentWeights {
            e: m.e,
            et: m.e.transpose(),
            pa: fold(&ha, &HERMITE),
            pb: fold(&hb, &HERMITE),
        }
    }

    /// The a side's weights on a segment's first point.
    #[inline]
    fn a_lo(&self, y: &Point<N>) -> SVector<f64, N> {
        self.pa[0] * y.0 + self.pa[1] * y.1
    }

    #[inline]
    fn a(&self, y0: &Point<N>, y1: &Point<N>) -> SVector<f64, N> {
        self.a_lo(y0) + self.pa[2] * y1.0 + self.pa[3] * y1.1
    }

    /// The b side's weights on a segment's last point.
    #[inline]
    fn b_hi(&self, y: &Point<N>) -> SVector<f64, N> {
        self.pb[2] * y.0 + self.pb[3] * y.1
    }

    #[inline]
    fn b(&self, y0: &Point<N>, y1: &Point<N>) -> SVector<f64, N> {
        self.pb[0] * y0.0 + self.pb[1] * y0.1 + self.b_hi(y1)
    }
}

/// The recursion over whole segments with the weights of a segment's two ends combined into
/// one point's: for a_j = Eᵀ a_{j+1} + W_lo y_j + W_hi y_{j+1}, â_j = a_j − W_lo y_j runs
/// â_j = Eᵀ â_{j+1} + (Eᵀ W_lo + W_hi) y_{j+1}, and for b_{j+1} = E b_j + V_lo y_j + V_hi y_{j+1},
/// b̂_j = b_j − V_hi y_j runs b̂_{j+1} = E b̂_j + (E V_hi + V_lo) y_j: one point's weights per
/// segment instead of two. A point's v repeats h q̇ of its z (v's even entries), so its weights
/// move onto z's odd columns and only v's odd entries (h q̈) are multiplied.
struct Combined<const N: usize> {
    /// e^{X h}ᵀ (a) or e^{X h} (b).
    e: SMatrix<f64, N, N>,
    /// Weights on z.
    z: SMatrix<f64, N, N>,
    /// Weights on v (its odd columns used).
    v: SMatrix<f64, N, N>,
}

impl<const N: usize> Combined<N> {
    fn new(e: &SMatrix<f64, N, N>, p: [&SMatrix<f64, N, N>; 4], h: f64) -> Self {
        // p = [weights on z and v of the point multiplied by e, then of the other point].
        let mut z = e * p[0] + p[2];
        let v = e * p[1] + p[3];
        for k in 0..N / 2 {
            let moved = v.column(2 * k) * h;
            let mut col = z.column_mut(2 * k + 1);
            col += moved;
        }
        Combined { e: *e, z, v }
    }

    /// e x + W y (v's even entries taken as h times z's odd ones).
    #[inline(always)]
    fn next(&self, x: &SVector<f64, N>, y: &Point<N>) -> SVector<f64, N> {
        let mut out = self.e * x + self.z * y.0;
        for k in 0..N / 2 {
            out += self.v.column(2 * k + 1) * y.1[2 * k + 1];
        }
        out
    }
}

/// The two recursions over the whole segments of `points` (its last point the range's end):
/// â backward with `ca`, b̂ forward with `cb`, in one loop.
#[inline(always)]
fn recursions_portable<const N: usize>(
    ca: &Combined<N>,
    cb: &Combined<N>,
    (mut ahat, mut bhat): (SVector<f64, N>, SVector<f64, N>),
    points: &[RefPoint],
    h: f64,
) -> (SVector<f64, N>, SVector<f64, N>) {
    let point = |p: &RefPoint| -> Point<N> {
        let (z, zd) = state_point::<N>(p);
        (z, zd * h)
    };
    let full = points.len() - 1;
    for i in 0..full {
        ahat = ca.next(&ahat, &point(&points[full - i]));
        bhat = cb.next(&bhat, &point(&points[i]));
    }
    (ahat, bhat)
}

/// [`recursions_portable`] compiled for AVX: the same operations in the same order (no fused
/// multiply-add), four lanes wide instead of two; the result is the portable one bit for bit
/// (tested).
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn recursions_avx<const N: usize>(
    ca: &Combined<N>,
    cb: &Combined<N>,
    hats: (SVector<f64, N>, SVector<f64, N>),
    points: &[RefPoint],
    h: f64,
) -> (SVector<f64, N>, SVector<f64, N>) {
    recursions_portable(ca, cb, hats, points, h)
}

/// The recursions on the widest vectors the CPU has (AVX where there is, detected once).
fn recursions<const N: usize>(
    ca: &Combined<N>,
    cb: &Combined<N>,
    hats: (SVector<f64, N>, SVector<f64, N>),
    points: &[RefPoint],
    h: f64,
) -> (SVector<f64, N>, SVector<f64, N>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU supports AVX, checked on the line above.
        return unsafe { recursions_avx(ca, cb, hats, points, h) };
    }
    recursions_portable(ca, cb, hats, points, h)
}

/// The integration range [0, end] in whole segments of `h` (at most `last`) and the remainder
/// ρ of a partial segment (0 when there is none, or the window's end is reached).
fn split(end: f64, h: f64, last: usize) -> (usize, f64) {
    let full = (((end / h) * (1.0 + 1e-12)).floor() as usize).min(last);
    let rho = end - full as f64 * h;
    if full == last || rho <= 1e-12 * h {
        (full, 0.0)
    } else {
        (full, rho)
    }
}

/// The tail beyond the window over `s` seconds, the reference held: e^{B s} and
/// ∫₀ˢ e^{B u} du = B⁻¹(e^{B s} − I) (B is the balanced closed loop, which decays).
fn held_tail<const N: usize>(
    b: &SMatrix<f64, N, N>,
    s: f64,
) -> Result<(SMatrix<f64, N, N>, SMatrix<f64, N, N>), SdreError> {
    let id = SMatrix::<f64, N, N>::identity();
    let et = expm(&(b * s)).map_err(|_| SdreError::NotFinite("matrix exponential"))?;
    let it = solve(b, &(et - id)).map_err(|_| SdreError::Horizon)?;
    Ok((et, it))
}

/// The exponentials of the preview integrals over the horizon τ for a window of `last`
/// segments of length `h`, in balanced coordinates: the segment moments (whole and partial),
/// the held tail beyond the window, and from them Φ = e^{B τ} as the product of the tail's
/// exponential and powers of the segment's (e^{B jh} = (e^{B h})^j), so the horizon needs no
/// exponential of its own. Every factor decays.
pub struct Exponentials<const N: usize> {
    full: usize,
    rho: f64,
    whole: Moments<N>,
    partial: Option<Moments<N>>,
    tail: Option<(SMatrix<f64, N, N>, SMatrix<f64, N, N>)>,
    /// e^{B τ} (balanced).
    pub phi: SMatrix<f64, N, N>,
}

/// x^n by repeated squaring.
fn power<const N: usize>(x: &SMatrix<f64, N, N>, mut n: usize) -> SMatrix<f64, N, N> {
    let mut out = SMatrix::<f64, N, N>::identity();
    let mut sq = *x;
    while n > 0 {
        if n & 1 == 1 {
            out = sq * out;
        }
        n >>= 1;
        if n > 0 {
            sq = sq * sq;
        }
    }
    out
}

impl<const N: usize> Exponentials<N> {
    /// For the balanced closed loop `b`, horizon `tau` ≥ 0, `last` ≥ 1 segments of `h` > 0.
    pub fn new(b: &SMatrix<f64, N, N>, tau: f64, last: usize, h: f64) -> Result<Self, SdreError> {
        let window = last as f64 * h;
        let (full, rho) = split(tau.min(window), h, last);
        let whole = moments(b, h, h);
        let partial = (rho > 0.0).then(|| moments(b, rho, h));
        let tail = if tau > window {
            Some(held_tail(b, tau - window)?)
        } else {
            None
        };
        let mut phi = power(&whole.e, full);
        if let Some(p) = &partial {
            phi = p.e * phi;
        }
        if let Some((et, _)) = &tail {
            phi = et * phi;
        }
        Ok(Exponentials {
            full,
            rho,
            whole,
            partial,
            tail,
            phi,
        })
    }
}

/// The integrals a and b over [t, tf] for the preview window `points` (spacing `h`, first point
/// at t), the reference held at the last point beyond the window. `q` is diag(Q).
pub fn preview_integrals<const N: usize>(
    hz: &Horizon<N>,
    q: &SVector<f64, N>,
    points: &[RefPoint],
    h: f64,
) -> Result<(SVector<f64, N>, SVector<f64, N>), SdreError> {
    if hz.tau == 0.0 {
        return Ok((SVector::zeros(), SVector::zeros()));
    }
    if points.len() < 2 || !(h.is_finite() && h > 0.0) {
        return Err(SdreError::Preview);
    }
    let ex = Exponentials::new(&hz.bal.b, hz.tau, points.len() - 1, h)?;
    preview_integrals_with(hz, &ex, q, points, h)
}

/// [`preview_integrals`] with the exponentials already computed (for the same τ, window and
/// balanced closed loop as `hz`).
pub fn preview_integrals_with<const N: usize>(
    hz: &Horizon<N>,
    ex: &Exponentials<N>,
    q: &SVector<f64, N>,
    points: &[RefPoint],
    h: f64,
) -> Result<(SVector<f64, N>, SVector<f64, N>), SdreError> {
    let zero = SVector::<f64, N>::zeros();
    if hz.tau == 0.0 {
        return Ok((zero, zero));
    }
    if points.len() < 2 || !(h.is_finite() && h > 0.0) {
        return Err(SdreError::Preview);
    }
    let bal = &hz.bal;
    let t = &bal.t;
    let tq = t.component_mul(q);
    let db = SMatrix::<f64, N, N>::from_fn(|i, j| hz.d[(i, j)] * q[j] / t[i]);
    let last = points.len() - 1;
    let (full, rho) = (ex.full, ex.rho);
    let wh = SegmentWeights::new(&ex.whole, &tq, &db, 1.0);
    let wr = ex
        .partial
        .as_ref()
        .map(|m| SegmentWeights::new(m, &tq, &db, rho / h));
    // The points in state order, z and v = h ż.
    let point = |j: usize| -> Point<N> {
        let (z, zd) = state_point::<N>(&points[j]);
        (z, zd * h)
    };
    // Tail beyond the window, reference held at the last point.
    let (zl, _) = state_point::<N>(&points[last]);
    let tail = &ex.tail;
    // a: backward from the end of the integration range.
    let mut a = match tail {
        Some((_, it)) => it.transpose() * tq.component_mul(&zl),
        None => zero,
    };
    let end = point(full);
    if let Some(w) = &wr {
        a = w.et * a + w.a(&end, &point(full + 1));
    }
    let (pa, pb) = (&wh.pa, &wh.pb);
    let ca = Combined::new(&wh.et, [&pa[0], &pa[1], &pa[2], &pa[3]], h);
    let cb = Combined::new(&wh.e, [&pb[2], &pb[3], &pb[0], &pb[1]], h);
    let ahat = a - wh.a_lo(&end);
    // b: forward from t, in the same loop as a (two independent chains of products).
    let bhat = -wh.b_hi(&point(0));
    let (ahat, bhat) = recursions(&ca, &cb, (ahat, bhat), &points[..=full], h);
    let a = ahat + wh.a_lo(&point(0));
    let mut b = bhat + wh.b_hi(&end);
    if let Some(w) = &wr {
        b = w.e * b + w.b(&end, &point(full + 1));
    }
    if let Some((et, it)) = tail {
        b = et * b + it * (db * zl);
    }
    let a = a.component_div(t);
    let b = b.component_mul(t);
    if a.iter().chain(b.iter()).all(|v| v.is_finite()) {
        Ok((a, b))
    } else {
        Err(SdreError::NotFinite("preview integral"))
    }
}

use crate::linalg::expm;

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    /// The recursions and the moments compiled for AVX give the portable build's results bit
    /// for bit (where the CPU has AVX; elsewhere only the portable build runs).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx_builds_are_the_portable_ones() {
        use nalgebra::Matrix6;
        use rand::{RngExt, SeedableRng};
        if !std::arch::is_x86_feature_detected!("avx") {
            return;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut next = || rng.random::<f64>() - 0.5;
        for _ in 0..20 {
            let mut m = || Matrix6::from_fn(|_, _| next());
            let ca = Combined {
                e: m() * 0.5,
                z: m(),
                v: m(),
            };
            let cb = Combined {
                e: m() * 0.5,
                z: m(),
                v: m(),
            };
            let x = m() * 40.0 - Matrix6::identity() * 30.0;
            let points: Vec<RefPoint> = (0..64)
                .map(|_| RefPoint {
                    q: std::array::from_fn(|_| next()),
                    qd: std::array::from_fn(|_| next() * 3.0),
                    qdd: std::array::from_fn(|_| next() * 30.0),
                })
                .collect();
            let hats = (
                SVector::from_fn(|_, _| next()),
                SVector::from_fn(|_, _| next()),
            );
            let portable = recursions_portable(&ca, &cb, hats, &points, 0.02);
            // SAFETY: AVX is present, checked above.
            let avx = unsafe { recursions_avx(&ca, &cb, hats, &points, 0.02) };
            assert_eq!(portable, avx);
            for len in [0.02, 0.013, 0.2] {
                let portable = moments_portable(&x, len, 0.02);
                // SAFETY: AVX is present, checked above.
                let avx = unsafe { moments_avx(&x, len, 0.02) };
                assert_eq!((portable.e, portable.m), (avx.e, avx.m));
            }
        }
    }

    /// Φ from the segment's powers, a partial segment and the held tail equals one exponential
    /// of the whole horizon, for a horizon inside the window, on a segment boundary, and past
    /// the window.
    #[test]
    fn phi_from_powers_equals_one_exponential() {
        let b = Matrix4::new(
            -3.0, 1.0, 0.2, 0.0, -50.0, -12.0, 3.0, 0.1, 0.0, 0.5, -1.0, 1.0, 4.0, 0.0, -80.0, -9.0,
        );
        let (last, h) = (63, 0.02);
        for tau in [0.013, 0.4, 0.4137, 1.26, 2.5, 7.9] {
            let ex = Exponentials::new(&b, tau, last, h).unwrap();
            let direct = expm(&(b * tau)).unwrap();
            let err = (ex.phi - direct).norm() / direct.norm().max(1e-300);
            assert!(err < 1e-11, "tau = {tau}: relative difference {err:e}");
        }
    }
}
