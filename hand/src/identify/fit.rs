//! The least-squares fit of the base parameters on a recorded run, in the momentum form: over
//! each window of [`WINDOW`] consecutive periods [t_s, t_e],
//!
//! ```text
//! p(t_e) − p(t_s) − ∫ β dt = Σ τ_k Δt_k        (p = M q̇, β = Cᵀ q̇ − G − b q̇ − c tanh(q̇/ε))
//! ```
//!
//! with τ_k the torques held over each period (the zero-order hold of the loop, exact) and ∫ β
//! by the trapezoid rule on the samples. Both sides are linear in the base parameters and no
//! acceleration is differentiated from the rates (the non-causal filter this replaces: the
//! window's integral is one). The fit is by SVD of the column-scaled regressor, with its
//! condition number and each estimate's standard error.

use std::cmp::Ordering;

use nalgebra::{DMatrix, DVector};

use super::regressor::{self, NAMES, PER_LINK};

/// Periods per window (non-overlapping windows, so that their errors are independent).
pub const WINDOW: usize = 20;
/// The largest condition number of the column-scaled regressor a fit is trusted with.
pub const MAX_CONDITION: f64 = 1e4;
/// A parameter is determined when its standard error is at most this share of its scale (the
/// model's value for first moments and inertias; for the frictions, the coefficient whose
/// torque would be a hundredth of the run's).
pub const MAX_RELATIVE_ERROR: f64 = 0.1;

/// One finger's recorded samples in period order.
#[derive(Debug, Clone, Default)]
pub struct Samples {
    pub k: Vec<u64>,
    pub t: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    pub qd: Vec<Vec<f64>>,
    /// The torques sent at each sample (held until the next).
    pub tau: Vec<Vec<f64>>,
}

/// The regressor (n rows per window, one column per base parameter) and the torque impulses
/// beside it, over every window of consecutive periods.
pub fn stack(lengths: &[f64], s: &Samples) -> (DMatrix<f64>, DVector<f64>) {
    let n = lengths.len();
    let p = PER_LINK * n;
    let forms: Vec<_> = (0..s.t.len())
        .map(|i| regressor::momentum_columns(lengths, &s.q[i], &s.qd[i]))
        .collect();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut b: Vec<f64> = Vec::new();
    let mut start = 0;
    while start + WINDOW < s.t.len() {
        let end = start + WINDOW;
        if s.k[end] - s.k[start] != WINDOW as u64 {
            start += 1;
            continue;
        }
        for i in 0..n {
            let mut row = vec![0.0; p];
            for (c, r) in row.iter_mut().enumerate() {
                let integral: f64 = (start..end)
                    .map(|k| {
                        let dt = s.t[k + 1] - s.t[k];
                        if c % PER_LINK == 3 && c / PER_LINK == i {
                            -coulomb_integral(s.qd[k][i], s.qd[k + 1][i], dt)
                        } else {
                            0.5 * (forms[k].1[c][i] + forms[k + 1].1[c][i]) * dt
                        }
                    })
                    .sum();
                *r = forms[end].0[c][i] - forms[start].0[c][i] - integral;
            }
            rows.push(row);
            b.push(
                (start..end)
                    .map(|k| s.tau[k][i] * (s.t[k + 1] - s.t[k]))
                    .sum(),
            );
        }
        start = end;
    }
    let y = DMatrix::from_fn(rows.len(), p, |r, c| rows[r][c]);
    (y, DVector::from_vec(b))
}

/// ln cosh x without overflow.
fn ln_cosh(x: f64) -> f64 {
    let a = x.abs();
    a - std::f64::consts::LN_2 + (-2.0 * a).exp().ln_1p()
}

/// ∫ tanh(v(t)/ε) dt over a period `dt` in which the rate goes linearly from `v0` to `v1`
/// (exact: the trapezoid rule is not, where the rate crosses zero within ε in one period).
fn coulomb_integral(v0: f64, v1: f64, dt: f64) -> f64 {
    let eps = shared::model::COULOMB_SMOOTHING;
    let dv = v1 - v0;
    if dv.abs() <= 1e-9 * eps {
        return (v0 / eps).tanh() * dt;
    }
    dt * eps / dv * (ln_cosh(v1 / eps) - ln_cosh(v0 / eps))
}

/// The fitted base parameters.
#[derive(Debug, Clone)]
pub struct Fit {
    pub estimate: Vec<f64>,
    pub standard_error: Vec<f64>,
    /// Of the column-scaled regressor.
    pub condition: f64,
    /// RMS of the torque residual and of the torques (N m).
    pub residual_rms: f64,
    pub torque_rms: f64,
    /// Rows of the regressor (samples × joints).
    pub equations: usize,
}

/// Why a run does not determine the parameters: the ones it leaves open, by index.
#[derive(Debug, Clone)]
pub struct Undetermined {
    pub parameters: Vec<usize>,
    pub condition: f64,
}

/// "link 2 inertia" for parameter `i`.
pub fn name(i: usize) -> String {
    format!("link {} {}", i / PER_LINK + 1, NAMES[i % PER_LINK])
}

fn rms(v: &DVector<f64>) -> f64 {
    (v.norm_squared() / v.len().max(1) as f64).sqrt()
}

