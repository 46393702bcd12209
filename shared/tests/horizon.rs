//! The closed-form finite-horizon P(t) and g(t) of every variant against a backward RK4
//! integration of the Riccati and vector differential equations, for frozen thesis models.

mod common;

use common::{index_at, rel, thumb_at, Frozen};
use nalgebra::{SMatrix, SVector};
use shared::linalg::care::care;
use shared::linalg::Spectrum;
use shared::reference::{RefPoint, Reference};
use shared::sdre::preview::{preview_integrals, state_point};
use shared::sdre::Horizon;

/// Backward integration in the horizon variable σ = tf − t:
/// dP/dσ = AᵀP + PA − PEP + Q, P(0) = F;  dg/dσ = (A − E Pg)ᵀ g + Q z(tf − σ), g(0) = F z_f,
/// where Pg is P itself (true vector equation) or Pss (the thesis' approximation).
/// Returns (P, g) at each requested σ (ascending).
fn brute_force<const N: usize>(
    fz: &Frozen<N>,
    pss_for_g: Option<&SMatrix<f64, N, N>>,
    zf: &SVector<f64, N>,
    z_of: &dyn Fn(f64) -> SVector<f64, N>,
    at: &[f64],
) -> Vec<(SMatrix<f64, N, N>, SVector<f64, N>)> {
    let qm = SMatrix::<f64, N, N>::from_diagonal(&fz.q);
    let fm = SMatrix::<f64, N, N>::from_diagonal(&fz.f);
    let rhs = |s: f64, p: &SMatrix<f64, N, N>, g: &SVector<f64, N>| {
        let dp = fz.a.transpose() * p + p * fz.a - p * fz.e * p + qm;
        let pg = pss_for_g.unwrap_or(p);
        let dg = (fz.a - fz.e * pg).transpose() * g + qm * z_of(s);
        (dp, dg)
    };
    let mut p = fm;
    let mut g = fm * zf;
    let mut s = 0.0;
    let mut out = Vec::new();
    for &target in at {
        while s < target - 1e-15 {
            let h0: f64 = if s < 0.5 {
                2e-6
            } else if s < 5.0 {
                2e-5
            } else {
                1e-4
            };
            let h = h0.min(target - s);
            let (k1p, k1g) = rhs(s, &p, &g);
            let (k2p, k2g) = rhs(s + h / 2.0, &(p + k1p * (h / 2.0)), &(g + k1g * (h / 2.0)));
            let (k3p, k3g) = rhs(s + h / 2.0, &(p + k2p * (h / 2.0)), &(g + k2g * (h / 2.0)));
            let (k4p, k4g) = rhs(s + h, &(p + k3p * h), &(g + k3g * h));
            p += (k1p + k2p * 2.0 + k3p * 2.0 + k4p) * (h / 6.0);
            g += (k1g + k2g * 2.0 + k3g * 2.0 + k4g) * (h / 6.0);
            s += h;
        }
        out.push((p, g));
    }
    out
}

const HORIZONS: [f64; 9] = [0.0, 1e-6, 0.001, 0.013, 0.1, 0.7, 2.0, 10.0, 50.0];

