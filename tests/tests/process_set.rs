//! The process set through the real binaries: reference-gen, controller and plant-sim over
//! iceoryx2, started and supervised by `hand sim`. Each test has its own service prefix; the
//! tests take a lock so that two process sets never share the two cores.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use hand_tests::{bin, root, scratch, summary};

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn prefix(tag: &str) -> String {
    format!("t-{tag}-{}", std::process::id())
}

/// A copy of a shipped configuration with its run length changed.
fn config(dir: &Path, name: &str, duration: f64) -> PathBuf {
    let text = std::fs::read_to_string(root().join("configs").join(format!("{name}.toml")))
        .unwrap()
        .replace("duration = 10.0", &format!("duration = {duration:?}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn hand(args: &[&str]) -> Command {
    let mut c = Command::new(bin("hand"));
    c.current_dir(root()).args(args);
    c
}

fn run(c: &mut Command) -> Output {
    let o = c.output().unwrap();
    println!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Processes whose command line mentions `needle` (our prefix or run directory).
fn processes_with(needle: &str) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == std::process::id() {
            continue;
        }
        if let Ok(cmd) = std::fs::read(entry.path().join("cmdline")) {
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            if cmd.contains(needle) {
                out.push((pid, cmd));
            }
        }
    }
    out
}

fn no_stale_resources(prefix: &str) {
    let left = shared::ipc::services_under(prefix).unwrap();
    assert!(left.is_empty(), "services left behind: {left:?}");
    assert_eq!(
        shared::ipc::dead_nodes().unwrap(),
        0,
        "dead nodes left behind"
    );
    assert!(
        processes_with(prefix).is_empty(),
        "processes left: {:?}",
        processes_with(prefix)
    );
}

/// Wait for a child with a generous hang guard (not a timing assertion).
fn wait_with_guard(child: &mut Child, guard: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        if start.elapsed() > guard {
            let _ = child.kill();
            panic!("hand did not exit within {guard:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn lockstep_processes_equal_in_process_bit_for_bit() {
    let _g = serial();
    let dir = scratch("bitexact");
    let p = prefix("bitexact");
    for name in ["index-cubic-preview", "thumb-sine"] {
        let cfg = config(&dir, name, 3.0);
        let cfg = cfg.to_str().unwrap();
        let inproc = dir.join(format!("{name}-inproc"));
        let a = dir.join(format!("{name}-a"));
        let b = dir.join(format!("{name}-b"));
        assert!(
            run(hand(&["sim", "--in-process", "--config", cfg, "--out"]).arg(&inproc))
                .status
                .success()
        );
        assert!(run(hand(&[
            "sim", "--mode", "lockstep", "--prefix", &p, "--config", cfg, "--out"
        ])
        .arg(&a))
        .status
        .success());
        // The second run polls (hybrid wake-up has no schedule in lockstep): the wake-up
        // strategy changes nothing in the result.
        assert!(run(
            hand(&["sim", "--prefix", &p, "--wake", "hybrid", "--config", cfg, "--out"]).arg(&b)
        )
        .status
        .success());
        let reference = std::fs::read(inproc.join("trajectory.csv")).unwrap();
        assert_eq!(
            reference,
            std::fs::read(a.join("trajectory.csv")).unwrap(),
            "{name}: processes ≠ in-process"
        );
        assert_eq!(
            reference,
            std::fs::read(b.join("trajectory.csv")).unwrap(),
            "{name}: two lockstep runs differ"
        );
        // Nothing lost in lockstep, on any stream, by anyone.
        let s = summary(&a);
        assert_eq!(s["missing_periods"], 0);
        for st in s["streams"].as_array().unwrap() {
            assert_eq!(st["sent"], 3001, "{st}");
            assert_eq!(st["received"], 3001, "{st}");
            assert_eq!(st["lost"], 0, "{st}");
            assert_eq!(st["lost_by_consumer"], 0, "{st}");
            assert_eq!(st["rejected_by_consumer"], 0, "{st}");
        }
        // One CSV per stream with every sample.
        for stream in ["reference", "state", "command"] {
            let text = std::fs::read_to_string(a.join(format!("{stream}.csv"))).unwrap();
            assert_eq!(text.lines().count(), 3002, "{stream}.csv");
        }
        for file in ["reference", "state", "command", "trajectory"] {
            hand_tests::assert_columns_have_one_type(&a.join(format!("{file}.csv")));
        }
    }
    no_stale_resources(&p);
}

/// `hand sim` in realtime mode with a wake-up strategy.
fn realtime_sim(prefix: &str, cfg: &Path, wake: &str, out: &Path) -> Output {
    run(hand(&[
        "sim",
        "--mode",
        "realtime",
        "--wake",
        wake,
        "--prefix",
        prefix,
        "--config",
        cfg.to_str().unwrap(),
        "--out",
    ])
    .arg(out))
}

/// The k column of a recorded stream.
fn periods(file: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(file).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|c| *c == "k").unwrap();
    lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
}

/// The set's start-up loses nothing: with SCHED_FIFO and locked memory (where granted), hybrid
/// and event wake-up, the first reference is answered and the first periods are all recorded.
/// (The losses this guards against were intermittent: the first references overwritten in the
/// controller's buffer of one while its first receive mapped memory, or a stall of tens of
/// milliseconds after a spinning start-up; docs/benchmarks.md.) Spin is left out: three
/// processes polling at SCHED_FIFO on a machine of two CPUs is the configuration `hand` warns
/// against, as the kernel's fair server then stops them for tens of milliseconds at any time.
#[test]
fn no_period_is_lost_at_start_up() {
    let _g = serial();
    let dir = scratch("start-up");
    let p = prefix("start-up");
    let text = std::fs::read_to_string(config(&dir, "thumb-sine-preview", 0.1))
        .unwrap()
        .replace("period = 0.001", "period = 0.002")
        + "\n[realtime]\npriority = 10\nlock_memory = true\n";
    let cfg = dir.join("start-up.toml");
    std::fs::write(&cfg, text).unwrap();
    for wake in ["hybrid", "event"] {
        // A loss at start-up is the set's own, in every run. A machine that stalls (this VM's
        // hypervisor woke 1 ms sleeps of SCHED_FIFO threads 0.4–0.6 ms late at p90 on one day)
        // loses periods anywhere in a run: only a run that kept every period after its start
        // can tell a start-up loss. Of up to five runs, one such run must have its first
        // periods, and two such runs without them fail; runs that lost periods throughout
        // cannot judge (printed).
        let mut seen = Vec::new();
        let (mut kept, mut lost) = (false, 0);
        for run in 0..5 {
            let out = dir.join(format!("{wake}-{run}"));
            let o = realtime_sim(&p, &cfg, wake, &out);
            assert!(o.status.success(), "{wake}");
            let commands = periods(&out.join("command.csv"));
            let states = periods(&out.join("state.csv"));
            let whole = |k: u64| commands.contains(&k) && states.contains(&(k + 1));
            let (first, rest) = ((0..5u64).all(whole), (10..50u64).all(whole));
            seen.push((commands, states));
            kept = rest && first;
            lost += usize::from(rest && !first);
            if kept || lost == 2 {
                break;
            }
        }
        assert!(
            kept || lost == 0,
            "{wake}: periods 0 to 4 lack a command or the state after it in {lost} run(s) that \
             kept every period from 10 on, and in no run they all came (commands, states): {seen:?}"
        );
        if !kept {
            println!("{wake}: every run lost periods after its start; not judged: {seen:?}");
        }
    }
}

#[test]
fn realtime_reports_losses_and_misses() {
    let _g = serial();
    let dir = scratch("realtime");
    let p = prefix("realtime");
    let cfg = config(&dir, "thumb-sine-preview", 10.0);
    let out = dir.join("run");
    let o = realtime_sim(&p, &cfg, "event", &out);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("deadline misses") && text.contains("lost"),
        "{text}"
    );
    let s = summary(&out);
    assert_eq!(s["mode"], "realtime");
    let streams = s["streams"].as_array().unwrap();
    assert_eq!(streams.len(), 3);
    // Reference-gen keeps its clock: every period is published.
    assert_eq!(streams[0]["sent"], 10_001);
    for st in streams {
        for key in [
            "sent",
            "received",
            "lost",
            "lost_by_consumer",
            "rejected_by_consumer",
            "deadline_misses",
        ] {
            assert!(st[key].is_u64(), "{key} missing in {st}");
        }
    }
    // The hybrid wake-up (sleep to the margin, then poll) runs the same chain.
    let cfg = config(&dir, "thumb-sine-preview", 3.0);
    let out = dir.join("hybrid");
    let o = realtime_sim(&p, &cfg, "hybrid", &out);
    assert!(o.status.success());
    let s = summary(&out);
    assert_eq!(s["streams"][0]["sent"], 3001);
    let recorded = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(recorded.contains("wake = \"hybrid\""), "{recorded}");
    let stages: Vec<&str> = s["latency"]
        .as_array()
        .unwrap()
        .iter()
        .map(|st| st["stage"].as_str().unwrap())
        .collect();
    assert!(stages.contains(&"end to end"), "{stages:?}");
    // Every deadline a quarter period before a whole millisecond, where the kernel's ticks
    // fall (docs/architecture.md §3, "Deadlines against the tick").
    let refs = std::fs::read_to_string(out.join("reference.csv")).unwrap();
    let mut rows = refs.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let col = header.iter().position(|c| *c == "scheduled_ns").unwrap();
    let phases: std::collections::BTreeSet<u64> = rows
        .map(|l| l.split(',').nth(col).unwrap().parse::<u64>().unwrap() % 1_000_000)
        .collect();
    assert_eq!(phases.into_iter().collect::<Vec<_>>(), [750_000]);
    no_stale_resources(&p);
}

#[test]
fn interrupt_stops_every_process_and_leaves_nothing_behind() {
    let _g = serial();
    let dir = scratch("sigint");
    let p = prefix("sigint");
    let cfg = config(&dir, "thumb-sine-preview", 600.0);
    let out = dir.join("run");
    let mut child = hand(&[
        "sim",
        "--prefix",
        &p,
        "--config",
        cfg.to_str().unwrap(),
        "--out",
    ])
    .arg(&out)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    // Wait until the run is under way (commands are flowing), then Ctrl-C.
    let start = Instant::now();
    while processes_with(&p).len() < 4 && start.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        processes_with(&p).len(),
        4,
        "hand and its three children run"
    );
    signal(child.id(), libc::SIGINT);
    let status = wait_with_guard(&mut child, Duration::from_secs(20));
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert_eq!(
        status.code(),
        Some(130),
        "an interrupted run exits 130 (128 + SIGINT)"
    );
    assert!(err.contains("interrupted"), "{err}");
    for name in ["plant-sim", "controller", "reference-gen"] {
        assert!(err.contains(name), "status of {name} reported: {err}");
    }
    no_stale_resources(&p);
    // What was recorded is kept.
    assert!(out.join("trajectory.csv").exists() && out.join("summary.json").exists());
    // A following run on the same prefix starts cleanly.
    let short = config(&dir, "thumb-sine", 0.5);
    let o = run(hand(&[
        "sim",
        "--prefix",
        &p,
        "--config",
        short.to_str().unwrap(),
        "--out",
    ])
    .arg(dir.join("again")));
    assert!(o.status.success());
    no_stale_resources(&p);
}

