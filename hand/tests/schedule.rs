//! The `predicted` schedule against `measured` on the thesis' four cases and a grasp finger:
//! the gains computed ahead answer every period after the first, and the run tracks as the
//! measured one does (the law on the measured state makes the difference second order in the
//! prediction error, which the exact model keeps at rounding level).

use hand::inprocess::{run_in_process, Row};
use shared::config::{self, Config, Schedule};
use shared::msg::CommandFlags;

fn load(name: &str) -> Config {
    config::load(format!("{}/../configs/{name}.toml", env!("CARGO_MANIFEST_DIR")).as_ref()).unwrap()
}

fn rows(cfg: &Config, schedule: Schedule) -> Vec<Row> {
    let mut cfg = cfg.clone();
    cfg.prediction.schedule = schedule;
    run_in_process(&cfg, |_, _| {}).unwrap()
}

/// `tau_tol` (N m) bounds the torque difference (rounding level for a reference given by a
/// formula; a recorded one is also interpolated differently when the window moves on).
fn compare(name: &str, cfg: &Config, tau_tol: f64) {
    let measured = rows(cfg, Schedule::Measured);
    let predicted = rows(cfg, Schedule::Predicted);
    let n = cfg.joints();
    let ahead = predicted
        .iter()
        .filter(|r| r.flags.contains(CommandFlags::AHEAD))
        .count();
    assert_eq!(
        ahead,
        predicted.len() - 1,
        "{name}: every period after the first"
    );
    assert!(predicted[0].flags == CommandFlags::NONE);
    assert!(measured.iter().all(|r| r.flags == CommandFlags::NONE));
    let mut worst_tau = 0.0f64;
    let mut worst_q = 0.0f64;
    for (m, p) in measured.iter().zip(&predicted) {
        for j in 0..n {
            worst_tau = worst_tau.max((m.tau[j] - p.tau[j]).abs());
            worst_q = worst_q.max((m.q[j] - p.q[j]).abs());
        }
    }
    assert!(
        worst_tau <= tau_tol,
        "{name}: torques differ by {worst_tau:e} N m"
    );
    assert!(
        worst_q <= 1e3 * tau_tol,
        "{name}: angles differ by {worst_q:e} rad"
    );
    // The step on the critical path is the control law alone: no Riccati iterations there.
    assert!(predicted[1..].iter().all(|r| r.diagnostics.residual > 0.0));
}

#[test]
fn predicted_gains_track_as_the_measured_schedule_on_the_thesis_cases() {
    for name in [
        "thumb-sine-preview",
        "thumb-cubic-preview",
        "index-sine-preview",
        "index-cubic-preview",
    ] {
        compare(name, &load(name), 1e-9);
    }
}

#[test]
fn predicted_gains_track_a_grasp_finger_as_the_measured_schedule() {
    let path = format!("{}/../configs/hand-grasp.toml", env!("CARGO_MANIFEST_DIR"));
    let hand = config::load_hand(path.as_ref()).unwrap();
    let little = hand.finger("little").unwrap().clone();
    compare("hand-grasp little", &little, 1e-6);
}

#[test]
fn a_state_beyond_the_tolerance_is_solved_again_and_counted() {
    let mut cfg = load("thumb-sine-preview");
    cfg.prediction.schedule = Schedule::Predicted;
    // Links 10 % heavier than the controller's model: every prediction is off by more than a
    // tolerance of 1e-12 rad, so every period solves again, and tracks as the measured
    // schedule does.
    cfg.plant.mass = vec![1.1; cfg.joints()];
    cfg.prediction.angle_tolerance = 1e-12;
    let predicted = run_in_process(&cfg, |_, _| {}).unwrap();
    let again = predicted
        .iter()
        .filter(|r| r.flags.contains(CommandFlags::RECOMPUTED))
        .count();
    assert_eq!(again, predicted.len() - 1);
    assert!(predicted
        .iter()
        .all(|r| !r.flags.contains(CommandFlags::AHEAD)));
    let measured = rows(&cfg, Schedule::Measured);
    for (m, p) in measured.iter().zip(&predicted) {
        assert!((m.tau[0] - p.tau[0]).abs() <= 1e-9 * m.tau[0].abs().max(1e-3));
    }
}
