//! Closed-loop tracking of the thesis' four cases with the `preview` variant, and a sanity run
//! of every variant.

use hand::inprocess::run_in_process;
use hand::summary::{summarise, RunLabel, Summary};
use shared::config::{self, Config};
use shared::sdre::Variant;

fn load(name: &str) -> Config {
    config::load(format!("{}/../configs/{name}.toml", env!("CARGO_MANIFEST_DIR")).as_ref()).unwrap()
}

fn run(cfg: &Config) -> Summary {
    let rows = run_in_process(cfg, |_, _| {}).unwrap();
    let label = RunLabel {
        name: &cfg.name,
        finger: &cfg.finger_name,
        reference: &cfg.reference_name,
        variant: cfg.variant.name(),
    };
    summarise(&label, &rows, cfg.joints())
}

#[test]
fn preview_configurations_track_within_bounds() {
    for (name, bound) in [
        ("thumb-sine-preview", 0.5),
        ("thumb-cubic-preview", 0.5),
        ("index-sine-preview", 1.0),
        ("index-cubic-preview", 1.0),
    ] {
        let cfg = load(name);
        assert_eq!(cfg.variant, Variant::Preview);
        let s = run(&cfg);
        for j in &s.joints {
            assert!(
                j.max_error_deg <= bound,
                "{name} joint {}: max error {:.4}° over [1 s, 10 s] exceeds {bound}°",
                j.joint,
                j.max_error_deg
            );
        }
        // The window covers five time constants of the slowest closed-loop pole seen.
        let window = (cfg.preview_points - 1) as f64 * cfg.preview_spacing;
        assert!(
            window >= 5.0 / -s.max_closed_loop_real_part,
            "{name}: window {window} s shorter than five time constants ({} s)",
            5.0 / -s.max_closed_loop_real_part
        );
        assert!(s.max_riccati_residual <= 1e-10);
    }
}

#[test]
fn every_variant_runs_the_thumb_and_the_preview_beats_the_thesis() {
    let mut cfg = load("thumb-sine");
    let mut max_err = std::collections::HashMap::new();
    for v in Variant::ALL {
        cfg.variant = v;
        let s = run(&cfg);
        assert_eq!(s.periods, 10_001);
        let worst = s.joints.iter().map(|j| j.max_error_deg).fold(0.0, f64::max);
        assert!(worst.is_finite());
        max_err.insert(v.name(), worst);
    }
    // The regulator ignores the reference; everything that tracks does better than it.
    assert!(max_err["preview"] < max_err["thesis"]);
    assert!(max_err["exact"] < max_err["regulator"]);
    assert!(max_err["infinite"] < max_err["regulator"]);
}

/// The worst joint's max error (°) over t ≥ 1 s of a thesis case under `variant`.
fn worst(name: &str, variant: Variant) -> f64 {
    let mut cfg = load(name);
    cfg.variant = variant;
    let s = run(&cfg);
    s.joints.iter().map(|j| j.max_error_deg).fold(0.0, f64::max)
}

#[test]
fn the_baselines_track_the_thesis_cases_within_their_bounds() {
    // Measured (°): computed-torque 0.0016 / 0.0088 / 0.0127 / 0.0096, lqr 0.28 / 0.063 /
    // 1.12 / 0.25 (thumb sine, thumb cubic, index sine, index cubic).
    for (name, ct, lqr) in [
        ("thumb-sine-preview", 0.02, 0.5),
        ("thumb-cubic-preview", 0.02, 0.2),
        ("index-sine-preview", 0.02, 2.0),
        ("index-cubic-preview", 0.02, 0.5),
    ] {
        let e = worst(name, Variant::ComputedTorque);
        assert!(e <= ct, "{name}: computed-torque {e:.4}° > {ct}°");
        let e = worst(name, Variant::Lqr);
        assert!(e <= lqr, "{name}: lqr {e:.4}° > {lqr}°");
        // Along the reference: 0.0194 / 0.0147 / 0.0321 / 0.0246° measured.
        let e = worst(name, Variant::Feedforward);
        assert!(e <= 0.05, "{name}: feedforward {e:.4}° > 0.05°");
    }
}

#[test]
fn computed_torque_with_the_exact_model_tracks_a_reachable_reference_to_a_hundredth_degree() {
    // The cubic starts at rest where the finger is: reachable from x(0), and the plant is the
    // controller's model, so only the torque held over each period separates them.
    let e = worst("thumb-cubic-preview", Variant::ComputedTorque);
    assert!(e <= 0.01, "computed-torque {e:.4}°");
    // A perturbed plant is another matter: the same gains, 20 % heavier links, without the
    // disturbance observer (tests/disturbance.rs: with it).
    let mut cfg = load("thumb-cubic-preview");
    cfg.variant = Variant::ComputedTorque;
    cfg.rejection.chosen = Some(config::Disturbance::None);
    cfg.plant.mass = vec![1.2; 2];
    let s = run(&cfg);
    let perturbed = s.joints.iter().map(|j| j.max_error_deg).fold(0.0, f64::max);
    assert!(
        perturbed > 2.0 * e,
        "{perturbed}° with heavier links vs {e}°"
    );
}

/// Per joint: max error (°) over t ≥ 1 s and peak torque (N m).
fn joints(cfg: &Config, variant: Variant) -> Vec<(f64, f64)> {
    let mut c = cfg.clone();
    c.variant = variant;
    let s = run(&c);
    s.joints
        .iter()
        .map(|j| (j.max_error_deg, j.peak_torque_nm))
        .collect()
}

#[test]
fn computed_torque_holds_a_tenth_of_a_degree_within_preview_torques_on_every_case() {
    let grasp = config::load_hand(
        format!("{}/../configs/hand-grasp.toml", env!("CARGO_MANIFEST_DIR")).as_ref(),
    )
    .unwrap();
    let mut cases: Vec<Config> = [
        "thumb-sine-preview",
        "thumb-cubic-preview",
        "index-sine-preview",
        "index-cubic-preview",
    ]
    .iter()
    .map(|n| load(n))
    .collect();
    cases.extend(grasp.fingers);
    for cfg in &cases {
        let preview = joints(cfg, Variant::Preview);
        let ct = joints(cfg, Variant::ComputedTorque);
        for (j, ((e, tau), (_, tau_preview))) in ct.iter().zip(&preview).enumerate() {
            let case = format!("{} {} joint {}", cfg.name, cfg.finger_name, j + 1);
            assert!(*e <= 0.1, "{case}: max error {e:.4}°");
            assert!(
                *tau <= 1.2 * tau_preview,
                "{case}: peak torque {tau:.5} N m > 1.2 × preview's {tau_preview:.5}"
            );
        }
    }
}

#[test]
fn lockstep_repeats_bit_for_bit() {
    let cfg = load("index-cubic-preview");
    let a = run_in_process(&cfg, |_, _| {}).unwrap();
    let b = run_in_process(&cfg, |_, _| {}).unwrap();
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.t, x.q, x.qd, x.tau), (y.t, y.q, y.qd, y.tau));
    }
}
