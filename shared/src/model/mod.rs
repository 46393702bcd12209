//! Planar n-link finger: parameters, presets and rigid-body dynamics
//! M(q) q̈ + C(q, q̇) q̇ + G(q) + b q̇ = τ (docs/architecture.md §4).
//!
//! Joint angles are relative (q_k is link k against link k−1, link 1 against +x); gravity acts
//! along −y. C is the Christoffel-symbol Coriolis matrix, so Ṁ − 2C is skew-symmetric.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

mod presets;
pub use presets::{HAND_LENGTH, HAND_PRESET, SEGMENT_FRACTIONS};

/// Most joints a finger may have.
pub const MAX_JOINTS: usize = 4;
/// Standard gravity (m/s²).
pub const GRAVITY: f64 = 9.81;

/// One rigid link, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Link {
    /// Length L (m).
    pub length: f64,
    /// Mass m (kg).
    pub mass: f64,
    /// Moment of inertia about the centre of mass, I (kg m²).
    pub inertia: f64,
    /// Distance l of the centre of mass from the proximal joint (m); default L/2.
    #[serde(default)]
    pub com: Option<f64>,
    /// Viscous joint friction b (N m s/rad); default 0.
    #[serde(default)]
    pub friction: f64,
    /// Coulomb joint friction c (N m), smoothed as c tanh(q̇ / 1e-3 rad/s); default 0. The
    /// controller compensates it and plant-sim simulates it.
    #[serde(default)]
    pub coulomb: f64,
    /// Lower joint limit (rad), enforced by the plant.
    #[serde(default)]
    pub min_angle: Option<f64>,
    /// Upper joint limit (rad), enforced by the plant.
    #[serde(default)]
    pub max_angle: Option<f64>,
}

impl Link {
    pub fn new(length: f64, mass: f64, inertia: f64) -> Self {
        Link {
            length,
            mass,
            inertia,
            com: None,
            friction: 0.0,
            coulomb: 0.0,
            min_angle: None,
            max_angle: None,
        }
    }
    /// Centre-of-mass distance actually used.
    pub fn com_distance(&self) -> f64 {
        self.com.unwrap_or(0.5 * self.length)
    }
}

/// Bad model parameters.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    #[error("a finger needs 1 to {MAX_JOINTS} links, got {0}")]
    JointCount(usize),
    #[error("link {link}: {what} must be a positive finite number, got {value}")]
    NotPositive {
        link: usize,
        what: &'static str,
        value: f64,
    },
    #[error("link {link}: centre of mass {com} m lies outside the link [0, {length}] m")]
    ComOutside { link: usize, com: f64, length: f64 },
    #[error("link {link}: friction and coulomb must be finite and ≥ 0, got {value}")]
    Friction { link: usize, value: f64 },
    #[error("link {link}: joint limits must be finite with min < max, got [{min}, {max}]")]
    Limits { link: usize, min: f64, max: f64 },
}

/// A validated finger.
#[derive(Debug, Clone, PartialEq)]
pub struct Finger {
    pub(crate) links: Vec<Link>,
}

