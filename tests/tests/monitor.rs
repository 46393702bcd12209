//! `hand monitor` in a pseudo-terminal against a live realtime run: it attaches, updates, and
//! exits cleanly on `q` with the terminal restored.

use std::io::{Read, Write};
use std::os::fd::{FromRawFd, OwnedFd};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use hand_tests::{bin, root, scratch};

/// A pseudo-terminal pair of 140×45 cells.
fn pty() -> (std::fs::File, OwnedFd) {
    let (mut master, mut slave) = (0, 0);
    let ws = libc::winsize {
        ws_row: 45,
        ws_col: 140,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    // SAFETY: openpty writes two descriptors we then own.
    let r = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            &ws,
        )
    };
    assert_eq!(r, 0, "openpty");
    // Close-on-exec: a process another test starts meanwhile must not inherit the terminal,
    // or its master would never see the end of the monitor's output.
    for fd in [master, slave] {
        // SAFETY: fcntl on descriptors we own.
        unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) };
    }
    // SAFETY: the descriptors are fresh and owned by nobody else.
    unsafe {
        (
            std::fs::File::from_raw_fd(master),
            OwnedFd::from_raw_fd(slave),
        )
    }
}

/// What the terminal shows now, from everything the program wrote (a vt100 emulator).
fn text(raw: &str) -> String {
    let mut parser = vt100::Parser::new(45, 140, 0);
    parser.process(raw.as_bytes());
    parser.screen().contents()
}

fn wait_for(screen: &Arc<Mutex<String>>, what: &str, guard: Duration) -> bool {
    wait_for_all(screen, &[what], guard)
}

