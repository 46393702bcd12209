//! Restarts through the real binaries: a failed controller or bridge is started again and the
//! run goes on from where it was; a process that takes a restarting member's place stops the set.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::set::{gone, run_emulated, signal, sim, wait_for_rows, whole_lines};
use hand_tests::{bin, config_copy as config, scratch, wait_for_process as wait_for};

/// A realtime configuration that restarts a failed controller, at most `budget` times a minute.
fn restarting(dir: &Path, duration: f64, budget: u32) -> String {
    let cfg = config(dir, "thumb-sine-preview", duration);
    let mut text = std::fs::read_to_string(&cfg).unwrap();
    text +=
        &format!("\n[supervise]\nrestart = \"on-failure\"\nmax_restarts_per_minute = {budget}\n");
    std::fs::write(&cfg, text).unwrap();
    cfg
}

/// Kill the set's controller and wait for another one to run; its PID.
fn kill_controller(prefix: &str) -> i32 {
    let old = wait_for("controller", prefix);
    signal(old, libc::SIGKILL);
    let start = Instant::now();
    loop {
        let now = hand_tests::pids("controller", prefix);
        if let Some(p) = now.iter().find(|p| **p != old && !gone(**p)) {
            return *p;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no new controller"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_killed_controller_is_restarted_and_rejoins_the_running_set() {
    let dir = scratch("restart");
    let prefix = format!("rst-{}", std::process::id());
    let cfg = restarting(&dir, 6.0, 1);
    let run = dir.join("run");
    let hand = sim(&cfg, &prefix, &run);
    // Once the set runs (the recording has started), kill the controller.
    wait_for_rows(&run, 500);
    kill_controller(&prefix);
    let o = hand.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("controller killed by signal 9"), "{err}");
    // Not on a terminal: a status line every 5 s (the realtime run lasts 6 s).
    assert!(err.contains("hand: 5 s: period "), "{err}");
    let s = hand_tests::summary(&run);
    let r = &s["restarts"];
    assert_eq!(r.as_array().unwrap().len(), 1, "{r}");
    assert_eq!(r[0]["process"], "controller");
    assert!(r[0]["down_s"].as_f64().is_some(), "never back: {r}");
    // The new controller drove the finger to the end.
    let last = whole_lines(&run.join("trajectory.csv"));
    // Columns k, t, …
    let t: f64 = last
        .last()
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!((t - 6.0).abs() < 1e-9, "last row at t = {t}");
}

#[test]
fn a_spent_restart_budget_ends_the_run() {
    let dir = scratch("restart-budget");
    let prefix = format!("rsb-{}", std::process::id());
    let cfg = restarting(&dir, 30.0, 1);
    let run = dir.join("run");
    let hand = sim(&cfg, &prefix, &run);
    wait_for_rows(&run, 300);
    let second = kill_controller(&prefix);
    // The restarted controller drives the run before it is killed too.
    let rows = whole_lines(&run.join("trajectory.csv")).len();
    wait_for_rows(&run, rows + 300);
    signal(second, libc::SIGKILL);
    let o = hand.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("restart budget (1 per minute"), "{err}");
}

