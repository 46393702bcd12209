//! A hand of two fingers (thumb and index, five servo channels) on one emulated Maestro through
//! one servo bridge: one frame carries every finger's channels, the lockstep run equals each
//! finger alone bit for bit, and a finger whose controller dies is held and released while the
//! other keeps tracking.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::{bin, root, scratch};
use servo_bridge::emulator::{pulse_of, BoardKind, EmulatedBoard};

/// The realtime run here does not share the two cores with the lockstep one.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Thumb and index on channels 0–4 (`extra`: more TOML at the end).
fn hand_config(dir: &Path, duration: f64, extra: &str) -> String {
    let path = dir.join("two.toml");
    std::fs::write(
        &path,
        format!("name = \"two\"\n[[finger]]\npreset = \"thumb\"\n[[finger]]\npreset = \"index\"\n[reference]\nkind = \"sine\"\n[run]\nduration = {duration:?}\n{extra}"),
    )
    .unwrap();
    path.display().to_string()
}

/// A CSV's column `name`, every row.
fn column(path: &Path, name: &str) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let at = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == name)
        .unwrap();
    lines
        .map(|l| l.split(',').nth(at).unwrap().to_string())
        .collect()
}

#[test]
fn one_frame_carries_every_finger_and_lockstep_equals_each_finger_alone() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("servo-hand");
    // The five channels are consecutive: one Set Multiple Targets per frame.
    let cfg = hand_config(&dir, 2.0, "[servo]\nmultiple_targets = true\n");
    let out = dir.join("run");
    let prefix = format!("sh-{}", std::process::id());
    assert!(hand_tests::emulated_run("lockstep", &prefix, &cfg, &out)
        .status
        .success());
    for finger in ["thumb", "index"] {
        hand_tests::assert_finger_alone_equals_the_hand(&cfg, finger, &out, &dir.join(finger));
    }
    // Each finger's servo.csv has its own channels, and the same frames written by the same
    // write: one frame per servo period carries both fingers.
    let (thumb, index) = (out.join("thumb/servo.csv"), out.join("index/servo.csv"));
    assert!(std::fs::read_to_string(&thumb)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .ends_with("ch0_us,ch1_us,ch0_excess_us,ch1_excess_us"));
    assert!(std::fs::read_to_string(&index)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .ends_with("ch2_us,ch3_us,ch4_us,ch2_excess_us,ch3_excess_us,ch4_excess_us"));
    let frames = column(&thumb, "frame");
    // Frames come at the servo frame rate in wall time; a lockstep run is faster than that.
    assert!(frames.len() >= 3, "{} frames", frames.len());
    assert_eq!(frames, column(&index, "frame"));
    assert_eq!(
        column(&thumb, "write_started_ns"),
        column(&index, "write_started_ns")
    );
    // The board decoded five Set Targets per written frame (the last one the safe frame).
    let board = std::fs::read_to_string(out.join("board.csv")).unwrap();
    let targets = board.lines().skip(1).count();
    let written = column(&thumb, "write_started_ns")
        .iter()
        .filter(|s| *s != "0")
        .count();
    assert_eq!(
        targets,
        5 * written,
        "every written frame set all five channels"
    );
}

