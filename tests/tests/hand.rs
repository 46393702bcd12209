//! The whole hand through the real binaries (docs/architecture.md §1.2): one reference-gen, one
//! controller per finger, one plant-sim, in lockstep; every finger's trajectory equals its own
//! single-finger in-process run bit for bit, and the recorded grasp is tracked.

use std::process::Command;

use hand_tests::{bin, root, scratch, summary};

/// Stall torque of the Futaba S3114 micro servo the servo table defaults to: 1.5 kg·cm at
/// 4.8 V (its data sheet), in N m; what a finger joint of this hand can be given.
const SERVO_STALL_TORQUE: f64 = 1.5 * 9.81 / 100.0;

fn hand(args: &[&str]) -> std::process::Output {
    hand_tests::hand_output(args)
}

#[test]
fn the_hand_in_lockstep_equals_each_finger_alone_and_tracks_the_grasp() {
    let dir = scratch("hand");
    let prefix = format!("t-hand-{}", std::process::id());
    let cfg = "configs/hand-grasp.toml";
    let out = dir.join("hand");
    let o = hand(&[
        "sim",
        "--config",
        cfg,
        "--prefix",
        &prefix,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let total = summary(&out);
    let fingers = ["thumb", "index", "middle", "ring", "little"];
    let names: Vec<&str> = total["fingers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["finger"].as_str().unwrap())
        .collect();
    assert_eq!(names, fingers);
    assert_eq!(total["samples_lost"], 0);
    // The fingertip figure of the hand, and each finger's own figures.
    let png = std::fs::read(out.join("fingertips.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000);
    for finger in ["thumb", "little"] {
        assert!(out.join(finger).join("angles.png").exists(), "{finger}");
    }
    assert_eq!(total["missing_periods"], 0);
    for finger in fingers {
        let alone = dir.join(format!("{finger}-alone"));
        hand_tests::assert_finger_alone_equals_the_hand(cfg, finger, &out, &alone);
        // The grasp tracks: every joint within 1° over t ≥ 1 s, torques a micro servo gives.
        let s = summary(&out.join(finger));
        assert_eq!(s["periods"], 10_001, "{finger}");
        for j in s["joints"].as_array().unwrap() {
            let (err, tau) = (
                j["max_error_deg"].as_f64().unwrap(),
                j["peak_torque_nm"].as_f64().unwrap(),
            );
            assert!(
                err <= 1.0,
                "{finger} joint {}: max error {err}°",
                j["joint"]
            );
            assert!(
                tau <= SERVO_STALL_TORQUE,
                "{finger} joint {}: peak torque {tau} N m",
                j["joint"]
            );
        }
    }
    assert!(shared::ipc::services_under(&prefix).unwrap().is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_hand_of_several_needs_a_finger_where_one_process_serves_one() {
    // A controller of a hand of several is told which finger; hand sim --finger runs one alone.
    let o = Command::new(bin("controller"))
        .args(["--config", "configs/hand-grasp.toml", "--prefix", "never"])
        .current_dir(root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("5 fingers") && err.contains("--finger"),
        "{err}"
    );
    let o = hand(&[
        "sim",
        "--config",
        "configs/hand-grasp.toml",
        "--finger",
        "index",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--in-process"));
    let o = hand(&[
        "sim",
        "--in-process",
        "--config",
        "configs/hand-grasp.toml",
        "--finger",
        "toe",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no finger `toe`"));
}
