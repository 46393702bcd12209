//! A set owns its prefix, nothing outlives its supervisor, and the servos end safe whoever
//! dies: through the real binaries.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::set::{gone, hand_set, run_emulated, signal, sim, wait_for_rows, whole_lines};
use hand_tests::{bin, config_copy as config, root, scratch, wait_for_process as wait_for};

/// A run whose `hand` was killed: every whole line of every stream is a full record, the
/// trajectory's periods are in order, and the figures still draw.
fn recording_is_readable(run: &Path) {
    for file in [
        "reference.csv",
        "state.csv",
        "command.csv",
        "trajectory.csv",
    ] {
        let lines = whole_lines(&run.join(file));
        assert!(lines.len() > 1000, "{file}: {} lines", lines.len());
        let fields = lines[0].split(',').count();
        for (i, l) in lines.iter().enumerate() {
            assert_eq!(l.split(',').count(), fields, "{file} line {}: {l}", i + 1);
        }
    }
    // Periods in order (realtime may lose one now and then: it is counted, not recorded).
    let traj = whole_lines(&run.join("trajectory.csv"));
    let mut last = -1.0;
    for l in &traj[1..] {
        let t: f64 = l.split(',').nth(1).unwrap().parse().unwrap();
        let k = t / 0.001;
        assert!(
            t > last && (k - k.round()).abs() < 1e-6,
            "t = {t} after {last}"
        );
        last = t;
    }
    let o = Command::new(bin("hand"))
        .args(["plot"])
        .arg(run)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_second_set_on_a_live_prefix_is_refused_naming_who_holds_it() {
    let dir = scratch("prefix-owned");
    let prefix = format!("own-{}", std::process::id());
    let cfg = config(&dir, "thumb-sine-preview", 30.0);
    let mut first = sim(&cfg, &prefix, &dir.join("first"));
    wait_for("controller", &prefix);
    let second_out = dir.join("second");
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args(["sim", "--prefix", &prefix, "--config", &cfg, "--out"])
        .arg(&second_out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&prefix) && err.contains(&format!("PID {}", first.id())),
        "{err}"
    );
    assert!(!second_out.exists(), "the refused run left a directory");
    signal(first.id() as i32, libc::SIGINT);
    let _ = first.wait();
}

#[test]
fn a_killed_hand_takes_its_children_with_it() {
    let dir = scratch("orphans");
    let prefix = format!("orph-{}", std::process::id());
    let cfg = config(&dir, "thumb-sine-preview", 60.0);
    let run = dir.join("run");
    let mut hand = sim(&cfg, &prefix, &run);
    let children: Vec<i32> = ["reference-gen", "controller", "plant-sim"]
        .iter()
        .map(|b| wait_for(b, &prefix))
        .collect();
    // Kill it once the recording is on disk.
    wait_for_rows(&run, 1500);
    signal(hand.id() as i32, libc::SIGKILL);
    let _ = hand.wait();
    let start = Instant::now();
    while !children.iter().all(|p| gone(*p)) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "children outlived hand: {:?}",
            children.iter().filter(|p| !gone(**p)).collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    println!("children gone {:?} after hand was killed", start.elapsed());
    recording_is_readable(&run);
    // And the prefix is free again for the next set.
    let short = config(&dir, "thumb-cubic-preview", 0.2);
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args(["sim", "--prefix", &prefix, "--config", &short, "--out"])
        .arg(dir.join("next"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_killed_bridge_leaves_the_safe_frame_on_the_wire() {
    let dir = scratch("bridge-kill");
    let prefix = format!("bk-{}", std::process::id());
    let cfg = config(&dir, "thumb-sine-preview", 60.0);
    let run = run_emulated(&cfg, &prefix, &dir.join("run"));
    let bridge = wait_for("servo-bridge", &prefix);
    std::thread::sleep(Duration::from_secs(1));
    signal(bridge, libc::SIGKILL);
    let o = run.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stdout}{stderr}");
    assert!(
        stderr.contains("servo-bridge killed by signal 9"),
        "{stderr}"
    );
    assert!(stderr.contains("wrote the safe frame"), "{stderr}");
    assert!(
        stdout.contains("last pulses 0: 0 µs, 1: 0 µs"),
        "safe state on the wire: {stdout}"
    );
}

#[test]
fn a_stopped_bridge_is_caught_by_the_watchdog_which_writes_the_safe_frame() {
    let dir = scratch("bridge-stop");
    let prefix = format!("bs-{}", std::process::id());
    let cfg = config(&dir, "thumb-sine-preview", 60.0);
    let run = run_emulated(&cfg, &prefix, &dir.join("run"));
    let bridge = wait_for("servo-bridge", &prefix);
    wait_for_rows(&dir.join("run"), 500);
    signal(bridge, libc::SIGSTOP);
    let o = run.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stdout}{stderr}");
    assert!(
        stderr.contains("servo.watchdog") && stderr.contains("wrote the safe frame"),
        "{stderr}"
    );
    assert!(
        stdout.contains("last pulses 0: 0 µs, 1: 0 µs"),
        "safe state on the wire: {stdout}"
    );
    assert!(gone(bridge), "the stopped bridge was killed");
    // The frames stopped long before the run's end: the summary says it did not track.
    let s = hand_tests::summary(&dir.join("run"));
    assert!(s["servo_outputs"]["frames"].as_u64().unwrap() > 10, "{s}");
}

/// A controller stopped for 0.8 s of a 3 s run: the bridge holds the outputs meanwhile, and
/// the realtime run fails over `servo.max_untracked` (10 %), naming the finger and the share;
/// in lockstep, which runs at the machine's pace, the same stop is reported only.
#[test]
fn outputs_held_too_long_fail_a_realtime_run_and_are_reported_in_lockstep() {
    let dir = scratch("untracked");
    let cfg = config(&dir, "thumb-sine", 3.0);
    for mode in ["realtime", "lockstep"] {
        let prefix = format!("ut-{mode}-{}", std::process::id());
        let out = dir.join(mode);
        let run = hand_set(
            &["run", "--emulated-board", "--mode", mode],
            &cfg,
            &prefix,
            &out,
        );
        let controller = wait_for("controller", &prefix);
        wait_for_rows(&out, 300);
        signal(controller, libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(800));
        signal(controller, libc::SIGCONT);
        let o = run.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        let s = hand_tests::summary(&out);
        let held = s["servo_outputs"]["hold_s"].as_f64().unwrap();
        assert!(held >= 0.5, "{mode}: held {held} s");
        if mode == "realtime" {
            assert_eq!(o.status.code(), Some(1), "{stderr}");
            assert!(
                stderr.contains("finger thumb: the servo outputs were not tracking for")
                    && stderr.contains("over servo.max_untracked = 10 %"),
                "{stderr}"
            );
        } else {
            assert!(o.status.success(), "{stderr}");
        }
    }
}

#[test]
fn an_iceoryx2_configuration_in_the_working_directory_is_ignored() {
    let dir = scratch("iox2-cwd");
    let evil_root = dir.join("evil-root");
    std::fs::create_dir_all(dir.join("config")).unwrap();
    std::fs::write(
        dir.join("config/iceoryx2.toml"),
        format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"handevil_\"\n",
            evil_root.display()
        ),
    )
    .unwrap();
    // The file is one iceoryx2 would follow if it read it.
    use iceoryx2::prelude::SemanticString;
    let file = dir.join("config/iceoryx2.toml");
    let path = iceoryx2::prelude::FilePath::new(file.to_str().unwrap().as_bytes()).unwrap();
    let theirs = iceoryx2::config::Config::from_file(&path).unwrap();
    assert_eq!(theirs.global.prefix.as_str(), "handevil_");
    let cfg = config(&dir, "thumb-cubic-preview", 0.2);
    let prefix = format!("cwd-{}", std::process::id());
    let o = Command::new(bin("hand"))
        .current_dir(&dir)
        .args(["sim", "--prefix", &prefix, "--config", &cfg, "--out", "run"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !evil_root.exists(),
        "the working directory's root path was used"
    );
    let evil: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("handevil_"))
        .collect();
    assert!(evil.is_empty(), "the working directory's prefix was used");
}