fn spawn(binary: &str, args: &[&str]) -> Child {
    Command::new(bin(binary))
        .current_dir(root())
        .args(args)
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Channel `ch`'s pulses the board received in [from, to) (CLOCK_MONOTONIC ns).
fn pulses(board: &EmulatedBoard, ch: u8, from: u64, to: u64) -> Vec<f64> {
    board
        .snapshot()
        .commands
        .iter()
        .filter(|(t, _)| *t >= from && *t < to)
        .filter_map(|(_, c)| pulse_of(c, ch))
        .collect()
}

#[test]
fn a_finger_whose_controller_dies_is_held_and_released_while_the_other_tracks() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("servo-hand-kill");
    let cfg = hand_config(&dir, 30.0, "");
    let prefix = format!("shk-{}", std::process::id());
    let link = dir.join("board.tty");
    let board = EmulatedBoard::start(BoardKind::Maestro, &link).unwrap();
    let common = [
        "--config", &cfg, "--prefix", &prefix, "--mode", "realtime", "--linger", "0",
    ];
    let mut bridge_args = common.to_vec();
    bridge_args.extend(["--port", link.to_str().unwrap()]);
    let mut set = vec![spawn("servo-bridge", &bridge_args)];
    let mut thumb_args = common.to_vec();
    thumb_args.extend(["--finger", "thumb"]);
    set.push(spawn("controller", &thumb_args));
    let mut index_args = common.to_vec();
    index_args.extend(["--finger", "index"]);
    let mut index = spawn("controller", &index_args);
    set.push(spawn("reference-gen", &common));
    // Both fingers track: index's channels move.
    let start = Instant::now();
    while pulses(&board, 2, 0, u64::MAX).len() < 50 {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the set did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = index.kill();
    let _ = index.wait();
    let killed = shared::clock::monotonic_ns();
    // The fail-safe's hold, then its release after servo.silence (1 s): wait past it.
    std::thread::sleep(Duration::from_millis(1800));
    let now = shared::clock::monotonic_ns();
    let s = 1_000_000_000u64;
    for ch in 2..=4 {
        let late = pulses(&board, ch, killed + 3 * s / 2, now);
        assert!(
            !late.is_empty() && late.iter().all(|p| *p == 0.0),
            "channel {ch} released: {late:?}"
        );
    }
    // The thumb went on tracking the sine meanwhile: its pulses kept changing, never released.
    for ch in 0..=1 {
        let after = pulses(&board, ch, killed + s / 2, now);
        assert!(after.len() > 20, "channel {ch}: {} frames", after.len());
        assert!(
            after.iter().all(|p| *p > 0.0),
            "channel {ch} was not released"
        );
        assert!(after.windows(2).any(|w| w[0] != w[1]), "channel {ch} moves");
    }
    for mut p in set {
        unsafe { libc::kill(p.id() as i32, libc::SIGTERM) };
        let _ = p.wait();
    }
    // The bridge ended in the safe state on every channel.
    let log = board.snapshot();
    for ch in 0..=4 {
        assert_eq!(log.last_pulse(ch), Some(0.0), "channel {ch}");
    }
}

/// With `ipc.lead` the whole hand, in realtime through the bridge, answers each period's
/// references before the deadline and holds the commands: none leaves before its period's
/// deadline (docs/architecture.md §3, "Commands at the deadline"), and the references did
/// leave ahead (without the lead none does: reference-gen sends at the deadline).
#[test]
fn with_a_lead_no_command_leaves_before_its_deadline() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("servo-hand-lead");
    let cfg = hand_config(
        &dir,
        2.0,
        "[ipc]\nlead = 0.00005\nwake = \"hybrid\"\n[servo]\nmultiple_targets = true\n",
    );
    let out = dir.join("run");
    let prefix = format!("shl-{}", std::process::id());
    assert!(hand_tests::emulated_run("realtime", &prefix, &cfg, &out)
        .status
        .success());
    let ns = |v: Vec<String>| -> Vec<u64> { v.iter().map(|s| s.parse().unwrap()).collect() };
    for finger in ["thumb", "index"] {
        let refs = out.join(finger).join("reference.csv");
        let cmds = out.join(finger).join("command.csv");
        let deadline: std::collections::HashMap<u64, u64> = ns(column(&refs, "k"))
            .into_iter()
            .zip(ns(column(&refs, "scheduled_ns")))
            .collect();
        let sent = ns(column(&refs, "published_ns"));
        let ahead = sent
            .iter()
            .zip(ns(column(&refs, "scheduled_ns")))
            .filter(|(p, d)| **p < *d)
            .count();
        assert!(ahead > 0, "{finger}: no reference left before its deadline");
        let (ks, published) = (ns(column(&cmds, "k")), ns(column(&cmds, "published_ns")));
        assert!(ks.len() > 1000, "{finger}: {} commands", ks.len());
        for (k, p) in ks.iter().zip(&published) {
            assert!(
                p >= &deadline[k],
                "{finger}: command {k} left {} ns before its deadline",
                deadline[k] - p
            );
        }
    }
}
