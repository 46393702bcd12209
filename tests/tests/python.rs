//! Other languages: the Python module's layouts against docs/messages.md, and the Python
//! examples against a live set through the official `iceoryx2` package. The live tests are
//! skipped, saying so, where Python or the package is missing (`.ci/run` installs the package
//! into `target/py-venv`; `HAND_PYTHON` names another interpreter).

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::{bin, config_copy, has_python as has, python, root, scratch};

/// Run a Python example (killed after 60 s); its exit code and standard output.
fn example(args: &[&str]) -> (Option<i32>, String, String) {
    let mut child = Command::new(python())
        .current_dir(root().join("python"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let o = child.wait_with_output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

fn reap(mut c: Child) -> (Option<i32>, String) {
    let start = Instant::now();
    while c.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(20) {
            let _ = c.kill();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = c.wait_with_output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into())
}

#[test]
fn the_python_layouts_are_the_documented_ones() {
    if let Err(why) = has("ctypes") {
        println!("skipped: {why}");
        return;
    }
    let (code, out, err) = example(&["test_layouts.py"]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("6 layouts match"), "{out}");
}

#[test]
fn a_python_subscriber_prints_the_live_states_of_a_set() {
    if let Err(why) = has("iceoryx2") {
        println!("skipped: {why}");
        return;
    }
    let dir = scratch("py-sub");
    let cfg = config_copy(&dir, "thumb-sine-preview", 5.0);
    let prefix = format!("pys-{}", std::process::id());
    let set = Command::new(bin("hand"))
        .current_dir(root())
        .args([
            "sim", "--mode", "realtime", "--prefix", &prefix, "--config", &cfg, "--out",
        ])
        .arg(dir.join("run"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, out, err) = example(&["subscribe_states.py", &prefix, "thumb", "100"]);
    unsafe { libc::kill(set.id() as i32, libc::SIGINT) };
    let _ = reap(set);
    assert_eq!(code, Some(0), "{out}{err}");
    let lines: Vec<&str> = out.lines().filter(|l| l.starts_with("seq ")).collect();
    assert_eq!(lines.len(), 100, "{out}");
    // Periods advance and the angles are the finger's (two joints, finite).
    let k = |l: &str| -> u64 { l.split_whitespace().nth(3).unwrap().parse().unwrap() };
    assert!(k(lines[99]) > k(lines[0]), "{out}");
    assert!(
        lines
            .iter()
            .all(|l| l.contains(" q [") && !l.contains("nan")),
        "{out}"
    );
}

#[test]
fn a_python_publisher_replaces_reference_gen() {
    if let Err(why) = has("iceoryx2") {
        println!("skipped: {why}");
        return;
    }
    let dir = scratch("py-pub");
    let cfg = config_copy(&dir, "thumb-sine-preview", 1.0);
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("period = 0.001", "period = 0.002");
    std::fs::write(&cfg, text).unwrap();
    let prefix = format!("pyp-{}", std::process::id());
    let spawn = |name: &str| {
        Command::new(bin(name))
            .args([
                "--config", &cfg, "--prefix", &prefix, "--mode", "realtime", "--linger", "0",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let plant = spawn("plant-sim");
    let controller = spawn("controller");
    let (code, out, err) = example(&[
        "publish_references.py",
        &prefix,
        "thumb",
        "2",
        "0.002",
        "1.0",
    ]);
    let (ccode, clog) = reap(controller);
    let (pcode, plog) = reap(plant);
    assert_eq!(code, Some(0), "{out}{err}");
    // The controller answered the Python references to the last period and the plant applied
    // them. Realtime: on a loaded machine the controller passes over references overdue by two
    // periods while newer ones wait (newest-wins overwrites did so before: CI saw 56 of 501
    // while other tests ran), and each is counted: what was answered and what was lost
    // account for every reference published.
    assert_eq!(ccode, Some(0), "{clog}");
    let count = |after: &str| -> u64 {
        clog.split(after)
            .next()
            .and_then(|h| h.rsplit(' ').next())
            .and_then(|n| n.trim_start_matches('(').parse().ok())
            .unwrap_or_else(|| panic!("no count before `{after}` in {clog}"))
    };
    let (sent, received, lost, stateless) = (
        count(" commands sent"),
        count(" references received"),
        count(" lost,"),
        count(" references before the first state"),
    );
    // A reference that came before the plant's first state is not answered (CI saw one).
    assert_eq!(sent + stateless, received, "{clog}");
    assert!(stateless <= 5, "{clog}");
    assert!(
        (495..=501).contains(&(received + lost)) && received >= 100,
        "{received} references answered and {lost} lost of 501: {clog}"
    );
    assert!(clog.contains(" 0 failed steps"), "{clog}");
    assert_eq!(pcode, Some(0), "{plog}");
}