#[test]
fn a_node_that_cannot_be_created_fails_after_the_timeout_naming_the_segment() {
    let mut child = Command::new(bin("fault-fixture"))
        .args(["--role", "stuck-node", "--timeout", "0.3"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("the watchdog did not end a stuck node creation");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("iceoryx2 node `stuck/fault-fixture` did not finish within 0.3 s")
            && err.contains("global_mgmt"),
        "{err}"
    );
}

#[test]
fn a_running_set_has_room_for_four_inspection_tools_on_every_stream() {
    use shared::ipc::{Bus, Inlet, Stream};
    use shared::msg::{CommandSample, ReferenceSample, StateSample};
    let dir = scratch("room");
    let prefix = format!("room-{}", std::process::id());
    let cfg = config(&dir, "thumb-sine-preview", 30.0);
    let mut hand = sim(&cfg, &prefix, &dir.join("run"));
    wait_for("controller", &prefix);
    let bus = Bus {
        prefix: prefix.clone(),
        finger: "thumb".into(),
        lossless: false,
        max_subscribers: shared::ipc::DEFAULT_MAX_SUBSCRIBERS,
        shape: None,
    };
    let (node, _) = shared::ipc::named_node(&format!("{prefix}/tools")).unwrap();
    // The state stream has the most subscribers of its own (controller, reference-gen, the
    // recorder); four tools more attach to it and to the others.
    let start = Instant::now();
    let states = loop {
        match Inlet::<StateSample>::open_existing(&node, &bus, Stream::State, 1) {
            Ok(s) => break s,
            Err(e) => assert!(start.elapsed() < Duration::from_secs(20), "{e}"),
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut tools = vec![states];
    for _ in 0..3 {
        tools.push(Inlet::<StateSample>::open_existing(&node, &bus, Stream::State, 1).unwrap());
    }
    let (mut refs, mut cmds) = (Vec::new(), Vec::new());
    for _ in 0..4 {
        refs.push(
            Inlet::<ReferenceSample>::open_existing(&node, &bus, Stream::Reference, 1).unwrap(),
        );
        cmds.push(Inlet::<CommandSample>::open_existing(&node, &bus, Stream::Command, 1).unwrap());
    }
    assert_eq!((tools.len(), refs.len(), cmds.len()), (4, 4, 4));
    // The services say what the samples hold beyond their types.
    let attrs = tools[0].attributes();
    for (k, v) in [
        ("hand.layout", "3"),
        ("hand.joints", "2"),
        ("hand.period_s", "0.001"),
        (
            "hand.units",
            "t s; q rad; qd rad/s; stamps ns CLOCK_MONOTONIC",
        ),
    ] {
        assert!(
            attrs.contains(&(k.into(), v.into())),
            "{k}={v} not in {attrs:?}"
        );
    }
    // A controller started with another period on the live prefix is refused, naming both.
    let other = dir.join("other-period.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&other, text.replace("period = 0.001", "period = 0.002")).unwrap();
    let o = Command::new(bin("controller"))
        .args(["--config", other.to_str().unwrap(), "--prefix", &prefix])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("other attributes")
            && err.contains("hand.period_s=0.001")
            && err.contains("hand.period_s=0.002"),
        "{err}"
    );
    signal(hand.id() as i32, libc::SIGINT);
    let _ = hand.wait();
}
