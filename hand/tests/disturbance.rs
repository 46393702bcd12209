//! Disturbance rejection (`controller.disturbance = "observer"`, the default of every tracking
//! variant): the robustness set within 1° for thumb and index, the nominal case as without it,
//! the grasp on heavier, frictional fingers, no windup at the torque limit, no kick at the
//! start, and `thesis` untouched bit for bit. In-process (the same Controller as the process).

use hand::compare::{perturbed, PERTURBATIONS};
use hand::inprocess::{run_in_process, Chain, Row};
use shared::config::{self, Config, Disturbance};
use shared::sdre::Variant;

fn load(name: &str) -> Config {
    config::load(format!("{}/../configs/{name}.toml", env!("CARGO_MANIFEST_DIR")).as_ref()).unwrap()
}

fn with(cfg: &Config, d: Disturbance) -> Config {
    let mut c = cfg.clone();
    c.rejection.chosen = Some(d);
    c
}

fn on_plant(cfg: &Config, keys: &str) -> Config {
    perturbed(cfg, keys).unwrap_or_else(|_| panic!("perturbation `{keys}`"))
}

/// Per joint over t ≥ 1 s: max |q − z| (°); and the peak |τ| over the whole run (N m).
fn figures(cfg: &Config, rows: &[Row]) -> (Vec<f64>, Vec<f64>) {
    let n = cfg.joints();
    let mut err = vec![0.0f64; n];
    let mut peak = vec![0.0f64; n];
    for r in rows {
        for j in 0..n {
            if r.t >= 1.0 {
                err[j] = err[j].max((r.q[j] - r.z[j]).abs().to_degrees());
            }
            peak[j] = peak[j].max(r.tau[j].abs());
        }
    }
    (err, peak)
}

fn worst(cfg: &Config) -> f64 {
    let rows = run_in_process(cfg, |_, _| {}).unwrap();
    figures(cfg, &rows).0.into_iter().fold(0.0, f64::max)
}

#[test]
fn the_observer_is_the_default_of_the_tracking_variants_and_never_the_thesis() {
    let cfg = load("thumb-sine-preview");
    for v in Variant::ALL {
        let want = match v {
            Variant::Preview
            | Variant::Infinite
            | Variant::ComputedTorque
            | Variant::Feedforward
            | Variant::Lqr => Disturbance::Observer,
            _ => Disturbance::None,
        };
        assert_eq!(cfg.rejection.disturbance(v), want, "{}", v.name());
    }
    // Chosen in code (not through a file, which is refused), the thesis still runs without.
    let forced = with(&cfg, Disturbance::Observer);
    assert_eq!(
        forced.rejection.disturbance(Variant::Thesis),
        Disturbance::None
    );
}

#[test]
fn every_wrong_plant_of_the_robustness_set_is_tracked_within_a_degree() {
    for name in ["thumb-sine-preview", "index-sine-preview"] {
        let cfg = load(name);
        let mut report = String::new();
        for (plant, keys) in PERTURBATIONS {
            let observed = worst(&on_plant(&cfg, keys));
            let bare = worst(&on_plant(&with(&cfg, Disturbance::None), keys));
            report += &format!("{plant}: {observed:.4}° (without: {bare:.4}°); ");
            assert!(observed <= 1.0, "{name} on `{plant}`: {report}");
        }
        eprintln!("{name}: {report}");
    }
}

#[test]
fn on_the_model_itself_the_observer_changes_neither_error_nor_peak_torque() {
    for name in ["thumb-sine-preview", "index-sine-preview"] {
        let cfg = load(name);
        let (e1, t1) = figures(&cfg, &run_in_process(&cfg, |_, _| {}).unwrap());
        let bare = with(&cfg, Disturbance::None);
        let (e0, t0) = figures(&bare, &run_in_process(&bare, |_, _| {}).unwrap());
        for j in 0..cfg.joints() {
            assert!(
                (e1[j] - e0[j]).abs() <= 1e-4,
                "{name} joint {}: {}° vs {}°",
                j + 1,
                e1[j],
                e0[j]
            );
            assert!(
                t1[j] <= 1.2 * t0[j],
                "{name} joint {}: {} N m",
                j + 1,
                t1[j]
            );
        }
    }
}

