//! The emulated board's servo model and `hand calibrate`, through the real binaries: a step's
//! horn positions in `board.csv` follow the documented speed limit, lag and deadband (checked
//! against an Euler integration of the model's definition), and `hand calibrate` recovers the
//! calibration line the emulated board was wired with, and its deadband.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::{bin, root, scratch};

/// `hand emulate-board` on `link`, logging channel 0, with `extra` arguments.
fn board(link: &Path, log: &Path, extra: &[&str]) -> Child {
    let child = Command::new(bin("hand"))
        .current_dir(root())
        .args(["emulate-board", "--channels", "0", "--link"])
        .arg(link)
        .arg("--log")
        .arg(log)
        .args(extra)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while std::fs::read_link(link).is_err() {
        assert!(start.elapsed() < Duration::from_secs(20), "no board");
        std::thread::sleep(Duration::from_millis(10));
    }
    child
}

fn stop(mut b: Child) {
    // SAFETY: SIGTERM to the child this test started.
    unsafe { libc::kill(b.id() as i32, libc::SIGTERM) };
    assert!(b.wait().unwrap().success());
}

fn servo(link: &Path, pulse: f64) {
    let o = Command::new(bin("hand"))
        .args(["servo", "--port"])
        .arg(link)
        .args(["--channel", "0", "--pulse", &pulse.to_string()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// (received_ns, pulse, horn) of channel 0 in board.csv.
fn rows(log: &Path) -> Vec<(u64, f64, Option<f64>)> {
    let text = std::fs::read_to_string(log).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("received_ns,channel,pulse_us,frame,horn_us")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[2].parse().unwrap(),
                f[4].parse().ok(),
            )
        })
        .collect()
}

/// The model's definition integrated by explicit Euler in 1 µs steps: speed 6000 µs/s, lag
/// 0.02 s, deadband ±2 µs (the defaults docs/servo-bridge.md documents).
fn euler(mut x: f64, target: f64, dt: f64) -> f64 {
    let (v, tau, db, h) = (6000.0, 0.02, 2.0, 1e-6);
    for _ in 0..(dt / h).round() as u64 {
        let e = target - x;
        if e.abs() > db {
            x += h * ((e - e.signum() * db) / tau).clamp(-v, v);
        }
    }
    x
}

#[test]
fn a_step_on_the_emulated_servo_has_its_documented_speed_lag_and_deadband() {
    let dir = scratch("servo-step");
    let (link, log) = (dir.join("b.tty"), dir.join("board.csv"));
    let b = board(&link, &log, &["--feedback-noise", "0"]);
    servo(&link, 1000.0);
    servo(&link, 2000.0);
    for _ in 0..12 {
        std::thread::sleep(Duration::from_millis(25));
        servo(&link, 2000.0);
    }
    stop(b);
    let r = rows(&log);
    assert_eq!(r[0].2, None, "no horn position before the first target");
    assert_eq!(r[1].2, Some(1000.0), "the first target places the horn");
    let t0 = r[1].0;
    let mut last = 1000.0;
    for (t, _, horn) in &r[2..] {
        let dt = (t - t0) as f64 * 1e-9;
        let (horn, want) = (horn.unwrap(), euler(1000.0, 2000.0, dt));
        assert!((horn - want).abs() < 0.05, "after {dt} s: {horn} vs {want}");
        assert!(horn >= last && horn <= 1998.0 + 1e-9, "{horn} after {last}");
        last = horn;
    }
    // Over 0.3 s after the step it has settled at the deadband's edge.
    assert!((last - 1998.0).abs() < 0.1, "{last}");

    // Ideal servos: the horn is on its last target.
    let log = dir.join("ideal.csv");
    let b = board(&link, &log, &["--ideal-servos"]);
    servo(&link, 1000.0);
    servo(&link, 2000.0);
    servo(&link, 1500.0);
    stop(b);
    let horns: Vec<Option<f64>> = rows(&log).iter().map(|r| r.2).collect();
    assert_eq!(horns, [None, Some(1000.0), Some(2000.0)]);
}

#[test]
fn hand_calibrate_recovers_the_emulated_line_and_deadband() {
    let dir = scratch("calibrate");
    let (link, log) = (dir.join("b.tty"), dir.join("board.csv"));
    let b = board(&link, &log, &["--feedback", "0=6:100:900"]);
    let pairs = dir.join("pairs.csv");
    let o = Command::new(bin("hand"))
        .args(["calibrate", "--port"])
        .arg(&link)
        .args(["--channel", "0", "--input", "6", "--steps", "12"])
        .args(["--settle", "0.15", "--out"])
        .arg(&pairs)
        .output()
        .unwrap();
    stop(b);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The printed table, parsed back as a channel of a configuration.
    let table = &out[out.find("[[servo.channels]]").unwrap()..];
    let v: toml::Value = toml::from_str(table).unwrap();
    let ch = &v["servo"]["channels"][0];
    assert_eq!(ch["channel"].as_integer(), Some(0));
    assert_eq!(ch["feedback"]["input"].as_integer(), Some(6));
    let at_min = ch["feedback"]["at_min"].as_float().unwrap();
    let at_max = ch["feedback"]["at_max"].as_float().unwrap();
    assert!((at_min - 100.0).abs() <= 1.0, "{out}");
    assert!((at_max - 900.0).abs() <= 9.0, "{out}");
    // The up and down sweeps differ by the servo's deadband (±2 µs).
    let dz: f64 = out
        .split("dead zone ±")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap();
    assert!((1.0..=3.0).contains(&dz), "{out}");
    assert_eq!(std::fs::read_to_string(&pairs).unwrap().lines().count(), 26);
    // The channel is released at the end.
    let last = std::fs::read_to_string(&log).unwrap();
    assert_eq!(last.lines().last().unwrap().split(',').nth(2), Some("0"));
}
