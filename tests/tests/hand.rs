//! The whole hand through the real binaries (docs/architecture.md §1.2): one reference-gen, one
//! controller process for the hand (or one per finger), one plant-sim, in lockstep; every
//! finger's trajectory equals its own single-finger in-process run bit for bit, and the
//! recorded grasp is tracked.

use std::process::Command;

use hand_tests::{bin, root, scratch, summary};

/// Stall torque of the Futaba S3114 micro servo the servo table defaults to: 1.5 kg·cm at
/// 4.8 V (its data sheet), in N m; what a finger joint of this hand can be given.
const SERVO_STALL_TORQUE: f64 = 1.5 * 9.81 / 100.0;

fn hand(args: &[&str]) -> std::process::Output {
    hand_tests::hand_output(args)
}

/// `hand sim` of the configuration `cfg` on `prefix` into `out`, with `extra` options.
fn sim(cfg: &str, prefix: &str, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let out = out.to_str().unwrap();
    let args = ["sim", "--config", cfg, "--prefix", prefix, "--out", out];
    hand(&[&args[..], extra].concat())
}

#[test]
fn the_hand_in_lockstep_equals_each_finger_alone_and_tracks_the_grasp() {
    let dir = scratch("hand");
    let prefix = format!("t-hand-{}", std::process::id());
    let cfg = "configs/hand-grasp.toml";
    let out = dir.join("hand");
    let o = sim(cfg, &prefix, &out, &[]);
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
fn a_finger_is_named_among_the_hands_and_hand_sim_runs_one_alone() {
    // A controller told a finger the hand does not have refuses to start (without --finger it
    // serves every finger: supervise.controllers = "one"); hand sim --finger runs one alone.
    let o = Command::new(bin("controller"))
        .args([
            "--config",
            "configs/hand-grasp.toml",
            "--prefix",
            "never",
            "--finger",
            "toe",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no finger `toe`") && err.contains("thumb, index"),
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

/// Periods of `finger`'s recorded commands in the run `out`.
fn command_periods(out: &std::path::Path, finger: &str) -> usize {
    let text = std::fs::read_to_string(out.join(finger).join("command.csv")).unwrap();
    text.lines().count() - 1
}

const FINGERS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];

/// The 2 s grasp in `dir` with `supervise` appended; its path.
fn grasp(dir: &std::path::Path, name: &str, supervise: &str) -> String {
    let text = std::fs::read_to_string(root().join("configs/hand-grasp.toml"))
        .unwrap()
        .replace("duration = 10.0", "duration = 2.0")
        + supervise;
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, text).unwrap();
    std::fs::copy(
        root().join("configs/hand-grasp.csv"),
        dir.join("hand-grasp.csv"),
    )
    .unwrap();
    cfg.to_str().unwrap().to_string()
}

/// The grasp `cfg` in realtime (hybrid wake-up): the set's controller processes are
/// `controllers`, and every finger is answered.
fn realtime_answers(cfg: &str, prefix: &str, out: &std::path::Path, controllers: &[String]) {
    let o = sim(
        cfg,
        prefix,
        out,
        &["--mode", "realtime", "--wake", "hybrid"],
    );
    assert!(o.status.success());
    for finger in FINGERS {
        let s = summary(&out.join(finger));
        let seen: Vec<&str> = s["memory"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|m| m["process"].as_str())
            .filter(|p| p.starts_with("controller"))
            .collect();
        assert_eq!(seen, controllers, "{finger}");
        assert_eq!(s["failed_steps"], 0, "{finger}");
        // Every finger answered (a loop serving only some would leave the others none).
        // Eleven processes and threads polling at normal priority on a loaded 2-core machine
        // lose periods (half of them, measured): not what is tested here.
        let n = command_periods(out, finger);
        assert!(n > 200, "{finger}: {n} of 2,001 periods answered");
    }
}

/// Every way of running a hand's controllers and simulations: a controller process per finger
/// and plant-sim in one loop (`supervise.controllers = "per-finger"`, `plant_threads =
/// "one"`), in two (at SCHED_FIFO with the split layout: the little finger on the
/// controllers' CPU) or a plant thread per finger, and the default, one controller process
/// for the hand and plant-sim in two loops (in one at normal priority). In lockstep every
/// finger's trajectory equals the finger alone bit for bit (the default: the test above); in
/// realtime every finger is answered, by its own controller process or by the hand's.
#[test]
fn a_hand_runs_on_a_controller_per_finger_or_one_for_the_hand() {
    let dir = scratch("hand-layouts");
    let prefix = format!("t-hand-lay-{}", std::process::id());
    let per = "\n[supervise]\ncontrollers = \"per-finger\"\nplant_threads = \"one\"\n";
    let cfg = grasp(&dir, "per-finger", per);
    let out = dir.join("lockstep");
    let o = sim(&cfg, &prefix, &out, &[]);
    assert!(o.status.success());
    // Two loops at SCHED_FIFO (event wake-up: nothing polls), and a thread per finger.
    let two = grasp(&dir, "two", "\n[realtime]\npriority = 10\n");
    let o = sim(&two, &prefix, &dir.join("two"), &["--wake", "event"]);
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("the second loop (little)"), "{text}");
    let threads = "\n[supervise]\nplant_threads = \"per-finger\"\n";
    let threads = grasp(&dir, "plant-threads", threads);
    let o = sim(&threads, &prefix, &dir.join("threads"), &[]);
    assert!(o.status.success());
    for finger in FINGERS {
        let alone = dir.join(format!("{finger}-alone"));
        hand_tests::assert_finger_alone_equals_the_hand(&cfg, finger, &out, &alone);
        let trajectory =
            |run: &str| std::fs::read(dir.join(run).join(finger).join("trajectory.csv")).unwrap();
        for run in ["two", "threads"] {
            assert!(
                trajectory(run) == trajectory("lockstep"),
                "{finger}: {run} differs from one loop"
            );
        }
    }
    let each: Vec<String> = FINGERS.iter().map(|f| format!("controller[{f}]")).collect();
    realtime_answers(&cfg, &prefix, &dir.join("realtime"), &each);
    let cfg = grasp(&dir, "default", "");
    realtime_answers(&cfg, &prefix, &dir.join("one"), &["controller".to_string()]);
    assert!(shared::ipc::services_under(&prefix).unwrap().is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}
