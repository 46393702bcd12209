//! The finger's inverse dynamics as a linear function of its parameters. A planar chain's
//! τ = M(q) q̈ + C(q, q̇) q̇ + G(q) + b q̇ + c tanh(q̇ / ε) is linear in, per link k, the mass
//! m_k, the first moment h_k = m_k l_k (l_k the centre of mass's distance from the joint) and the
//! inertia about the joint J_k = I_k + m_k l_k², and per joint in b_k and c_k. The masses are
//! not identifiable from joint torques on their own: a distal link's mass enters exactly as
//! extra first moment and inertia of the links before it (L_a its length), so the **base
//! parameters** are, per link a,
//!
//! ```text
//! h̄_a = m_a l_a + L_a Σ_{k>a} m_k,    J̄_a = I_a + m_a l_a² + L_a² Σ_{k>a} m_k,    b_a,    c_a
//! ```
//!
//! (the test below checks the mass columns are that combination). With the centre-of-mass
//! distances l_k taken from the model, the masses and inertias follow from h̄ and J̄ link by link
//! from the tip ([`links_from_base`]).

use shared::model::{Link, COULOMB_SMOOTHING, GRAVITY};

/// Base parameters per link, in this order.
pub const PER_LINK: usize = 4;
/// Their names (for messages and the report).
pub const NAMES: [&str; PER_LINK] = ["first moment", "inertia", "viscous friction", "coulomb"];
/// Their units.
pub const UNITS: [&str; PER_LINK] = ["kg m", "kg m²", "N m s/rad", "N m"];

/// The inertial parameters (m, h, J) of every link, the lever arms and the joint angles'
/// cosines and sines: everything the linear form needs.
struct Chain<'a> {
    length: &'a [f64],
    m: &'a [f64],
    h: &'a [f64],
    j: &'a [f64],
}

impl Chain<'_> {
    /// The weight of cos(θ_a − θ_b) in link k's contribution to M.
    fn w(&self, k: usize, a: usize, b: usize) -> f64 {
        match (a < k, b < k) {
            (true, true) => self.m[k] * self.length[a] * self.length[b],
            (true, false) => self.h[k] * self.length[a],
            (false, true) => self.h[k] * self.length[b],
            (false, false) => self.j[k],
        }
    }

    /// M_ij and ∂M_ij/∂q_c (`dm[c][i][j]`) at the absolute angles `th`.
    fn mass(&self, th: &[f64]) -> (Vec<Vec<f64>>, Vec<Vec<Vec<f64>>>) {
        let n = th.len();
        let mut m = vec![vec![0.0; n]; n];
        let mut dm = vec![vec![vec![0.0; n]; n]; n];
        for i in 0..n {
            for jj in 0..n {
                for k in i.max(jj)..n {
                    for a in i..=k {
                        for b in jj..=k {
                            let w = self.w(k, a, b);
                            let (s, c) = (th[a] - th[b]).sin_cos();
                            m[i][jj] += w * c;
                            for (cq, d) in dm.iter_mut().enumerate() {
                                let dd = (cq <= a) as i32 - (cq <= b) as i32;
                                d[i][jj] -= w * s * dd as f64;
                            }
                        }
                    }
                }
            }
        }
        (m, dm)
    }

    /// G at the absolute angles `th`.
    fn gravity(&self, th: &[f64]) -> Vec<f64> {
        let n = th.len();
        (0..n)
            .map(|i| {
                let mut g = 0.0;
                for k in i..n {
                    for (a, tha) in th.iter().enumerate().take(k + 1).skip(i) {
                        let gw = if a < k {
                            self.m[k] * self.length[a]
                        } else {
                            self.h[k]
                        };
                        g += gw * tha.cos();
                    }
                }
                GRAVITY * g
            })
            .collect()
    }

    /// The momentum p = M q̇ and β = Cᵀ q̇ − G = ½ ∂(q̇ᵀ M q̇)/∂q − G (no friction).
    fn momentum(&self, q: &[f64], qd: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = q.len();
        let th = absolute(q);
        let (m, dm) = self.mass(&th);
        let g = self.gravity(&th);
        let p = (0..n)
            .map(|i| (0..n).map(|j| m[i][j] * qd[j]).sum())
            .collect();
        let beta = (0..n)
            .map(|i| {
                let mut v = 0.0;
                for j in 0..n {
                    for c in 0..n {
                        v += 0.5 * dm[i][j][c] * qd[j] * qd[c];
                    }
                }
                v - g[i]
            })
            .collect();
        (p, beta)
    }

    /// τ = M q̈ + C q̇ + G for this chain (no friction), at one state.
    #[cfg(test)]
    fn torque(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<f64> {
        let n = q.len();
        let th = absolute(q);
        let (m, dm) = self.mass(&th);
        let g = self.gravity(&th);
        (0..n)
            .map(|i| {
                let mut t = 0.0;
                for jj in 0..n {
                    t += m[i][jj] * qdd[jj];
                    for c in 0..n {
                        t += dm[c][i][jj] * qd[c] * qd[jj] - 0.5 * dm[i][jj][c] * qd[jj] * qd[c];
                    }
                }
                t + g[i]
            })
            .collect()
    }
}