impl Finger {
    /// Validate parameters (links numbered from 1 in messages).
    pub fn new(links: Vec<Link>) -> Result<Self, ModelError> {
        if links.is_empty() || links.len() > MAX_JOINTS {
            return Err(ModelError::JointCount(links.len()));
        }
        for (i, l) in links.iter().enumerate() {
            let link = i + 1;
            for (what, value) in [
                ("length", l.length),
                ("mass", l.mass),
                ("inertia", l.inertia),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(ModelError::NotPositive { link, what, value });
                }
            }
            let com = l.com_distance();
            if !(com.is_finite() && (0.0..=l.length).contains(&com)) {
                return Err(ModelError::ComOutside {
                    link,
                    com,
                    length: l.length,
                });
            }
            for value in [l.friction, l.coulomb] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(ModelError::Friction { link, value });
                }
            }
            let min = l.min_angle.unwrap_or(f64::NEG_INFINITY);
            let max = l.max_angle.unwrap_or(f64::INFINITY);
            let finite_ok =
                l.min_angle.is_none_or(f64::is_finite) && l.max_angle.is_none_or(f64::is_finite);
            if !finite_ok || min >= max {
                return Err(ModelError::Limits { link, min, max });
            }
        }
        Ok(Finger { links })
    }

    pub fn joints(&self) -> usize {
        self.links.len()
    }

    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// Fingertip position (x, y) in metres at joint angles `q` (one per link; extra entries
    /// are ignored), as [`Dynamics::fingertip`] without the fixed size.
    pub fn fingertip(&self, q: &[f64]) -> (f64, f64) {
        let mut theta = 0.0;
        self.links
            .iter()
            .zip(q)
            .fold((0.0, 0.0), |(x, y), (l, qa)| {
                theta += qa;
                (x + l.length * theta.cos(), y + l.length * theta.sin())
            })
    }

    /// Dynamics on stack matrices for J joints. Panics if J differs from the joint count (a
    /// programming error: callers dispatch on [`Finger::joints`]).
    pub fn dynamics<const J: usize>(&self) -> Dynamics<J> {
        assert_eq!(
            J,
            self.links.len(),
            "dynamics dimension must match the finger"
        );
        let mut d = Dynamics {
            length: [0.0; J],
            mass: [0.0; J],
            inertia: [0.0; J],
            com: [0.0; J],
            friction: [0.0; J],
            coulomb: [0.0; J],
            min: [f64::NEG_INFINITY; J],
            max: [f64::INFINITY; J],
        };
        for (k, l) in self.links.iter().enumerate() {
            d.length[k] = l.length;
            d.mass[k] = l.mass;
            d.inertia[k] = l.inertia;
            d.com[k] = l.com_distance();
            d.friction[k] = l.friction;
            d.coulomb[k] = l.coulomb;
            d.min[k] = l.min_angle.unwrap_or(f64::NEG_INFINITY);
            d.max[k] = l.max_angle.unwrap_or(f64::INFINITY);
        }
        d
    }
}

/// The dynamics of a J-link finger, copied into fixed arrays for the periodic loop.
#[derive(Debug, Clone, Copy)]
pub struct Dynamics<const J: usize> {
    pub length: [f64; J],
    pub mass: [f64; J],
    pub inertia: [f64; J],
    pub com: [f64; J],
    pub friction: [f64; J],
    /// Coulomb friction c (N m): the links' `coulomb`, plus a simulated plant's
    /// (`[plant] coulomb_friction`), smoothed as −c tanh(q̇ / [`COULOMB_SMOOTHING`]).
    pub coulomb: [f64; J],
    pub min: [f64; J],
    pub max: [f64; J],
}

/// The rate (rad/s) below which Coulomb friction fades linearly (tanh smoothing: no chatter
/// at rest, and RK4 sees a smooth right-hand side).
pub const COULOMB_SMOOTHING: f64 = 1e-3;

/// Absolute link angles θ_a = q_1 + … + q_a.
fn absolute<const J: usize>(q: &SVector<f64, J>) -> [f64; J] {
    let mut th = [0.0; J];
    let mut s = 0.0;
    for a in 0..J {
        s += q[a];
        th[a] = s;
    }
    th
}

impl<const J: usize> Dynamics<J> {
    /// Lever ρ_{k,a}: the length of segment a in the chain to the centre of mass of link k.
    #[inline]
    fn lever(&self, k: usize, a: usize) -> f64 {
        if a < k {
            self.length[a]
        } else {
            self.com[k]
        }
    }

