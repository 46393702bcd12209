//! The five-finger grasp on one emulated Maestro through one servo bridge, as a user would run
//! it the day plant-sim is swapped for servos: in lockstep every finger's twin equals the
//! finger alone bit for bit (so `hand sim`), and in realtime the bridge takes every finger's
//! command of every period; the shipped channel table reaches the grasp with no clipped frame.

use std::path::Path;

use hand_tests::{config_copy, hand_output, scratch};

const FINGERS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];

/// `hand run --emulated-board` of `cfg` in `mode` into `out`.
fn run(cfg: &str, mode: &str, prefix: &str, out: &Path) {
    hand_tests::tolerate_untracked(cfg);
    let o = hand_tests::emulated_run(mode, prefix, cfg, out);
    assert!(o.status.success(), "hand run --mode {mode} failed");
}

/// The bridge's count of commands lost (the last state's `commands_lost` column).
fn commands_lost(state_csv: &Path) -> u64 {
    let text = std::fs::read_to_string(state_csv).unwrap();
    let mut lines = text.lines();
    let at = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "commands_lost")
        .unwrap();
    let last = lines.last().unwrap();
    last.split(',').nth(at).unwrap().parse().unwrap()
}

/// The pulses of each channel in the frames of `servo.csv` that reached the board.
fn written_pulses(servo_csv: &Path) -> std::collections::HashMap<u64, Vec<f64>> {
    let text = std::fs::read_to_string(servo_csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let done = head.iter().position(|c| *c == "write_done_ns").unwrap();
    let mut out = std::collections::HashMap::<u64, Vec<f64>>::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f[done] == "0" {
            continue;
        }
        for (name, v) in head.iter().zip(&f) {
            let pulse = name.strip_prefix("ch").and_then(|n| n.strip_suffix("_us"));
            if let Some(c) = pulse.filter(|c| c.parse::<u64>().is_ok()) {
                out.entry(c.parse().unwrap())
                    .or_default()
                    .push(v.parse().unwrap());
            }
        }
    }
    out
}

/// The watchdog these runs keep: two five-finger sets side by side (this file's tests run in
/// parallel) on a 2-core machine now and then leave a bridge without the CPU for more than the
/// default 100 ms (measured with the binaries before and after the change that found it); what
/// these tests check is the tracking, the lost commands and the clipping. The watchdog itself
/// is tested in tests/tests/reliability.rs.
const WATCHDOG: &str = "watchdog = 1.0\n";

/// `cfg` with the [`WATCHDOG`] in its `[servo]` table.
fn patient(cfg: &str) {
    let text = std::fs::read_to_string(cfg).unwrap();
    assert!(text.contains("\n[servo]\n"), "{cfg} has a [servo] table");
    let text = text.replacen("\n[servo]\n", &format!("\n[servo]\n{WATCHDOG}"), 1);
    std::fs::write(cfg, text).unwrap();
}

#[test]
fn the_grasp_through_the_bridge_equals_the_simulation_and_loses_no_command() {
    let dir = scratch("servo-grasp");
    let cfg = config_copy(&dir, "hand-grasp", 4.0);
    patient(&cfg);
    std::fs::copy(
        hand_tests::root().join("configs/hand-grasp.csv"),
        dir.join("hand-grasp.csv"),
    )
    .unwrap();
    let lockstep = dir.join("lockstep");
    run(
        &cfg,
        "lockstep",
        &format!("sgl-{}", std::process::id()),
        &lockstep,
    );
    for finger in FINGERS {
        hand_tests::assert_finger_alone_equals_the_hand(&cfg, finger, &lockstep, &dir.join(finger));
        assert_eq!(
            commands_lost(&lockstep.join(finger).join("state.csv")),
            0,
            "{finger}"
        );
        // One controller answers the hand: in lockstep every step after the first is answered
        // from gains computed ahead (a period whose gains were not computed before the next
        // reference came would solve in full, a few ulps off the finger alone).
        let s = hand_tests::summary(&lockstep.join(finger));
        assert_eq!(s["ahead_used"], 4000, "{finger}");
        assert_eq!(s["recomputed"], 0, "{finger}");
    }
    // Realtime in every wake-up (event: the bridge takes every finger's command of every period).
    for wake in ["event", "hybrid", "spin"] {
        let realtime = dir.join(format!("realtime-{wake}"));
        let cfg = config_copy(&dir, "hand-grasp", 4.0);
        patient(&cfg);
        let text = std::fs::read_to_string(&cfg).unwrap();
        assert!(!text.contains("[ipc]"), "the grasp sets its own [ipc]");
        std::fs::write(&cfg, format!("{text}\n[ipc]\nwake = \"{wake}\"\n")).unwrap();
        let prefix = format!("sgr{}-{}", &wake[..1], std::process::id());
        run(&cfg, "realtime", &prefix, &realtime);
        for finger in FINGERS {
            realtime_took_every_command(&realtime, &lockstep, finger, wake);
        }
    }
}

