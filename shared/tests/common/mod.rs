//! Helpers shared by the numerical tests: frozen thesis models and deterministic randomness.
#![allow(dead_code)]

use nalgebra::{SMatrix, SVector};
use shared::model::Finger;
use shared::sdre::{Tracker, Variant, Weights};

/// Deterministic pseudo-random numbers in [-1, 1).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A frozen linear problem: A, E = B R⁻¹ Bᵀ, diag Q, diag F (scaled weights).
pub struct Frozen<const N: usize> {
    pub a: SMatrix<f64, N, N>,
    pub e: SMatrix<f64, N, N>,
    pub q: SVector<f64, N>,
    pub f: SVector<f64, N>,
}

pub fn thumb_at(q: [f64; 2], qd: [f64; 2]) -> Frozen<4> {
    let t = Tracker::<2, 4, 8, 10>::new(
        &Finger::thumb(),
        &Weights::thesis_thumb(),
        Variant::Exact,
        10.0,
    );
    let (a, _, e, _) = t.sdc(&q.into(), &qd.into()).unwrap();
    let (qw, _, fw) = t.scaled_weights();
    Frozen { a, e, q: qw, f: fw }
}

pub fn index_at(q: [f64; 3], qd: [f64; 3]) -> Frozen<6> {
    let t = Tracker::<3, 6, 12, 21>::new(
        &Finger::index(),
        &Weights::thesis_index(),
        Variant::Exact,
        10.0,
    );
    let (a, _, e, _) = t.sdc(&q.into(), &qd.into()).unwrap();
    let (qw, _, fw) = t.scaled_weights();
    Frozen { a, e, q: qw, f: fw }
}

pub fn rel<const R: usize, const C: usize>(
    x: &SMatrix<f64, R, C>,
    reference: &SMatrix<f64, R, C>,
) -> f64 {
    (x - reference).norm() / reference.norm().max(1e-300)
}
