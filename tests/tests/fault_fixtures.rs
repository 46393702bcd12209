//! Misbehaving peers: the fault fixture (`tests/src/bin/fault_fixture.rs`) plays reference-gen,
//! plant-sim or the controller and mixes NaN, infinities, out-of-range values, stale periods
//! and repeated sequence numbers into its stream. The real consumer must reject and count every
//! kind, and nothing non-finite or out of range may come out of it (or reach the wire).

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::{bin, config_copy, root, scratch};
use serde_json::Value;
use servo_bridge::emulator::{pulse_of, BoardKind, EmulatedBoard};

/// A realtime configuration of 500 periods of 2 ms (with `servo`, two servo channels).
fn config(dir: &Path, servo: bool) -> String {
    let path = config_copy(dir, "thumb-sine-preview", 1.0);
    let mut text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("period = 0.001", "period = 0.002");
    if servo {
        for (ch, w) in [(0, "[1.0, 0.0]"), (1, "[0.0, 1.0]")] {
            text += &format!(
                "\n[[servo.channels]]\nchannel = {ch}\nweights = {w}\ngain = 573.0\nneutral = 1520.0\nmin = 900.0\nmax = 2100.0\n"
            );
        }
    }
    std::fs::write(&path, text).unwrap();
    path
}

fn spawn(name: &str, cfg: &str, prefix: &str, port: Option<&Path>) -> Child {
    let mut cmd = Command::new(bin(name));
    cmd.current_dir(root())
        .args([
            "--config", cfg, "--prefix", prefix, "--mode", "realtime", "--linger", "0",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if let Some(p) = port {
        cmd.arg("--port").arg(p);
    }
    cmd.spawn().unwrap()
}

/// Wait for a consumer (killed after 20 s) and return its exit code and stderr.
fn finish(mut child: Child) -> (Option<i32>, String) {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    (child.wait().unwrap().code(), err)
}

/// The counts of the consumer's final report: `N rejected (a non-finite, b out of range, c
/// stale, d repeated or out of order)` after `after` in its log.
fn rejected(log: &str, after: &str) -> [u64; 5] {
    let tail = &log[log
        .find(after)
        .unwrap_or_else(|| panic!("no `{after}` in {log}"))..];
    let at = tail
        .find(" rejected (")
        .unwrap_or_else(|| panic!("no report in {tail}"));
    let head = tail[..at]
        .rsplit(' ')
        .next()
        .unwrap()
        .trim_start_matches('(');
    let nums: Vec<u64> = tail[at..]
        .split(|c: char| !c.is_ascii_digit())
        .filter(|s| !s.is_empty())
        .take(4)
        .map(|s| s.parse().unwrap())
        .collect();
    [head.parse().unwrap(), nums[0], nums[1], nums[2], nums[3]]
}

/// Every kind of fault was counted, none more often than it was sent.
fn every_kind_counted(counts: [u64; 5], sent: &Value, what: &str) {
    let [total, non_finite, range, stale, repeated] = counts;
    assert_eq!(total, non_finite + range + stale + repeated, "{what}");
    for (got, key) in [
        (non_finite, "non_finite"),
        (range, "out_of_range"),
        (stale, "stale"),
        (repeated, "repeated"),
    ] {
        let n = sent[key].as_u64().unwrap();
        assert!(got >= 1 && got <= n, "{what}: {key} counted {got} of {n}");
    }
}

fn fixture(role: &str, cfg: &str, prefix: &str) -> Value {
    let o = Command::new(bin("fault-fixture"))
        .args(["--config", cfg, "--prefix", prefix, "--role", role])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// What came out of the consumer: samples, none bad, and its own rejected count.
fn clean_output(report: &Value, what: &str) {
    let seen = &report["seen"];
    println!("{what}: {report}");
    assert!(seen["samples"].as_u64().unwrap() > 100, "{what}: {seen}");
    assert_eq!(seen["bad"], 0, "{what}: non-finite or out of range output");
    assert!(seen["rejected"].as_u64().unwrap() >= 4, "{what}: {seen}");
}

/// The fixture as `role` against the real `consumer`, with `peer` (the third process the
/// consumer waits for): the fixture's report, and the consumer's exit code and log.
fn case(
    role: &str,
    consumer: &str,
    peer: &str,
    cfg: &str,
    prefix: &str,
    port: Option<&Path>,
) -> (Value, Option<i32>, String) {
    let c = spawn(consumer, cfg, prefix, port);
    let p = spawn(peer, cfg, prefix, None);
    let report = fixture(role, cfg, prefix);
    clean_output(&report, consumer);
    let (code, log) = finish(c);
    let _ = finish(p);
    (report, code, log)
}

#[test]
fn the_controller_rejects_bad_references() {
    let dir = scratch("fault-ref");
    let cfg = config(&dir, false);
    let prefix = format!("fref-{}", std::process::id());
    let (report, _, log) = case("reference", "controller", "plant-sim", &cfg, &prefix, None);
    // Bad contents are answered with the held torques (failed steps, exit 1), or, when the
    // period is answered from gains computed ahead, rejected right after the command, before
    // anything uses them; stale and repeated ones are not answered.
    every_kind_counted(rejected(&log, "references received"), &report["sent"], &log);
}

#[test]
fn the_controller_rejects_bad_states() {
    let dir = scratch("fault-state");
    let cfg = config(&dir, false);
    let prefix = format!("fstate-{}", std::process::id());
    let (report, code, log) = case("state", "controller", "reference-gen", &cfg, &prefix, None);
    assert_eq!(code, Some(0), "{log}");
    every_kind_counted(rejected(&log, "states lost"), &report["sent"], &log);
}

#[test]
fn plant_sim_rejects_bad_commands() {
    let dir = scratch("fault-cmd");
    let cfg = config(&dir, false);
    let prefix = format!("fcmd-{}", std::process::id());
    let (report, code, log) = case("command", "plant-sim", "reference-gen", &cfg, &prefix, None);
    assert_eq!(code, Some(0), "{log}");
    every_kind_counted(rejected(&log, "commands received"), &report["sent"], &log);
}

#[test]
fn nothing_bad_reaches_the_wire_from_bad_commands() {
    let dir = scratch("fault-wire");
    let cfg = config(&dir, true);
    let prefix = format!("fwire-{}", std::process::id());
    let link = dir.join("board.tty");
    let board = EmulatedBoard::start(BoardKind::Maestro, &link).unwrap();
    let port = Some(link.as_path());
    let (report, _, log) = case(
        "command",
        "servo-bridge",
        "reference-gen",
        &cfg,
        &prefix,
        port,
    );
    every_kind_counted(rejected(&log, "commands received"), &report["sent"], &log);
    let log = board.snapshot();
    let pulses: Vec<f64> = log
        .commands
        .iter()
        .flat_map(|(_, c)| [pulse_of(c, 0), pulse_of(c, 1)])
        .flatten()
        .collect();
    assert!(pulses.len() > 50, "{} pulses", pulses.len());
    assert!(
        pulses
            .iter()
            .all(|p| *p == 0.0 || (900.0..=2100.0).contains(p)),
        "a pulse out of range reached the wire"
    );
}