#[test]
fn the_grasp_on_heavier_frictional_fingers_stays_within_a_degree() {
    let grasp = config::load_hand(
        format!("{}/../configs/hand-grasp.toml", env!("CARGO_MANIFEST_DIR")).as_ref(),
    )
    .unwrap();
    for f in &grasp.fingers {
        let cfg = on_plant(f, "mass_scale = 1.2\ncoulomb_friction = 0.001");
        let (observed, bare) = (worst(&cfg), worst(&with(&cfg, Disturbance::None)));
        assert!(
            observed <= 1.0,
            "{}: {observed:.4}° (without: {bare:.4}°)",
            cfg.finger_name
        );
    }
}

#[test]
fn the_thesis_runs_bit_for_bit_as_without_an_observer() {
    let cfg = load("thumb-sine");
    assert_eq!(cfg.variant, Variant::Thesis);
    // Every row's state and torques (the diagnostics hold the step's wall time).
    let rows = |c: &Config| -> Vec<_> {
        run_in_process(c, |_, _| {})
            .unwrap()
            .iter()
            .map(|r| (r.k, r.t, r.q, r.qd, r.tau, r.flags))
            .collect()
    };
    let a = rows(&cfg);
    assert!(a == rows(&with(&cfg, Disturbance::Observer)));
    assert!(a == rows(&with(&cfg, Disturbance::None)));
}

/// The largest |estimate| per joint and the worst error over t ≥ 1 s of `cfg`.
fn estimates(cfg: &Config) -> (Vec<f64>, f64) {
    let mut chain = Chain::new(cfg);
    let mut rows = Vec::new();
    let mut largest = vec![0.0f64; cfg.joints()];
    while chain.remaining() > 0 {
        rows.push(chain.step().unwrap());
        for (l, e) in largest.iter_mut().zip(chain.estimate()) {
            *l = l.max(e.abs());
        }
    }
    let err = figures(cfg, &rows).0.into_iter().fold(0.0, f64::max);
    (largest, err)
}

#[test]
fn a_torque_limit_the_controller_knows_winds_nothing_up() {
    // The thumb's sine needs 0.030 N m at its peak; the actuator gives 0.02.
    let cfg = on_plant(
        &load("thumb-sine-preview"),
        "mass_scale = 1.2\ntorque_limit = 0.02",
    );
    let (free, _) = estimates(&on_plant(&load("thumb-sine-preview"), "mass_scale = 1.2"));
    let mut known = cfg.clone();
    known.rejection.torque_limit = Some(0.02);
    let (bounded, _) = estimates(&known);
    // Fed the saturated torques, the estimate stays what the heavier links explain.
    for j in 0..2 {
        assert!(
            bounded[j] <= 1.5 * free[j],
            "joint {}: {} N m vs {} N m unsaturated",
            j + 1,
            bounded[j],
            free[j]
        );
    }
    // Fed torques the actuator never gave, it winds up (what the limit is for).
    let (unaware, _) = estimates(&cfg);
    assert!(
        unaware.iter().zip(&free).any(|(u, f)| *u > 2.0 * f),
        "{unaware:?} vs {free:?}"
    );
}

#[test]
fn the_start_has_no_kick() {
    // The estimate starts at zero: the first torques are those without the observer, and on
    // every wrong plant the first 0.1 s stays within 1.2 × the peak torque without it (on
    // `all`, the heavier finger is accelerated to the reference's rate sooner: 0.0367 N m
    // against 0.0339 N m without the observer, measured).
    for name in ["thumb-sine-preview", "index-sine-preview"] {
        let nominal = load(name);
        for (plant, keys) in PERTURBATIONS {
            let cfg = on_plant(&nominal, keys);
            let bare = with(&cfg, Disturbance::None);
            let bare_rows = run_in_process(&bare, |_, _| {}).unwrap();
            let (_, peak) = figures(&bare, &bare_rows);
            let rows = run_in_process(&cfg, |_, _| {}).unwrap();
            assert_eq!(rows[0].tau, bare_rows[0].tau, "{name} on `{plant}`");
            for (j, peak) in peak.iter().enumerate() {
                let start = rows[..100].iter().map(|r| r.tau[j].abs());
                let start = start.fold(0.0, f64::max);
                assert!(
                    start <= 1.2 * peak,
                    "{name} on `{plant}` joint {}: {start} N m in the first 0.1 s, {peak} without",
                    j + 1,
                );
            }
        }
    }
}