/// The SVD least squares of `y` φ = `b` after scaling each column to unit norm: the estimates,
/// their standard errors, the condition number and the weakest direction (scaled). `None` when
/// the system has no more equations than unknowns.
#[allow(clippy::type_complexity)]
fn solve(y: &DMatrix<f64>, b: &DVector<f64>) -> Option<(Vec<f64>, Vec<f64>, f64, Vec<f64>)> {
    let p = y.ncols();
    if y.nrows() <= p {
        return None;
    }
    let norms: Vec<f64> = (0..p).map(|c| y.column(c).norm()).collect();
    let mut ys = y.clone();
    for (c, n) in norms.iter().enumerate() {
        ys.column_mut(c).scale_mut(1.0 / n);
    }
    let svd = ys.clone().svd(true, true);
    let (u, vt) = (svd.u.as_ref()?, svd.v_t.as_ref()?);
    let s = &svd.singular_values;
    let (smax, smin) = (s.max(), s.min());
    let condition = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    // φ_scaled = V Σ⁻¹ Uᵀ b; cov(φ_scaled) = σ² V Σ⁻² Vᵀ.
    let utb = u.transpose() * b;
    let mut phi = DVector::<f64>::zeros(p);
    for i in 0..p {
        phi += vt.row(i).transpose() * (utb[i] / s[i]);
    }
    let sigma2 = (b - &ys * &phi).norm_squared() / (y.nrows() - p) as f64;
    let se = (0..p)
        .map(|c| {
            ((0..p).map(|i| (vt[(i, c)] / s[i]).powi(2)).sum::<f64>() * sigma2).sqrt() / norms[c]
        })
        .collect();
    let estimate = (0..p).map(|c| phi[c] / norms[c]).collect();
    // The weakest direction: the right singular vector of the smallest singular value.
    let weakest = (0..p).fold(0, |w, i| if s[i] < s[w] { i } else { w });
    let direction = vt.row(weakest).iter().copied().collect();
    Some((estimate, se, condition, direction))
}

/// Least squares of `y` φ = `b`; `scale` is each parameter's scale for the determination
/// check ([`MAX_RELATIVE_ERROR`]). A run that leaves parameters open names them all: the
/// columns the run never excites, those whose standard error exceeds the check, and, when the
/// condition number is too large, the weakest direction's largest components.
pub fn fit(y: &DMatrix<f64>, b: &DVector<f64>, scale: &[f64]) -> Result<Fit, Undetermined> {
    let p = y.ncols();
    let norms: Vec<f64> = (0..p).map(|c| y.column(c).norm()).collect();
    let largest = norms.iter().copied().fold(0.0, f64::max);
    let (mut open, kept): (Vec<usize>, Vec<usize>) =
        (0..p).partition(|&c| norms[c].partial_cmp(&(1e-9 * largest)) != Some(Ordering::Greater));
    let sub = DMatrix::from_fn(y.nrows(), kept.len(), |r, c| y[(r, kept[c])]);
    let Some((est, se, condition, weakest)) = solve(&sub, b) else {
        return Err(Undetermined {
            parameters: (0..p).collect(),
            condition: f64::INFINITY,
        });
    };
    for (i, &c) in kept.iter().enumerate() {
        // A NaN standard error is open too.
        let bound = MAX_RELATIVE_ERROR * scale[c];
        if se[i]
            .partial_cmp(&bound)
            .is_none_or(|o| o == Ordering::Greater)
        {
            open.push(c);
        }
    }
    if condition > MAX_CONDITION {
        let top = weakest.iter().map(|v| v.abs()).fold(0.0, f64::max);
        open.extend(
            (0..kept.len())
                .filter(|&i| weakest[i].abs() >= 0.3 * top)
                .map(|i| kept[i]),
        );
    }
    open.sort_unstable();
    open.dedup();
    if !open.is_empty() {
        return Err(Undetermined {
            parameters: open,
            condition,
        });
    }
    Ok(Fit {
        residual_rms: prediction_rms(y, b, &est),
        estimate: est,
        standard_error: se,
        condition,
        torque_rms: rms(b),
        equations: y.nrows(),
    })
}

/// Each parameter's scale: the model's base value for first moments and inertias, and for
/// each friction the coefficient whose torque over the run would be a hundredth of the torques'
/// RMS.
pub fn scales(model_base: &[f64], y: &DMatrix<f64>, b: &DVector<f64>) -> Vec<f64> {
    let tau = rms(b);
    (0..y.ncols())
        .map(|c| match c % PER_LINK {
            0 | 1 => model_base[c].abs(),
            _ => {
                let col = rms(&y.column(c).into_owned());
                if col > 0.0 {
                    0.01 * tau / col
                } else {
                    f64::INFINITY
                }
            }
        })
        .collect()
}

/// RMS of `b` − `y` φ (N m): how well parameters φ predict a run's torques.
pub fn prediction_rms(y: &DMatrix<f64>, b: &DVector<f64>, phi: &[f64]) -> f64 {
    rms(&(b - y * DVector::from_column_slice(phi)))
}

/// RMS of the torques (N m).
pub fn torque_rms(b: &DVector<f64>) -> f64 {
    rms(b)
}