/// θ_a = q_1 + … + q_a.
fn absolute(q: &[f64]) -> Vec<f64> {
    q.iter()
        .scan(0.0, |s, v| {
            *s += v;
            Some(*s)
        })
        .collect()
}

/// A chain with one base parameter at 1 and every other at 0 (`i` in [`NAMES`] order; the
/// frictions give the zero chain).
fn unit_chain<'a>(lengths: &'a [f64], zero: &'a [f64], unit: &'a [f64], i: usize) -> Chain<'a> {
    let (h, j) = match i % PER_LINK {
        0 => (unit, zero),
        1 => (zero, unit),
        _ => (zero, zero),
    };
    Chain {
        length: lengths,
        m: zero,
        h,
        j,
    }
}

/// The momentum form at one state, per base parameter ([`NAMES`] order): the column of the
/// momentum p = M q̇ and of β = Cᵀ q̇ − G − b q̇ − c tanh(q̇/ε), so that for the finger's
/// parameters φ, ṗ(φ) = τ + β(φ) (no acceleration needed).
pub fn momentum_columns(lengths: &[f64], q: &[f64], qd: &[f64]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let n = lengths.len();
    let zero = vec![0.0; n];
    let (mut ps, mut betas) = (
        Vec::with_capacity(PER_LINK * n),
        Vec::with_capacity(PER_LINK * n),
    );
    for i in 0..PER_LINK * n {
        let a = i / PER_LINK;
        let mut unit = zero.clone();
        unit[a] = 1.0;
        match i % PER_LINK {
            0 | 1 => {
                let (p, beta) = unit_chain(lengths, &zero, &unit, i).momentum(q, qd);
                ps.push(p);
                betas.push(beta);
            }
            kind => {
                let mut beta = zero.clone();
                beta[a] = if kind == 2 {
                    -qd[a]
                } else {
                    -(qd[a] / COULOMB_SMOOTHING).tanh()
                };
                ps.push(zero.clone());
                betas.push(beta);
            }
        }
    }
    (ps, betas)
}