fn check_exact_and_thesis<const N: usize, const M: usize>(fz: &Frozen<N>, label: &str)
where
    SMatrix<f64, N, N>: Spectrum,
{
    let qm = SMatrix::<f64, N, N>::from_diagonal(&fz.q);
    let fm = SMatrix::<f64, N, N>::from_diagonal(&fz.f);
    let pss = care::<N, M>(&fz.a, &fz.e, &qm, None).unwrap().p;
    let acl = fz.a - fz.e * pss;
    let z = SVector::<f64, N>::from_fn(|i, _| if i % 2 == 0 { 0.8 } else { -0.3 });
    let zf = SVector::<f64, N>::from_fn(|i, _| if i % 2 == 0 { -0.5 } else { 0.2 });
    let qz = qm * z;
    let fzf = fm * zf;
    let exact = brute_force(fz, None, &zf, &|_| z, &HORIZONS);
    let thesis = brute_force(fz, Some(&pss), &zf, &|_| z, &HORIZONS);
    for (i, &tau) in HORIZONS.iter().enumerate() {
        let hz = Horizon::new(&acl, &fz.e, &pss, &fm, tau).unwrap();
        let (p_rk, g_rk) = &exact[i];
        let ep = rel(&hz.p, p_rk);
        assert!(ep <= 1e-8, "{label} τ={tau}: P relative error {ep:.2e}");
        let g = hz.g_exact(&qz, &fzf).unwrap();
        let eg = rel(&g, g_rk);
        assert!(
            eg <= 1e-8,
            "{label} τ={tau}: exact g relative error {eg:.2e}"
        );
        let gt = hz.g_thesis(&qz, &fzf).unwrap();
        let et = rel(&gt, &thesis[i].1);
        assert!(
            et <= 1e-8,
            "{label} τ={tau}: thesis g relative error {et:.2e}"
        );
    }
    // The infinite-horizon pair is the limit of both.
    let hz = Horizon::new(&acl, &fz.e, &pss, &fm, 50.0).unwrap();
    assert!(rel(&hz.p, &pss) < 1e-12);
    let gss = hz.g_steady(&qz).unwrap();
    assert!(
        rel(&gss, &exact[HORIZONS.len() - 1].1) < 1e-8,
        "{label}: gss"
    );
    // Long horizons: nothing overflows, P → Pss.
    for tau in [100.0, 1e3, 1e4] {
        let hz = Horizon::new(&acl, &fz.e, &pss, &fm, tau).unwrap();
        assert!(hz.p.iter().all(|v| v.is_finite()));
        assert!(rel(&hz.p, &pss) < 1e-12, "{label} τ={tau}");
        let g = hz.g_exact(&qz, &fzf).unwrap();
        assert!(g.iter().all(|v| v.is_finite()) && rel(&g, &gss) < 1e-10);
        let (a, b) = preview_integrals(&hz, &fz.q, &[RefPoint::default(); 4], 0.02).unwrap();
        assert!(a.iter().chain(b.iter()).all(|v| v.is_finite()));
    }
    // F = Pss: P(t) = Pss at every horizon.
    for &tau in &HORIZONS {
        let hz = Horizon::new(&acl, &fz.e, &pss, &pss, tau).unwrap();
        assert!(rel(&hz.p, &pss) < 1e-14, "{label} F = Pss, τ={tau}");
    }
}

#[test]
fn thumb_exact_and_thesis_match_brute_force() {
    check_exact_and_thesis::<4, 8>(&thumb_at([0.0, 0.0], [0.0, 0.0]), "thumb at rest");
    check_exact_and_thesis::<4, 8>(&thumb_at([0.8, -0.4], [1.0, -0.7]), "thumb moving");
}

#[test]
fn index_exact_and_thesis_match_brute_force() {
    check_exact_and_thesis::<6, 12>(
        &index_at([0.5, 0.3, -0.2], [0.9, -0.4, 0.6]),
        "index moving",
    );
}

/// The `preview` g: windows shorter and longer than the horizon, partial segments, the held tail.
fn check_preview<const N: usize, const M: usize>(fz: &Frozen<N>, label: &str)
where
    SMatrix<f64, N, N>: Spectrum,
{
    let qm = SMatrix::<f64, N, N>::from_diagonal(&fz.q);
    let fm = SMatrix::<f64, N, N>::from_diagonal(&fz.f);
    let pss = care::<N, M>(&fz.a, &fz.e, &qm, None).unwrap().p;
    let acl = fz.a - fz.e * pss;
    let joints = N / 2;
    let reference = Reference::thesis_sine();
    let (points, spacing) = (64usize, 0.02);
    let t0 = 3.3;
    let mut window = vec![RefPoint::default(); points];
    reference.sample(t0, spacing, joints, &mut window);
    let window_end = (points - 1) as f64 * spacing;
    let (z_last, _) = state_point::<N>(&window[points - 1]);
    for &tau in &[0.0, 0.013, 0.3, 0.75, 1.26, 2.0, 10.0] {
        let tf = t0 + tau;
        let (zf, _) = state_point::<N>(&reference.at(tf, joints));
        // The reference the preview variant assumes: the true sine inside the window, held after.
        let z_of = |s: f64| {
            let offset = tau - s; // time after t0
            if offset > window_end {
                z_last
            } else {
                state_point::<N>(&reference.at(t0 + offset, joints)).0
            }
        };
        let bf = brute_force(fz, None, &zf, &z_of, &[tau]);
        let hz = Horizon::new(&acl, &fz.e, &pss, &fm, tau).unwrap();
        let (a, b) = preview_integrals(&hz, &fz.q, &window, spacing).unwrap();
        let g = hz.g_from(&(fm * zf), &a, &b);
        let err = rel(&g, &bf[0].1);
        assert!(
            err <= 1e-8,
            "{label} τ={tau}: preview g relative error {err:.2e}"
        );
    }
}

#[test]
fn preview_matches_brute_force() {
    check_preview::<4, 8>(&thumb_at([0.3, 0.1], [0.5, 0.2]), "thumb");
    check_preview::<6, 12>(&index_at([0.3, 0.1, 0.2], [0.5, 0.2, -0.1]), "index");
}