#[test]
fn a_killed_controller_is_reported_and_the_rest_stopped() {
    let _g = serial();
    let dir = scratch("sigkill");
    let p = prefix("sigkill");
    let cfg = config(&dir, "thumb-sine-preview", 600.0);
    let mut child = hand(&[
        "sim",
        "--prefix",
        &p,
        "--config",
        cfg.to_str().unwrap(),
        "--out",
    ])
    .arg(dir.join("run"))
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let start = Instant::now();
    let controller = loop {
        let found: Vec<u32> = processes_with(&p)
            .into_iter()
            .filter(|(_, c)| c.contains("/controller "))
            .map(|(pid, _)| pid)
            .collect();
        if let Some(pid) = found.first() {
            break *pid;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "controller never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(500));
    signal(controller, libc::SIGKILL);
    let status = wait_with_guard(&mut child, Duration::from_secs(20));
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert_eq!(status.code(), Some(1));
    assert!(
        err.contains("controller killed by signal 9 (SIGKILL)"),
        "{err}"
    );
    assert!(err.contains("stopped the others"), "{err}");
    assert!(err.contains("last words"), "{err}");
    no_stale_resources(&p);
}

#[test]
fn a_process_without_peers_times_out_naming_the_service() {
    let _g = serial();
    let dir = scratch("alone");
    let p = prefix("alone");
    let cfg = dir.join("alone.toml");
    std::fs::write(
        &cfg,
        "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\n[ipc]\npeer_timeout = 1.0\n",
    )
    .unwrap();
    let o = Command::new(bin("controller"))
        .args(["--config", cfg.to_str().unwrap(), "--prefix", &p])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        err.contains(&format!("{p}/thumb/reference")) && err.contains("timed out"),
        "{err}"
    );
    assert!(
        err.contains("reference-gen"),
        "the message says what to start: {err}"
    );
    // Bad configuration is exit 2, before anything starts.
    let o = Command::new(bin("plant-sim"))
        .args(["--config", "/nonexistent.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    no_stale_resources(&p);
}

/// kill(2): the test's own children only.
fn signal(pid: u32, sig: i32) {
    // SAFETY: sending a signal has no memory-safety preconditions.
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}

#[test]
fn a_failed_step_is_handled_the_same_way_through_the_processes_and_in_process() {
    let _g = serial();
    let dir = scratch("failed-step");
    // An acceleration of (2π · 1e200)² overflows: every reference has non-finite numbers, the
    // controller rejects it, holds its last torques (zero) and flags the step, all 51.
    let cfg = dir.join("failing.toml");
    std::fs::write(
        &cfg,
        "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\nfrequency_hz = 1e200\n[run]\nduration = 0.05\n",
    )
    .unwrap();
    let cfg = cfg.to_str().unwrap().to_string();
    let (a, b) = (dir.join("inproc"), dir.join("lockstep"));
    let p = prefix("failed-step");
    let inproc = run(hand(&["sim", "--in-process", "--config", &cfg, "--out"]).arg(&a));
    let lockstep = run(hand(&["sim", "--prefix", &p, "--config", &cfg, "--out"]).arg(&b));
    for (what, o) in [("in-process", &inproc), ("lockstep", &lockstep)] {
        assert_eq!(o.status.code(), Some(1), "{what}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("51 controller steps failed"), "{what}: {err}");
    }
    let ta = std::fs::read_to_string(a.join("trajectory.csv")).unwrap();
    let tb = std::fs::read_to_string(b.join("trajectory.csv")).unwrap();
    assert_eq!(ta, tb, "the held torques differ between the transports");
    assert_eq!(summary(&a)["failed_steps"], 51);
    assert_eq!(summary(&b)["failed_steps"], 51);
    // The process run counts them as rejected by the controller too.
    assert_eq!(summary(&b)["streams"][0]["rejected_by_consumer"], 51);
}