    /// cos and sin of θ_a − θ_b for all a, b.
    fn differences(&self, q: &SVector<f64, J>) -> ([[f64; J]; J], [[f64; J]; J]) {
        let th = absolute(q);
        let mut c = [[0.0; J]; J];
        let mut s = [[0.0; J]; J];
        for a in 0..J {
            for b in 0..J {
                let (sn, cs) = (th[a] - th[b]).sin_cos();
                c[a][b] = cs;
                s[a][b] = sn;
            }
        }
        (c, s)
    }

    /// Inertia matrix M(q).
    pub fn mass_matrix(&self, q: &SVector<f64, J>) -> SMatrix<f64, J, J> {
        let (c, _) = self.differences(q);
        self.mass_matrix_from(&c)
    }

    #[allow(clippy::needless_range_loop)] // index arithmetic mirrors the formula
    fn mass_matrix_from(&self, c: &[[f64; J]; J]) -> SMatrix<f64, J, J> {
        let mut m = SMatrix::<f64, J, J>::zeros();
        for i in 0..J {
            for j in i..J {
                let mut v = 0.0;
                for k in j..J {
                    let mut dot = 0.0;
                    for a in i..=k {
                        for b in j..=k {
                            dot += self.lever(k, a) * self.lever(k, b) * c[a][b];
                        }
                    }
                    v += self.mass[k] * dot + self.inertia[k];
                }
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
        m
    }

    /// ∂M/∂q_c for every c: `dm[c]`.
    pub fn mass_matrix_derivatives(&self, q: &SVector<f64, J>) -> [SMatrix<f64, J, J>; J] {
        let (_, s) = self.differences(q);
        self.dm_from(&s)
    }

    #[allow(clippy::needless_range_loop)] // index arithmetic mirrors the formula
    fn dm_from(&self, s: &[[f64; J]; J]) -> [SMatrix<f64, J, J>; J] {
        let mut dm = [SMatrix::<f64, J, J>::zeros(); J];
        for (cidx, d) in dm.iter_mut().enumerate() {
            for i in 0..J {
                for j in i..J {
                    let mut v = 0.0;
                    for k in j..J {
                        let mut dot = 0.0;
                        for a in i..=k {
                            for b in j..=k {
                                // ∂θ_a/∂q_c − ∂θ_b/∂q_c
                                let w = (cidx <= a) as i32 - (cidx <= b) as i32;
                                if w != 0 {
                                    dot -= w as f64 * self.lever(k, a) * self.lever(k, b) * s[a][b];
                                }
                            }
                        }
                        v += self.mass[k] * dot;
                    }
                    d[(i, j)] = v;
                    d[(j, i)] = v;
                }
            }
        }
        dm
    }

    /// Christoffel Coriolis matrix C(q, q̇) (without friction).
    pub fn coriolis(&self, q: &SVector<f64, J>, qd: &SVector<f64, J>) -> SMatrix<f64, J, J> {
        let dm = self.mass_matrix_derivatives(q);
        Self::coriolis_from(&dm, qd)
    }

    fn coriolis_from(dm: &[SMatrix<f64, J, J>; J], qd: &SVector<f64, J>) -> SMatrix<f64, J, J> {
        let mut cm = SMatrix::<f64, J, J>::zeros();
        for i in 0..J {
            for j in 0..J {
                let mut v = 0.0;
                for (c, dmc) in dm.iter().enumerate() {
                    v += 0.5 * (dmc[(i, j)] + dm[j][(i, c)] - dm[i][(j, c)]) * qd[c];
                }
                cm[(i, j)] = v;
            }
        }
        cm
    }

    /// Gravity torques G(q) = ∂V/∂q.
    pub fn gravity(&self, q: &SVector<f64, J>) -> SVector<f64, J> {
        let th = absolute(q);
        let mut g = SVector::<f64, J>::zeros();
        for j in 0..J {
            let mut v = 0.0;
            for k in j..J {
                let mut s = 0.0;
                for (a, tha) in th.iter().enumerate().take(k + 1).skip(j) {
                    s += self.lever(k, a) * tha.cos();
                }
                v += self.mass[k] * s;
            }
            g[j] = GRAVITY * v;
        }
        g
    }

    /// Everything the controller needs at one state: M, C + diag(b) (friction folded into the
    /// velocity term) and G.
    pub fn terms(
        &self,
        q: &SVector<f64, J>,
        qd: &SVector<f64, J>,
    ) -> (SMatrix<f64, J, J>, SMatrix<f64, J, J>, SVector<f64, J>) {
        let (c, s) = self.differences(q);
        let m = self.mass_matrix_from(&c);
        let mut cm = Self::coriolis_from(&self.dm_from(&s), qd);
        for k in 0..J {
            cm[(k, k)] += self.friction[k];
        }
        (m, cm, self.gravity(q))
    }

    /// Joint accelerations under torques τ; `None` if M is singular or the input not finite.
    pub fn acceleration(
        &self,
        q: &SVector<f64, J>,
        qd: &SVector<f64, J>,
        tau: &SVector<f64, J>,
    ) -> Option<SVector<f64, J>> {
        let (m, c, g) = self.terms(q, qd);
        let mut rhs = tau - c * qd - g;
        // Only a perturbed plant has Coulomb friction; the nominal arithmetic stays untouched.
        if self.coulomb.iter().any(|c| *c != 0.0) {
            for k in 0..J {
                rhs[k] -= self.coulomb[k] * (qd[k] / COULOMB_SMOOTHING).tanh();
            }
        }
        crate::linalg::solve(&m, &rhs).ok()
    }

    /// Kinetic plus potential energy (J).
    pub fn energy(&self, q: &SVector<f64, J>, qd: &SVector<f64, J>) -> f64 {
        let m = self.mass_matrix(q);
        let th = absolute(q);
        let mut v = 0.0;
        for k in 0..J {
            let mut y = 0.0;
            for (a, tha) in th.iter().enumerate().take(k + 1) {
                y += self.lever(k, a) * tha.sin();
            }
            v += self.mass[k] * GRAVITY * y;
        }
        0.5 * qd.dot(&(m * qd)) + v
    }

    /// Fingertip position (x, y) in metres.
    pub fn fingertip(&self, q: &SVector<f64, J>) -> (f64, f64) {
        let th = absolute(q);
        th.iter()
            .zip(self.length.iter())
            .fold((0.0, 0.0), |(x, y), (t, l)| {
                (x + l * t.cos(), y + l * t.sin())
            })
    }

    /// One RK4 step of length `dt` with τ held; joint limits are applied after the step
    /// (the joint stops, its velocity into the stop is removed). `None` when the dynamics
    /// cannot be evaluated (singular M or non-finite values).
    pub fn rk4(
        &self,
        q: &SVector<f64, J>,
        qd: &SVector<f64, J>,
        tau: &SVector<f64, J>,
        dt: f64,
    ) -> Option<(SVector<f64, J>, SVector<f64, J>)> {
        let k1q = *qd;
        let k1v = self.acceleration(q, qd, tau)?;
        let k2q = qd + k1v * (0.5 * dt);
        let k2v = self.acceleration(&(q + k1q * (0.5 * dt)), &k2q, tau)?;
        let k3q = qd + k2v * (0.5 * dt);
        let k3v = self.acceleration(&(q + k2q * (0.5 * dt)), &k3q, tau)?;
        let k4q = qd + k3v * dt;
        let k4v = self.acceleration(&(q + k3q * dt), &k4q, tau)?;
        let mut qn = q + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (dt / 6.0);
        let mut vn = qd + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0);
        for k in 0..J {
            if qn[k] < self.min[k] {
                qn[k] = self.min[k];
                vn[k] = vn[k].max(0.0);
            } else if qn[k] > self.max[k] {
                qn[k] = self.max[k];
                vn[k] = vn[k].min(0.0);
            }
        }
        if qn.iter().chain(vn.iter()).all(|v| v.is_finite()) {
            Some((qn, vn))
        } else {
            None
        }
    }
}
