//! The servo bridge through the real binary on an emulated board behind a pseudo-terminal:
//! tracking through the twin, stale commands → hold → release, non-finite commands never reach
//! the wire, a port that drops off the line and comes back, SIGTERM → safe state, a missing port.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::{bin, config_copy as config, root, scratch};
use servo_bridge::emulator::{pulse_of, BoardKind, EmulatedBoard};
use servo_bridge::protocol::BoardCommand;
use shared::ipc::{self, Bus, Inlet, Outlet, Stream};
use shared::msg::{CommandSample, ReferenceSample, StateSample};

/// The realtime runs here do not share the two cores with each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn hand_run(dir: &Path, cfg: &str, mode: &str, out: &Path) -> String {
    hand_tests::tolerate_untracked(cfg);
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args(["run", "--emulated-board", "--mode", mode])
        .args([
            "--prefix",
            &format!("run-{mode}-{}", std::process::id()),
            "--config",
            cfg,
            "--out",
        ])
        .arg(out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    println!("{stdout}{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "hand run in {}", dir.display());
    stdout
}

fn channel0(out: &Path) -> Vec<f64> {
    std::fs::read_to_string(out.join("board.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("0"))
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn hand_run_on_the_emulated_board_tracks_like_the_simulation() {
    let _g = serial();
    let dir = scratch("servo-run");
    let cfg = config(&dir, "thumb-sine-preview", 10.0);
    // Lockstep: the twin tracks exactly like the simulation, bit for bit.
    let lock = dir.join("lockstep");
    let stdout = hand_run(&dir, &cfg, "lockstep", &lock);
    let inproc = dir.join("inproc");
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args(["sim", "--in-process", "--config", &cfg, "--out"])
        .arg(&inproc)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert_eq!(
        std::fs::read(lock.join("trajectory.csv")).unwrap(),
        std::fs::read(inproc.join("trajectory.csv")).unwrap(),
        "the twin's trajectory is the simulation's"
    );
    assert!(stdout.contains("last pulses 0: 0 µs, 1: 0 µs"), "{stdout}");
    // Realtime, the thumb sine for 10 s end to end: the state is the twin's, marked estimated;
    // about 50 frames a second reached the board inside the servo's range; the run ends released.
    // (Its tracking error depends on this machine's scheduling and is reported, not asserted.)
    let rt = dir.join("realtime");
    let stdout = hand_run(&dir, &cfg, "realtime", &rt);
    let states = std::fs::read_to_string(rt.join("state.csv")).unwrap();
    assert!(states
        .lines()
        .skip(1)
        .all(|l| l.split(',').nth(5) == Some("estimated")));
    let ch0 = channel0(&rt);
    assert!(ch0.len() >= 400, "{} frames", ch0.len());
    assert_eq!(*ch0.last().unwrap(), 0.0, "released at the end");
    assert!(ch0[..ch0.len() - 1]
        .iter()
        .all(|p| (900.0..=2100.0).contains(p)));
    assert!(stdout.contains("last pulses 0: 0 µs, 1: 0 µs"), "{stdout}");
    // The summary says how long the outputs tracked and were safe (the last frame is safe).
    assert!(stdout.contains("servo outputs: track"), "{stdout}");
    let summary = hand_tests::summary(&rt);
    let o = &summary["servo_outputs"];
    assert!(o["track_s"].as_f64().unwrap() > 5.0, "{o}");
    assert!(o["safe_s"].as_f64().unwrap() > 0.0, "{o}");
    assert!(o["frames"].as_u64().unwrap() as usize >= ch0.len(), "{o}");
    // The servo stream records every frame the bridge wrote: channel 0's pulses, as the Maestro
    // carries them (quarter microseconds), are exactly what the board decoded, in order.
    let servo = std::fs::read_to_string(rt.join("servo.csv")).unwrap();
    let mut lines = servo.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        head,
        [
            "seq",
            "published_ns",
            "recorded_ns",
            "frame",
            "k",
            "output",
            "write_started_ns",
            "write_done_ns",
            "serial_failures",
            "ch0_us",
            "ch1_us",
            "ch0_excess_us",
            "ch1_excess_us"
        ]
    );
    let frames: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let wire: Vec<f64> = frames
        .iter()
        .filter(|f| f[7] != "0")
        .map(|f| (f[9].parse::<f64>().unwrap() * 4.0).round() / 4.0)
        .collect();
    assert_eq!(wire, ch0, "servo.csv and the board agree frame by frame");
    assert_eq!(
        frames.last().unwrap()[5],
        "safe",
        "the last frame is the safe one"
    );
    for f in &frames {
        assert!(f[7].parse::<u64>().unwrap() >= f[6].parse::<u64>().unwrap());
    }
    let s = hand_tests::summary(&rt);
    let serial = s["latency"]
        .as_array()
        .unwrap()
        .iter()
        .find(|st| st["stage"] == "bridge serial write")
        .expect("the serial write stage is reported");
    assert_eq!(serial["count"], wire.len() as u64);
    assert_eq!(s["streams"][3]["sent"], frames.len() as u64);
    assert_eq!(
        s["streams"][0]["sent"], 10_001,
        "reference-gen published every period"
    );
}

#[test]
fn feedback_servos_replace_the_twin_by_measurements() {
    let _g = serial();
    let dir = scratch("servo-feedback");
    let cfg = config(&dir, "thumb-sine-feedback", 2.0);
    let out = dir.join("run");
    hand_run(&dir, &cfg, "realtime", &out);
    // About one measured state per servo frame (50 Hz), the rest the twin's estimate.
    let states = std::fs::read_to_string(out.join("state.csv")).unwrap();
    let sources: Vec<&str> = states
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(5).unwrap())
        .collect();
    let measured = sources.iter().filter(|s| **s == "measured").count();
    assert!(measured >= 50, "{measured} measured states in 2 s");
    assert!(sources
        .iter()
        .all(|s| *s == "estimated" || *s == "measured"));
    assert!(
        measured < sources.len() / 10,
        "measurements come at the frame rate, not the control rate"
    );
}

/// Pulses of channel 0 the board received in [from, to) (CLOCK_MONOTONIC ns).
fn pulses(board: &EmulatedBoard, from: u64, to: u64) -> Vec<f64> {
    board
        .snapshot()
        .commands
        .iter()
        .filter(|(t, _)| *t >= from && *t < to)
        .filter_map(|(_, c)| pulse_of(c, 0))
        .collect()
}

#[test]
fn fail_safe_on_the_wire() {
    let _g = serial();
    let dir = scratch("servo-failsafe");
    let prefix = format!("fs-{}", std::process::id());
    let cfg = config(&dir, "thumb-sine-preview", 100.0);
    // Two Futaba S3114 channels with Maestro speed and acceleration limits.
    let mut text = std::fs::read_to_string(&cfg).unwrap();
    for ch in 0..2 {
        let w = if ch == 0 { "[1.0, 0.0]" } else { "[0.0, 1.0]" };
        text += &format!(
            "\n[[servo.channels]]\nchannel = {ch}\nweights = {w}\ngain = 573.0\nneutral = 1520.0\nmin = 900.0\nmax = 2100.0\nrate_limit = 6000.0\nspeed = 20\nacceleration = 4\n"
        );
    }
    std::fs::write(&cfg, text).unwrap();
    let link = dir.join("board.tty");
    let board = EmulatedBoard::start(BoardKind::Maestro, &link).unwrap();
    // This test plays reference-gen and controller.
    // The same shape (joints, period) as the bridge's configuration: the services carry it.
    let loaded = shared::config::load(std::path::Path::new(&cfg)).unwrap();
    let bus = Bus {
        prefix: prefix.clone(),
        lossless: false,
        ..Bus::of(&loaded)
    };
    let (node, _) = ipc::named_node("test-controller").unwrap();
    let states = Inlet::<StateSample>::open(&node, &bus, Stream::State, 1).unwrap();
    let mut refs = Outlet::<ReferenceSample>::open(&node, &bus, Stream::Reference).unwrap();
    let mut cmds = Outlet::<CommandSample>::open(&node, &bus, Stream::Command).unwrap();
    refs.publish(|r| r.k = 0).unwrap();
    let mut bridge = Command::new(bin("servo-bridge"))
        .args([
            "--config",
            &cfg,
            "--prefix",
            &prefix,
            "--mode",
            "realtime",
            "--port",
            link.to_str().unwrap(),
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while states.publishers() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "bridge did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut k = 0u64;
    let mut send = |tau: f64, dur: Duration| {
        let end = Instant::now() + dur;
        while Instant::now() < end {
            cmds.publish(|c| {
                c.k = k;
                c.joints = 2;
                c.tau = [tau, tau, 0.0, 0.0];
            })
            .unwrap();
            k += 1;
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    // Finite commands: zero torque, so the twin falls under gravity and the pulses move.
    send(0.0, Duration::from_millis(500));
    let t_nan = shared::clock::monotonic_ns();
    let moving = pulses(&board, 0, t_nan);
    assert!(
        moving.len() >= 15,
        "frames while tracking: {}",
        moving.len()
    );
    assert!(moving.first() != moving.last(), "the twin moved");
    // Non-finite commands: rejected, the outputs hold; nothing non-finite or out of range is sent.
    send(f64::NAN, Duration::from_millis(300));
    send(f64::INFINITY, Duration::from_millis(100));
    let t_quiet = shared::clock::monotonic_ns();
    let held = pulses(&board, t_nan + 40_000_000, t_quiet);
    assert!(held.len() >= 10);
    assert!(held.windows(2).all(|w| w[0] == w[1]), "held: {held:?}");
    assert!(held.iter().all(|p| (900.0..=2100.0).contains(p)));
    // Silence: a rejected command is no command, so the last finite one (at t_nan) ages: hold
    // for the timeout, release after `servo.silence` (1 s).
    std::thread::sleep(Duration::from_millis(1600));
    let t_after = shared::clock::monotonic_ns();
    let holding = pulses(&board, t_nan + 50_000_000, t_nan + 900_000_000);
    assert!(
        holding.iter().all(|p| *p == *held.last().unwrap()),
        "hold during the silence"
    );
    let released = pulses(&board, t_nan + 1_100_000_000, t_after);
    assert!(
        !released.is_empty() && released.iter().all(|p| *p == 0.0),
        "released: {released:?}"
    );
    // The port drops off the line for 0.6 s and comes back: retried, reported, recovered.
    board.set_online(false);
    std::thread::sleep(Duration::from_millis(600));
    board.set_online(true);
    std::thread::sleep(Duration::from_millis(1500));
    let t_back = shared::clock::monotonic_ns();
    if pulses(&board, t_back - 500_000_000, t_back).is_empty() {
        let _ = bridge.kill();
        let mut err = String::new();
        std::io::Read::read_to_string(bridge.stderr.as_mut().unwrap(), &mut err).unwrap();
        panic!("no frames after the port came back: {err}");
    }
    // SIGTERM: the bridge ends in the safe state and exits 0.
    unsafe { libc::kill(bridge.id() as i32, libc::SIGTERM) };
    let status = bridge.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(bridge.stderr.as_mut().unwrap(), &mut err).unwrap();
    println!("{err}");
    assert!(status.success(), "{status}");
    assert_eq!(board.snapshot().last_pulse(0), Some(0.0));
    assert!(
        err.contains("a command sample was rejected: a non-finite number")
            && !err.contains(" 0 non-finite"),
        "the bad commands are reported: {err}"
    );
    assert_eq!(
        err.matches("failed (").count(),
        1,
        "one report per outage: {err}"
    );
    assert!(err.contains("is back"), "{err}");
    assert!(
        err.contains("Track → Hold") && err.contains("Hold → Silent"),
        "{err}"
    );
    // Speed and acceleration were sent when the port opened and again after it came back.
    let log = board.snapshot();
    let speeds = log
        .commands
        .iter()
        .filter(|(_, c)| {
            matches!(
                c,
                BoardCommand::SetSpeed {
                    channel: 0,
                    value: 20
                }
            )
        })
        .count();
    let accels = log
        .commands
        .iter()
        .filter(|(_, c)| {
            matches!(
                c,
                BoardCommand::SetAcceleration {
                    channel: 1,
                    value: 4
                }
            )
        })
        .count();
    let cfg_cmds: Vec<String> = log
        .commands
        .iter()
        .filter(|(_, c)| {
            matches!(
                c,
                BoardCommand::SetSpeed { .. } | BoardCommand::SetAcceleration { .. }
            )
        })
        .map(|(t, c)| format!("{t} {c:?}"))
        .collect();
    assert!(
        speeds >= 1 && accels >= 1,
        "settings at start: {cfg_cmds:?}, garbage {}",
        log.garbage
    );
    assert!(log
        .commands
        .iter()
        .any(|(_, c)| *c == BoardCommand::GetErrors));
    assert_eq!(log.garbage, 0);
    drop(cmds);
}

#[test]
fn a_killed_controller_leaves_the_servos_released() {
    let _g = serial();
    let dir = scratch("servo-kill");
    let prefix = format!("sk-{}", std::process::id());
    let cfg = config(&dir, "thumb-sine-preview", 60.0);
    let out = dir.join("run");
    let run = Command::new(bin("hand"))
        .current_dir(root())
        .args([
            "run",
            "--emulated-board",
            "--prefix",
            &prefix,
            "--config",
            &cfg,
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Find the controller of this run and kill it after a second of running.
    let controller = hand_tests::wait_for_process("controller", &prefix);
    std::thread::sleep(Duration::from_secs(1));
    unsafe { libc::kill(controller, libc::SIGKILL) };
    let o = run.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    println!("{stdout}{stderr}");
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr.contains("controller killed by signal 9"), "{stderr}");
    assert!(stderr.contains("stopped with outputs released"), "{stderr}");
    assert!(
        stdout.contains("last pulses 0: 0 µs, 1: 0 µs"),
        "safe state on the wire: {stdout}"
    );
}

#[test]
fn hand_servo_refuses_channels_inputs_and_bauds_the_board_lacks() {
    for bad in [
        &["--channel", "132", "--pulse", "1500"][..],
        &["--board", "ssc32", "--channel", "32", "--pulse", "1500"][..],
        &["--read", "12"][..],
        &["--channel", "0", "--pulse", "1500", "--baud", "7"][..],
    ] {
        let o = Command::new(bin("hand"))
            .args(["servo", "--port", "/dev/null"])
            .args(bad)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
    }
}

#[test]
fn a_missing_port_is_exit_2_naming_it() {
    let dir = scratch("servo-noport");
    let cfg = config(&dir, "thumb-sine-preview", 1.0);
    let o = Command::new(bin("servo-bridge"))
        .args(["--config", &cfg, "--port", "/dev/ttyNOPE42"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("/dev/ttyNOPE42"), "{err}");
    // Through `hand run`: no port configured, or one that does not exist, is exit 2 before
    // anything starts, and leaves no run directory behind.
    let o = Command::new(bin("hand"))
        .current_dir(&dir)
        .args(["run", "--config", &cfg])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("servo.port"));
    let o = Command::new(bin("hand"))
        .current_dir(&dir)
        .args(["run", "--config", &cfg, "--port", "/dev/ttyNOPE42"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/dev/ttyNOPE42"));
    assert!(
        !dir.join("runs").exists(),
        "a run that cannot start writes nothing"
    );
    // A port that exists but is no serial line (a file, /dev/null): `hand run` refuses it
    // before anything starts (exit 2, naming it) and leaves no run directory.
    let not_serial = dir.join("not-a-tty");
    std::fs::write(&not_serial, b"").unwrap();
    for port in [not_serial.as_path(), Path::new("/dev/null")] {
        let o = Command::new(bin("hand"))
            .current_dir(&dir)
            .args(["run", "--config", &cfg, "--prefix"])
            .arg(format!("noport-{}", std::process::id()))
            .arg("--port")
            .arg(port)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(&port.display().to_string()), "{err}");
        assert!(
            !dir.join("runs").exists(),
            "{}: a run directory",
            port.display()
        );
    }
    let o = Command::new(bin("hand"))
        .args([
            "servo",
            "--port",
            "/dev/ttyNOPE42",
            "--channel",
            "0",
            "--pulse",
            "1500",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// `hand record` started before a bridge set that is started process by process, as unit
/// files would start it (no `hand` creating the services first): every stream from its first
/// sample, the bridge's frames too (the bridge opens that stream after the others, before its
/// first state).
#[test]
fn record_of_a_bridge_set_has_every_stream_from_its_first_sample() {
    let _g = serial();
    let dir = scratch("record-bridge");
    let cfg = config(&dir, "thumb-sine-preview", 2.0);
    let prefix = format!("recb{}", std::process::id());
    let tty = dir.join("tty");
    let mut board = Command::new(bin("hand"))
        .args(["emulate-board", "--link"])
        .arg(&tty)
        .arg("--log")
        .arg(dir.join("board.csv"))
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while std::fs::read_link(&tty).is_err() {
        assert!(start.elapsed() < Duration::from_secs(20), "no board");
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = dir.join("rec");
    let mut record = Command::new(bin("hand"))
        .current_dir(root())
        .args(["record", "--prefix", &prefix, "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(record.stdout.take().unwrap()));
    let first = lines.next().unwrap().unwrap();
    assert!(first.starts_with("waiting for a set on"), "{first}");
    let rest =
        std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>().join("\n"));
    let common = [
        "--config", &cfg, "--prefix", &prefix, "--mode", "realtime", "--linger", "0",
    ];
    let set: Vec<_> = ["servo-bridge", "controller", "reference-gen"]
        .iter()
        .map(|p| {
            let mut c = Command::new(bin(p));
            c.args(common).stderr(Stdio::null());
            if *p == "servo-bridge" {
                c.arg("--port").arg(&tty);
            }
            c.spawn().unwrap()
        })
        .collect();
    for mut p in set {
        assert!(p.wait().unwrap().success());
    }
    let o = record.wait_with_output().unwrap();
    let stdout = rest.join().unwrap();
    // SAFETY: SIGTERM to the child this test started.
    unsafe { libc::kill(board.id() as i32, libc::SIGTERM) };
    let _ = board.wait();
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in ["reference.csv", "state.csv", "command.csv", "servo.csv"] {
        let text = std::fs::read_to_string(out.join(f)).unwrap_or_default();
        let seq = text.lines().nth(1).and_then(|l| l.split(',').next());
        assert_eq!(
            seq,
            Some("0"),
            "{f} does not start at the stream's first sample: {stdout}"
        );
    }
}