/// A finger of a realtime run: no command lost at the bridge, no channel clipped; its
/// tracking beside the lockstep run's (printed: how close it comes is the machine's).
fn realtime_took_every_command(realtime: &Path, lockstep: &Path, finger: &str, wake: &str) {
    let lost = commands_lost(&realtime.join(finger).join("state.csv"));
    let s = hand_tests::summary(&realtime.join(finger));
    let misses: u64 = s["streams"]
        .as_array()
        .unwrap()
        .iter()
        .map(|st| st["deadline_misses"].as_u64().unwrap_or(0))
        .sum();
    let rms = |s: &serde_json::Value| {
        s["joints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j["rms_error_deg"].as_f64().unwrap())
            .fold(0.0, f64::max)
    };
    let alone = hand_tests::summary(&lockstep.join(finger));
    println!(
        "{wake} {finger}: {lost} commands lost at the bridge, {misses} deadline misses, \
         RMS error {:.4}° (lockstep {:.4}°)",
        rms(&s),
        rms(&alone)
    );
    // Event wake-up, the default, must lose nothing where the set kept its deadlines. Spin and
    // hybrid poll: with seven processes polling on a loaded 2-core machine (the test suite runs
    // in parallel) a poller can be starved and a command overwritten, so their losses are
    // printed, not asserted; so are event's in a run the machine could not keep up with (CI
    // once missed 111 deadlines in 4 s and the bridge lost 1 command of 3,943).
    if wake == "event" && misses == 0 {
        assert_eq!(lost, 0, "{wake} {finger}: the bridge lost commands: {s}");
    } else if wake == "event" && lost > 0 {
        println!("{wake} {finger}: not asserted: {misses} deadline misses in the run");
    }
    // No channel of the shipped table is ever clipped.
    let channels = s["servo_outputs"]["channels"].as_array().unwrap();
    assert!(!channels.is_empty());
    for ch in channels {
        assert_eq!(ch["frames_at_min"], 0, "{finger}: {ch}");
        assert_eq!(ch["frames_at_max"], 0, "{finger}: {ch}");
    }
}

#[test]
fn the_grasp_on_the_default_table_is_refused_and_runs_clipped_when_allowed() {
    let dir = scratch("servo-grasp-clip");
    let text = std::fs::read_to_string(hand_tests::root().join("configs/hand-grasp.toml"))
        .unwrap()
        .replace("duration = 10.0", "duration = 4.0");
    let default_table = &text[..text.find("\n[servo]").unwrap()];
    std::fs::copy(
        hand_tests::root().join("configs/hand-grasp.csv"),
        dir.join("hand-grasp.csv"),
    )
    .unwrap();
    let refused = dir.join("refused.toml");
    std::fs::write(&refused, default_table).unwrap();
    let o = hand_output(&["validate", refused.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("channel 3 (finger index, joint 2)"), "{err}");
    let clipped = dir.join("clipped.toml");
    std::fs::write(
        &clipped,
        format!("{default_table}\n[servo]\nallow_clipping = true\n{WATCHDOG}"),
    )
    .unwrap();
    let out = dir.join("run");
    run(
        clipped.to_str().unwrap(),
        "realtime",
        &format!("sgc-{}", std::process::id()),
        &out,
    );
    // Per channel: the frames summary.json says were clipped at the max are the written frames
    // of servo.csv whose pulse is the limit itself, and the emulated board decoded at 2100 µs
    // exactly the written pulses that round to it in quarter-µs (a pulse just under the limit,
    // not clipped, reaches the wire as the limit too).
    let board = std::fs::read_to_string(out.join("board.csv")).unwrap();
    let mut clipped_channels = 0;
    for finger in FINGERS {
        let s = hand_tests::summary(&out.join(finger));
        let written = written_pulses(&out.join(finger).join("servo.csv"));
        for ch in s["servo_outputs"]["channels"].as_array().unwrap() {
            let c = ch["channel"].as_u64().unwrap();
            let pulses = &written[&c];
            let decoded = board
                .lines()
                .skip(1)
                .filter(|l| {
                    let f: Vec<&str> = l.split(',').collect();
                    f[1] == c.to_string() && f[2].parse::<f64>().unwrap() == 2100.0
                })
                .count();
            let at_max = pulses.iter().filter(|p| **p == 2100.0).count();
            let on_wire = pulses
                .iter()
                .filter(|p| (**p * 4.0).round() == 8400.0)
                .count();
            assert_eq!(
                ch["frames_at_max"].as_u64().unwrap(),
                at_max as u64,
                "{finger}: {ch}"
            );
            assert_eq!(decoded, on_wire, "{finger}: channel {c}");
            assert!(pulses.iter().all(|p| *p <= 2100.0), "{finger}: channel {c}");
            assert_eq!(ch["frames_at_min"], 0, "{finger}: {ch}");
            clipped_channels += (at_max > 0) as usize;
        }
    }
    assert_eq!(
        clipped_channels, 8,
        "index, middle, ring and little: joints 1 and 2"
    );
}