/// Whether the terminal shows every one of `what` at once within `guard`.
fn wait_for_all(screen: &Arc<Mutex<String>>, what: &[&str], guard: Duration) -> bool {
    let start = Instant::now();
    while start.elapsed() < guard {
        let now = text(&screen.lock().unwrap());
        if what.iter().all(|w| now.contains(w)) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

/// Wait up to 10 s for `child` to end; its status (`why` if it does not).
fn ended(child: &mut std::process::Child, why: &str) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "{why}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A child killed when the test ends, passed or not.
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `hand monitor --prefix P --finger F` in a pseudo-terminal: the child, the terminal's master
/// side, everything it has shown so far, and the thread reading it.
fn start_monitor(
    prefix: &str,
    finger: &str,
) -> (
    std::process::Child,
    std::fs::File,
    Arc<Mutex<String>>,
    std::thread::JoinHandle<()>,
) {
    start_monitor_with(&["--prefix", prefix, "--finger", finger])
}

/// `hand monitor ARGS` in a pseudo-terminal.
fn start_monitor_with(
    args: &[&str],
) -> (
    std::process::Child,
    std::fs::File,
    Arc<Mutex<String>>,
    std::thread::JoinHandle<()>,
) {
    let (master, slave) = pty();
    let mut cmd = Command::new(bin("hand"));
    // SAFETY: prctl in the child before exec, async-signal-safe: the monitor is killed when
    // the test's thread ends, so a failed test leaves no monitor polling the CPUs of the next.
    unsafe {
        std::os::unix::process::CommandExt::pre_exec(&mut cmd, || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    let monitor = cmd
        .arg("monitor")
        .args(args)
        .stdin(Stdio::from(slave.try_clone().unwrap()))
        .stdout(Stdio::from(slave.try_clone().unwrap()))
        .stderr(Stdio::from(slave))
        .env("TERM", "xterm-256color")
        .spawn()
        .unwrap();
    let screen = Arc::new(Mutex::new(String::new()));
    let reader = {
        let screen = screen.clone();
        let mut m = master.try_clone().unwrap();
        std::thread::spawn(move || {
            let mut buf = [0u8; 8192];
            while let Ok(n) = m.read(&mut buf) {
                if n == 0 {
                    break;
                }
                screen
                    .lock()
                    .unwrap()
                    .push_str(&String::from_utf8_lossy(&buf[..n]));
            }
        })
    };
    (monitor, master, screen, reader)
}

/// A realtime `hand sim` of `cfg` on `prefix` into `out`, its output discarded.
fn realtime_sim(prefix: &str, cfg: &std::path::Path, out: &std::path::Path) -> std::process::Child {
    Command::new(bin("hand"))
        .current_dir(root())
        .args(["sim", "--mode", "realtime", "--prefix", prefix, "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn monitor_follows_a_live_run_and_quits_cleanly() {
    let dir = scratch("monitor");
    let prefix = format!("mon-{}", std::process::id());
    let cfg = dir.join("c.toml");
    let six = std::fs::read_to_string(root().join("configs/thumb-sine-preview.toml"))
        .unwrap()
        .replace("duration = 10.0", "duration = 6.0");
    std::fs::write(&cfg, six).unwrap();
    let (mut monitor, mut master, screen, reader) = start_monitor(&prefix, "thumb");
    // Started before the set: it waits.
    assert!(
        wait_for(
            &screen,
            "waiting for the process set",
            Duration::from_secs(10)
        ),
        "monitor did not start: {:?}",
        screen.lock().unwrap().chars().take(600).collect::<String>()
    );
    let mut sim = realtime_sim(&prefix, &cfg, &dir.join("run"));
    // Attached and updating: every process alive, time advancing past 1 s.
    assert!(
        wait_for(&screen, "● controller", Duration::from_secs(20)),
        "monitor never saw the controller"
    );
    assert!(
        wait_for(&screen, "t = 1.", Duration::from_secs(20)),
        "monitor did not update"
    );
    assert!(sim.wait().unwrap().success());
    // The set is gone: the monitor survives and waits again. (The terminal's whole output is
    // kept: the monitor redraws only the cells that change, so a screen rebuilt from part of it
    // would miss the ones that did not.)
    assert!(
        wait_for(
            &screen,
            "waiting for the process set",
            Duration::from_secs(10)
        ),
        "monitor did not let go"
    );
    // A restarted set, now in lockstep: the monitor attaches again and imposes nothing on it.
    // The whole 10 s, event wake-up, measured schedule: about a second, as long as a monitor
    // that tries to attach every 250 ms needs (lockstep's defaults, spin and predicted, run the
    // 10 s in 0.4 s and can be over before it does).
    let long = root().join("configs/thumb-sine-preview.toml");
    let again = Command::new(bin("hand"))
        .current_dir(root())
        .args([
            "sim",
            "--wake",
            "event",
            "--schedule",
            "measured",
            "--mode",
            "lockstep",
            "--prefix",
            &prefix,
            "--config",
            long.to_str().unwrap(),
            "--out",
        ])
        .arg(dir.join("run2"))
        .output()
        .unwrap();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert!(
        wait_for(&screen, "t = 10.00", Duration::from_secs(10)),
        "monitor did not follow the restarted set: {}",
        text(&screen.lock().unwrap())
    );
    master.write_all(b"q").unwrap();
    let status = ended(&mut monitor, "monitor did not quit on q");
    assert!(status.success(), "monitor exit: {status}");
    drop(master);
    let _ = reader.join();
    // Alternate screen left and cursor shown again: the terminal is restored.
    let out = screen.lock().unwrap().clone();
    assert!(out.contains("\x1b[?1049l"), "alternate screen not left");
    assert!(
        shared::ipc::services_under(&prefix).unwrap().is_empty(),
        "services left behind"
    );
}

#[test]
fn monitor_switches_between_the_fingers_of_a_hand() {
    let dir = scratch("monitor-hand");
    let prefix = format!("monh-{}", std::process::id());
    let cfg = dir.join("two.toml");
    std::fs::write(
        &cfg,
        "[[finger]]\npreset = \"thumb\"\n[[finger]]\npreset = \"index\"\n[reference]\nkind = \"sine\"\n[run]\nduration = 8.0\n",
    )
    .unwrap();
    let (mut monitor, mut master, screen, reader) = start_monitor(&prefix, "thumb");
    let mut sim = realtime_sim(&prefix, &cfg, &dir.join("run"));
    // The hand's fingers are listed, the thumb watched; Tab moves to the index, which updates.
    assert!(
        wait_for(&screen, "fingers: [thumb] index", Duration::from_secs(20)),
        "no finger list: {}",
        text(&screen.lock().unwrap())
    );
    master.write_all(b"\t").unwrap();
    assert!(
        wait_for(&screen, "fingers: thumb [index]", Duration::from_secs(10)),
        "Tab did not switch: {}",
        text(&screen.lock().unwrap())
    );
    assert!(wait_for(&screen, "● controller", Duration::from_secs(10)));
    assert!(wait_for(
        &screen,
        &format!("{prefix}/index"),
        Duration::from_secs(5)
    ));
    master.write_all(b"q").unwrap();
    let start = Instant::now();
    while monitor.try_wait().unwrap().is_none() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "monitor did not quit on q"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(sim.wait().unwrap().success());
    drop(master);
    let _ = reader.join();
}

#[test]
fn a_remote_monitor_shows_a_hand_through_its_gateway() {
    use hand_tests::gw::{free_port, gateway, listen_on, stop};
    let dir = scratch("monitor-remote");
    let prefix = format!("monr-{}", std::process::id());
    let cfg = dir.join("two.toml");
    std::fs::write(
        &cfg,
        "[[finger]]\npreset = \"thumb\"\n[[finger]]\npreset = \"index\"\n[reference]\nkind = \"sine\"\n[run]\nduration = 15.0\n",
    )
    .unwrap();
    let port = free_port();
    let listen = listen_on(port);
    let (gw, lines) = gateway(&["--prefix", &prefix, "--listen", &listen]);
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let (monitor, mut master, screen, reader) =
        start_monitor_with(&["--prefix", &prefix, "--zenoh", &endpoint]);
    let mut monitor = KillOnDrop(monitor);
    assert!(
        wait_for(&screen, "[zenoh tcp/", Duration::from_secs(10)),
        "remote monitor did not start: {}",
        text(&screen.lock().unwrap())
    );
    let mut sim = KillOnDrop(realtime_sim(&prefix, &cfg, &dir.join("run")));
    // The hand's fingers come from the gateway's liveliness tokens, and every process is
    // alive; Tab moves to the index.
    let live = ["fingers: [thumb] index", "● controller", "● plant"];
    assert!(
        wait_for_all(&screen, &live, Duration::from_secs(20)),
        "not all of {live:?} in {}",
        text(&screen.lock().unwrap())
    );
    master.write_all(b"\t").unwrap();
    assert!(
        wait_for(&screen, "fingers: thumb [index]", Duration::from_secs(10)),
        "Tab did not switch: {}",
        text(&screen.lock().unwrap())
    );
    assert!(sim.0.wait().unwrap().success());
    // The index was followed to the end of the run; then the set stopped and its processes'
    // tokens are gone.
    let end = [
        format!("{prefix}/index"),
        "t = 15.00".into(),
        "○ controller".into(),
    ];
    let end: Vec<&str> = end.iter().map(String::as_str).collect();
    assert!(
        wait_for_all(&screen, &end, Duration::from_secs(20)),
        "not all of {end:?} in {}",
        text(&screen.lock().unwrap())
    );
    master.write_all(b"q").unwrap();
    let start = Instant::now();
    while monitor.0.try_wait().unwrap().is_none() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "monitor did not quit on q"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(master);
    let _ = reader.join();
    let (ok, log) = stop(gw, &lines);
    assert!(ok, "{log}");
}

#[test]
fn a_sigterm_ends_the_monitor_with_its_terminal_restored() {
    let prefix = format!("mst-{}", std::process::id());
    let (mut monitor, master, screen, reader) = start_monitor(&prefix, "thumb");
    assert!(
        wait_for(
            &screen,
            "waiting for the process set",
            Duration::from_secs(10)
        ),
        "monitor did not start"
    );
    // SAFETY: kill(2) on the child this test started.
    unsafe { libc::kill(monitor.id() as i32, libc::SIGTERM) };
    let status = ended(&mut monitor, "monitor did not end on SIGTERM");
    drop(master);
    let _ = reader.join();
    let out = screen.lock().unwrap().clone();
    assert!(out.contains("\x1b[?1049l"), "SIGTERM left the terminal raw");
    assert!(status.code().is_some(), "killed by the signal: {status}");
}