/// The inverse-dynamics regressor at one state: one column (n torques) per base parameter,
/// [`PER_LINK`] per link in [`NAMES`] order. `lengths` are the links' lengths. The fit uses the
/// momentum form ([`momentum_columns`]); this form is the tests' check of the linear form against
/// the model's own M q̈ + C q̇ + G.
#[cfg(test)]
fn columns(lengths: &[f64], q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<Vec<f64>> {
    let n = lengths.len();
    let zero = vec![0.0; n];
    (0..PER_LINK * n)
        .map(|i| {
            let a = i / PER_LINK;
            let mut unit = zero.clone();
            unit[a] = 1.0;
            match i % PER_LINK {
                0 | 1 => unit_chain(lengths, &zero, &unit, i).torque(q, qd, qdd),
                2 => {
                    unit[a] = qd[a];
                    unit
                }
                _ => {
                    unit[a] = (qd[a] / COULOMB_SMOOTHING).tanh();
                    unit
                }
            }
        })
        .collect()
}

/// The base parameters of `links` ([`NAMES`] order per link).
pub fn base_of(links: &[Link]) -> Vec<f64> {
    let n = links.len();
    let mut out = Vec::with_capacity(PER_LINK * n);
    for a in 0..n {
        let l = &links[a];
        let beyond: f64 = links[a + 1..].iter().map(|k| k.mass).sum();
        let c = l.com_distance();
        out.push(l.mass * c + l.length * beyond);
        out.push(l.inertia + l.mass * c * c + l.length * l.length * beyond);
        out.push(l.friction);
        out.push(l.coulomb);
    }
    out
}

/// Links with base parameters `base`, the model's lengths, centres of mass and limits kept:
/// from the tip, m_a = (h̄_a − L_a Σ_{k>a} m_k) / l_a and I_a = J̄_a − m_a l_a² − L_a² Σ_{k>a} m_k.
/// `Err(link, what)` when a mass or an inertia comes out ≤ 0 (no such finger explains them).
pub fn links_from_base(model: &[Link], base: &[f64]) -> Result<Vec<Link>, (usize, &'static str)> {
    let n = model.len();
    let mut links = model.to_vec();
    let mut beyond = 0.0;
    for a in (0..n).rev() {
        let p = &base[PER_LINK * a..PER_LINK * (a + 1)];
        let (len, c) = (model[a].length, model[a].com_distance());
        let mass = (p[0] - len * beyond) / c;
        let inertia = p[1] - mass * c * c - len * len * beyond;
        if !(mass.is_finite() && mass > 0.0) {
            return Err((a + 1, "mass"));
        }
        if !(inertia.is_finite() && inertia > 0.0) {
            return Err((a + 1, "inertia"));
        }
        links[a] = Link {
            mass,
            inertia,
            com: Some(c),
            friction: p[2].max(0.0),
            coulomb: p[3].max(0.0),
            ..model[a]
        };
        beyond += mass;
    }
    Ok(links)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SVector;
    use shared::model::Finger;

    /// A finger of 1 to 4 links with friction, off the presets' numbers.
    fn fingers() -> Vec<Finger> {
        let mut out = vec![Finger::thumb(), Finger::index()];
        let mut four = Finger::index().links().to_vec();
        four.push(Link::new(0.02, 0.01, 4e-7));
        for (i, l) in four.iter_mut().enumerate() {
            l.friction = 1e-4 * (i + 1) as f64;
            l.coulomb = 2e-4 * (i + 1) as f64;
            l.com = Some(l.length * (0.3 + 0.1 * i as f64));
        }
        out.push(Finger::new(four).unwrap());
        out.push(Finger::new(vec![Link::new(0.05, 0.04, 8e-6)]).unwrap());
        out
    }

    /// τ from the model's own M, C, G (an independent implementation) plus the frictions.
    fn model_torque<const J: usize>(f: &Finger, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<f64> {
        let d = f.dynamics::<J>();
        let (q, qd, qdd) = (
            SVector::<f64, J>::from_column_slice(q),
            SVector::<f64, J>::from_column_slice(qd),
            SVector::<f64, J>::from_column_slice(qdd),
        );
        let (m, c, g) = d.terms(&q, &qd);
        let mut t = m * qdd + c * qd + g;
        for k in 0..J {
            t[k] += d.coulomb[k] * (qd[k] / COULOMB_SMOOTHING).tanh();
        }
        t.iter().copied().collect()
    }

    #[test]
    fn the_base_regressor_times_the_base_parameters_is_the_models_inverse_dynamics() {
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0
        };
        for f in fingers() {
            let n = f.joints();
            let lengths: Vec<f64> = f.links().iter().map(|l| l.length).collect();
            let base = base_of(f.links());
            for _ in 0..50 {
                let q: Vec<f64> = (0..n).map(|_| next()).collect();
                let qd: Vec<f64> = (0..n).map(|_| next()).collect();
                let qdd: Vec<f64> = (0..n).map(|_| 10.0 * next()).collect();
                let cols = columns(&lengths, &q, &qd, &qdd);
                let want = match n {
                    1 => model_torque::<1>(&f, &q, &qd, &qdd),
                    2 => model_torque::<2>(&f, &q, &qd, &qdd),
                    3 => model_torque::<3>(&f, &q, &qd, &qdd),
                    _ => model_torque::<4>(&f, &q, &qd, &qdd),
                };
                for i in 0..n {
                    let got: f64 = cols.iter().zip(&base).map(|(c, p)| c[i] * p).sum();
                    let scale = want.iter().map(|v| v.abs()).fold(1e-6, f64::max);
                    assert!(
                        (got - want[i]).abs() <= 1e-10 * scale,
                        "{n} links, joint {i}: {got} vs {}",
                        want[i]
                    );
                }
            }
        }
    }

    #[test]
    fn the_momentum_form_is_the_models_momentum_and_beta() {
        for f in fingers() {
            let n = f.joints();
            // The four-link finger, with viscous and Coulomb friction on every joint.
            if n != 4 {
                continue;
            }
            let d = f.dynamics::<4>();
            let lengths: Vec<f64> = f.links().iter().map(|l| l.length).collect();
            let base = base_of(f.links());
            let (q, qd) = ([0.3, -0.7, 1.1, 0.2], [0.9, -1.3, 0.4, -2.0]);
            let (ps, bs) = momentum_columns(&lengths, &q, &qd);
            let (qv, qdv) = (SVector::<f64, 4>::from(q), SVector::<f64, 4>::from(qd));
            let (m, c, g) = (d.mass_matrix(&qv), d.coriolis(&qv, &qdv), d.gravity(&qv));
            let p = m * qdv;
            let mut beta = c.transpose() * qdv - g;
            for k in 0..4 {
                beta[k] -=
                    d.friction[k] * qd[k] + d.coulomb[k] * (qd[k] / COULOMB_SMOOTHING).tanh();
            }
            for i in 0..4 {
                let gp: f64 = ps.iter().zip(&base).map(|(c, v)| c[i] * v).sum();
                let gb: f64 = bs.iter().zip(&base).map(|(c, v)| c[i] * v).sum();
                assert!((gp - p[i]).abs() <= 1e-12 * p.abs().max(), "{gp} {}", p[i]);
                assert!(
                    (gb - beta[i]).abs() <= 1e-10 * beta.abs().max(),
                    "{gb} {}",
                    beta[i]
                );
            }
        }
    }

    #[test]
    fn base_parameters_give_back_the_links_they_came_from() {
        for f in fingers() {
            let back = links_from_base(f.links(), &base_of(f.links())).unwrap();
            for (a, b) in back.iter().zip(f.links()) {
                assert!((a.mass - b.mass).abs() <= 1e-12 * b.mass);
                assert!((a.inertia - b.inertia).abs() <= 1e-9 * b.inertia);
                assert_eq!(
                    (a.friction, a.coulomb, a.length),
                    (b.friction, b.coulomb, b.length)
                );
            }
        }
    }
}
