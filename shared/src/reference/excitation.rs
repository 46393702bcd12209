//! The excitation reference (`reference.kind = "excitation"`): per joint a band-limited
//! Fourier series z(t) = c + s Σₕ (aₕ sin hωt + bₕ cos hωt), h = 1 … H, ω = 2π f₀, for
//! recording an identification run (`hand identify`). The coefficients are drawn uniformly in
//! [−1, 1] from a seed (the same seed, the same motion); c is the middle of the joint's range and
//! the scale s the largest that keeps the motion within `fill` of its half range around c and
//! its rate within `peak_rate` (both found on 4,096 points of one base period). Periodic in
//! 1/f₀, so a run of whole periods excites every harmonic evenly.

use std::f64::consts::TAU;

use crate::model::MAX_JOINTS;

/// The most harmonics.
pub const MAX_HARMONICS: usize = 10;
/// Points of one base period on which the range and the peak rate are found.
const GRID: usize = 4096;

/// The series of every joint. Evaluated without allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    omega: f64,
    harmonics: usize,
    center: [f64; MAX_JOINTS],
    a: [[f64; MAX_HARMONICS]; MAX_JOINTS],
    b: [[f64; MAX_HARMONICS]; MAX_JOINTS],
}

/// What the series is built from.
#[derive(Debug, Clone, Copy)]
pub struct ExcitationSpec {
    pub base_frequency_hz: f64,
    pub harmonics: usize,
    /// rad/s.
    pub peak_rate: f64,
    /// Share of each joint's half range the motion may cover, (0, 1].
    pub fill: f64,
    pub seed: u64,
}

/// splitmix64: a uniform value in [−1, 1] for each (seed, joint, harmonic, which).
fn uniform(seed: u64, j: usize, h: usize, which: u64) -> f64 {
    let mut z = seed
        .wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(1 + (j * 64 + h * 2) as u64 + which));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

impl Excitation {
    /// The series for joints with limits `limits` (finite, min < max).
    pub fn new(spec: &ExcitationSpec, limits: &[(f64, f64)]) -> Self {
        let h_n = spec.harmonics.clamp(1, MAX_HARMONICS);
        let mut e = Excitation {
            omega: TAU * spec.base_frequency_hz,
            harmonics: h_n,
            center: [0.0; MAX_JOINTS],
            a: [[0.0; MAX_HARMONICS]; MAX_JOINTS],
            b: [[0.0; MAX_HARMONICS]; MAX_JOINTS],
        };
        for (j, (lo, hi)) in limits.iter().enumerate().take(MAX_JOINTS) {
            for h in 0..h_n {
                e.a[j][h] = uniform(spec.seed, j, h, 0);
                e.b[j][h] = uniform(spec.seed, j, h, 1);
            }
            e.center[j] = 0.5 * (lo + hi);
            let (span, rate) = e.extremes(j);
            let half = 0.5 * (hi - lo) * spec.fill;
            let s = (half / span).min(spec.peak_rate / rate);
            for h in 0..h_n {
                e.a[j][h] *= s;
                e.b[j][h] *= s;
            }
        }
        e
    }

    /// The largest |z − c| and |ż| of joint `j` over one base period.
    fn extremes(&self, j: usize) -> (f64, f64) {
        let period = TAU / self.omega;
        (0..GRID).fold((0.0f64, 0.0f64), |(s, r), i| {
            let (q, qd, _) = self.joint(j, i as f64 * period / GRID as f64);
            (s.max((q - self.center[j]).abs()), r.max(qd.abs()))
        })
    }

    /// Angle, rate and acceleration of joint `k` at `t`.
    pub fn joint(&self, k: usize, t: f64) -> (f64, f64, f64) {
        let (mut q, mut qd, mut qdd) = (self.center[k], 0.0, 0.0);
        for h in 0..self.harmonics {
            let w = self.omega * (h + 1) as f64;
            let (s, c) = (w * t).sin_cos();
            let (a, b) = (self.a[k][h], self.b[k][h]);
            q += a * s + b * c;
            qd += w * (a * c - b * s);
            qdd -= w * w * (a * s + b * c);
        }
        (q, qd, qdd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: ExcitationSpec = ExcitationSpec {
        base_frequency_hz: 0.2,
        harmonics: 5,
        peak_rate: 2.0,
        fill: 0.8,
        seed: 7,
    };

    #[test]
    fn it_stays_within_its_share_of_the_range_and_its_peak_rate() {
        let limits = [(-0.35, 1.22), (-0.26, 1.40)];
        let e = Excitation::new(&SPEC, &limits);
        let (mut span, mut rate) = ([0.0f64; 2], [0.0f64; 2]);
        // Brute force over two base periods on a grid finer than the construction's.
        for i in 0..100_000 {
            let t = i as f64 * 1e-4;
            for (j, (lo, hi)) in limits.iter().enumerate() {
                let (q, qd, _) = e.joint(j, t);
                let c = 0.5 * (lo + hi);
                span[j] = span[j].max((q - c).abs() / (0.5 * (hi - lo)));
                rate[j] = rate[j].max(qd.abs());
                assert!(q > *lo && q < *hi);
            }
        }
        for j in 0..2 {
            // One of the two bounds is reached (to the grid's resolution), neither exceeded.
            assert!(
                span[j] <= 0.8 * 1.0001 && rate[j] <= 2.0 * 1.0001,
                "{span:?} {rate:?}"
            );
            assert!(
                span[j] >= 0.8 * 0.999 || rate[j] >= 2.0 * 0.999,
                "{span:?} {rate:?}"
            );
        }
    }

    #[test]
    fn rates_are_derivatives_and_a_seed_is_a_motion() {
        let limits = [(-0.35, 1.22), (-0.26, 1.40), (-0.1, 1.9)];
        let e = Excitation::new(&SPEC, &limits);
        let h = 1e-6;
        for &t in &[0.0, 0.7, 3.1, 4.9] {
            for j in 0..3 {
                let (_, v, a) = e.joint(j, t);
                let (p1, v1, _) = e.joint(j, t + h);
                let (p0, v0, _) = e.joint(j, t - h);
                assert!((v - (p1 - p0) / (2.0 * h)).abs() < 1e-6 * (1.0 + v.abs()));
                assert!((a - (v1 - v0) / (2.0 * h)).abs() < 1e-5 * (1.0 + a.abs()));
            }
        }
        assert_eq!(e, Excitation::new(&SPEC, &limits));
        let other = Excitation::new(&ExcitationSpec { seed: 8, ..SPEC }, &limits);
        assert_ne!(e.joint(0, 1.0), other.joint(0, 1.0));
    }
}