#[test]
fn a_killed_bridge_is_restarted_after_the_safe_frame_and_goes_on_from_the_last_state() {
    let dir = scratch("bridge-restart");
    let prefix = format!("bkr-{}", std::process::id());
    let cfg = restarting(&dir, 5.0, 1);
    let out = dir.join("run");
    let run = run_emulated(&cfg, &prefix, &out);
    let bridge = wait_for("servo-bridge", &prefix);
    // Well into the sine, where the finger is far from its initial angles.
    wait_for_rows(&out, 1500);
    signal(bridge, libc::SIGKILL);
    let o = run.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stdout}{stderr}");
    // The safe frame first, then the restart; the run goes on to its end.
    let safe = stderr
        .find("wrote the safe frame")
        .unwrap_or_else(|| panic!("no safe frame: {stderr}"));
    let restarted = stderr
        .find("restarting it")
        .unwrap_or_else(|| panic!("no restart: {stderr}"));
    assert!(safe > restarted, "{stderr}");
    assert!(
        stderr.contains("twin and outputs resumed from thumb="),
        "{stderr}"
    );
    let s = hand_tests::summary(&out);
    assert_eq!(s["restarts"][0]["process"], "servo-bridge", "{s}");
    assert!(s["restarts"][0]["down_s"].as_f64().is_some(), "{s}");
    assert!(s["servo_outputs"]["track_s"].as_f64().unwrap() > 2.0, "{s}");
    // The state goes on from where it was (a twin started afresh would jump back to the
    // initial angles, 0.5 rad away): across the restart, the longest gap between recorded
    // periods, the angles move less than 0.01 rad. (What follows is the controller catching
    // up with a reference that went on while the bridge was away, longer on a loaded machine.)
    let traj = whole_lines(&out.join("trajectory.csv"));
    let row = |l: &String| -> Vec<f64> {
        l.split(',')
            .skip(1)
            .take(3)
            .map(|x| x.parse().unwrap())
            .collect()
    };
    // The kill came once 1,500 lines were written (header included): the restart's gap is
    // after them (a loaded machine may leave longer gaps before it).
    let rows: Vec<Vec<f64>> = traj[1..].iter().map(row).collect();
    let gap = rows[1_498..]
        .windows(2)
        .max_by(|a, b| (a[1][0] - a[0][0]).total_cmp(&(b[1][0] - b[0][0])))
        .unwrap();
    let (before, after) = (&gap[0], &gap[1]);
    let step = (before[1] - after[1])
        .abs()
        .max((before[2] - after[2]).abs());
    assert!(
        step < 0.01,
        "across the restart (t = {} → {} s) the state jumped {step} rad",
        before[0],
        after[0]
    );
    // What the board decoded: the first pulse of each channel after the release and restart
    // is within what re-engaging allows in a frame of the last one before (a bridge started
    // afresh would write the initial angles' pulse, hundreds of µs away). The restarted bridge
    // starts from the last recorded state, up to a frame newer than the last frame the board
    // got: the pulse may also have moved as far as it moves in a frame of the running sine.
    let frame_rate = shared::config::load(Path::new(&cfg))
        .unwrap()
        .servo
        .frame_rate;
    let ramp = servo_bridge::bridge::REENGAGE_RATE / frame_rate;
    let board = whole_lines(&out.join("board.csv"));
    let mut last: [Option<f64>; 2] = [None; 2];
    let mut was_released = [false; 2];
    let (mut released, mut resumed) = (0, 0);
    // The largest step between two running frames of a channel.
    let mut frame_step = [0.0f64; 2];
    for l in &board[1..] {
        let f: Vec<&str> = l.split(',').collect();
        let (ch, p): (usize, f64) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        if p == 0.0 {
            released += 1;
            was_released[ch] = true;
            continue;
        }
        match (last[ch], was_released[ch]) {
            (Some(before), true) => {
                resumed += 1;
                let allowed = ramp + frame_step[ch];
                assert!(
                    (p - before).abs() <= allowed,
                    "channel {ch}: {before} µs, released, then {p} µs: more than {allowed} µs (a re-engaging step {ramp}, a running frame's {})",
                    frame_step[ch]
                );
            }
            (Some(before), false) => frame_step[ch] = frame_step[ch].max((p - before).abs()),
            (None, _) => {}
        }
        was_released[ch] = false;
        last[ch] = Some(p);
    }
    assert_eq!(resumed, 2, "both channels came back once");
    // The release after the kill and the one at the end, both channels.
    assert!(released >= 4, "{released} released pulses");
}

#[test]
fn a_process_that_takes_a_restarting_controllers_slot_stops_the_set_and_is_not_recorded() {
    let dir = scratch("hijack");
    let prefix = format!("hij-{}", std::process::id());
    let cfg = restarting(&dir, 30.0, 3);
    let run = dir.join("run");
    let hand = sim(&cfg, &prefix, &run);
    wait_for_rows(&run, 300);
    // A process of the same user racing for the command publisher's slot.
    let fixture = Command::new(bin("fault-fixture"))
        .args(["--config", &cfg, "--prefix", &prefix, "--role", "hijack"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let forger = fixture.id();
    signal(wait_for("controller", &prefix), libc::SIGKILL);
    let o = hand.wait_with_output().unwrap();
    let f = fixture.wait_with_output().unwrap();
    let took = String::from_utf8_lossy(&f.stdout);
    assert!(took.contains("\"took\":true"), "{took}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "command is published by PID {forger}, a process outside"
        )),
        "{err}"
    );
    // Never "back": the restarted controller never published.
    let s = hand_tests::summary(&run);
    assert!(s["restarts"][0]["down_s"].is_null(), "{s}");
    // None of the forged commands (periods from 900,000,000) was recorded.
    for l in &whole_lines(&run.join("command.csv"))[1..] {
        let k: u64 = l.split(',').next().unwrap().parse().unwrap();
        assert!(k < 900_000_000, "a forged command was recorded: {l}");
    }
}
