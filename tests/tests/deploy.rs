//! The deployment kit (`deploy/`): the systemd units verify (where `systemd-analyze` exists),
//! their command lines are ones the processes accept, `hand install` places everything, and
//! the processes speak sd_notify.

use std::process::Command;

use hand_tests::{bin, root, scratch};

const PROCESSES: [&str; 4] = ["reference-gen", "controller", "plant-sim", "servo-bridge"];

#[test]
fn the_systemd_units_verify_clean() {
    if Command::new("systemd-analyze")
        .arg("--version")
        .output()
        .is_err()
    {
        println!("skipped: no systemd-analyze on this machine");
        return;
    }
    let dir = scratch("units");
    let mut units = Vec::new();
    for p in PROCESSES {
        let text =
            std::fs::read_to_string(root().join(format!("deploy/systemd/hand-{p}@.service")))
                .unwrap()
                .replace(&format!("/usr/local/bin/{p}"), bin(p).to_str().unwrap());
        let unit = dir.join(format!("hand-{p}@t1.service"));
        std::fs::write(&unit, text).unwrap();
        units.push(unit);
    }
    let target = dir.join("hand@t1.target");
    std::fs::copy(root().join("deploy/systemd/hand@.target"), &target).unwrap();
    units.push(target);
    let gateway = dir.join("hand-gateway@t1.service");
    let text = std::fs::read_to_string(root().join("deploy/systemd/hand-gateway@.service"))
        .unwrap()
        .replace(
            "/usr/local/bin/hand-gateway",
            bin("hand-gateway").to_str().unwrap(),
        );
    std::fs::write(&gateway, text).unwrap();
    units.push(gateway);
    let o = Command::new("systemd-analyze")
        .args(["verify", "--man=no"])
        .args(&units)
        .env("SYSTEMD_LOG_LEVEL", "warning")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // An unknown key is only a warning to systemd; here it is a failure.
    assert!(err.trim().is_empty(), "{err}");
}

#[test]
fn the_units_command_lines_are_accepted_by_the_processes() {
    for p in PROCESSES {
        let unit =
            std::fs::read_to_string(root().join(format!("deploy/systemd/hand-{p}@.service")))
                .unwrap();
        let line = unit.lines().find(|l| l.starts_with("ExecStart=")).unwrap();
        let args: Vec<String> = line
            .split_whitespace()
            .skip(1)
            .map(|a| {
                a.replace("/etc/hand/%i.toml", "/nonexistent/t1.toml")
                    .replace("%i", "t1")
            })
            .collect();
        let o = Command::new(bin(p)).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        // Exit 2 for the missing file, named; not for an option it does not know.
        assert_eq!(o.status.code(), Some(2), "{p}: {err}");
        assert!(err.contains("/nonexistent/t1.toml"), "{p}: {err}");
    }
}

#[test]
fn the_gateway_units_command_line_is_accepted_by_the_gateway() {
    let unit =
        std::fs::read_to_string(root().join("deploy/systemd/hand-gateway@.service")).unwrap();
    let line = unit.lines().find(|l| l.starts_with("ExecStart=")).unwrap();
    // $GATEWAY_ARGS empty, the prefix t1, a rate out of range: bad usage, named, so every
    // option before it was accepted.
    let args: Vec<String> = line
        .split_whitespace()
        .skip(1)
        .filter(|a| *a != "$GATEWAY_ARGS")
        .map(|a| a.replace("%i", "t1"))
        .chain(["--rate".to_string(), "20000".to_string()])
        .collect();
    let o = Command::new(bin("hand-gateway"))
        .args(&args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--rate must be"), "{err}");
}

#[test]
fn hand_install_places_the_binaries_and_the_kit() {
    let dir = scratch("install");
    let install = |hand: &std::path::Path, prefix: &str| {
        Command::new(hand)
            .args(["install", "--prefix", prefix, "--root"])
            .arg(&dir)
            .output()
            .unwrap()
    };
    let o = install(&bin("hand"), "/opt/hand");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The installed hand finds its installed siblings.
    let v = Command::new(dir.join("opt/hand/bin/controller"))
        .arg("--version")
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&v.stdout).starts_with("controller "));
    // Installing again replaces every file in place.
    let again = install(&dir.join("opt/hand/bin/hand"), "/opt/hand");
    assert!(again.status.success(), "{:?}", again);
    // A relative prefix is bad usage.
    assert_eq!(install(&bin("hand"), "opt").status.code(), Some(2));
    for b in [
        "hand",
        "reference-gen",
        "controller",
        "plant-sim",
        "servo-bridge",
        "hand-gateway",
    ] {
        assert!(dir.join("opt/hand/bin").join(b).exists(), "{b}");
    }
    let unit =
        std::fs::read_to_string(dir.join("etc/systemd/system/hand-controller@.service")).unwrap();
    assert!(
        unit.contains("ExecStart=/opt/hand/bin/controller "),
        "{unit}"
    );
    for f in [
        "etc/systemd/system/hand-gateway@.service",
        "etc/systemd/logind.conf.d/10-hand-keep-ipc.conf",
        "etc/security/limits.d/90-hand.conf",
        "etc/udev/rules.d/99-hand-maestro.rules",
        "etc/systemd/system/hand@.target",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // The kit installed is the repository's (built into hand), paths aside.
    let shipped =
        std::fs::read_to_string(root().join("deploy/systemd/hand-servo-bridge@.service")).unwrap();
    let installed =
        std::fs::read_to_string(dir.join("etc/systemd/system/hand-servo-bridge@.service")).unwrap();
    assert_eq!(
        installed,
        shipped.replace("/usr/local/bin/", "/opt/hand/bin/")
    );
    // The command it prints verifies what it staged.
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let verify = out
        .lines()
        .find(|l| l.contains("systemd-analyze verify"))
        .unwrap_or_else(|| panic!("no verify command printed: {out}"))
        .trim()
        .to_string();
    if Command::new("systemd-analyze")
        .arg("--version")
        .output()
        .is_err()
    {
        println!("skipped running `{verify}`: no systemd-analyze on this machine");
        return;
    }
    let run = |cmd: &str| Command::new("sh").args(["-c", cmd]).output().unwrap();
    let v = run(&verify);
    let err = String::from_utf8_lossy(&v.stderr);
    assert!(
        v.status.success() && err.trim().is_empty(),
        "{verify}: {err}"
    );
    // And it can fail: a staged binary missing is reported.
    std::fs::remove_file(dir.join("opt/hand/bin/plant-sim")).unwrap();
    let v = run(&verify);
    assert!(!v.status.success(), "{verify} passed without plant-sim");
    assert!(String::from_utf8_lossy(&v.stderr).contains("plant-sim"));
}

/// Under systemd (`Type=notify`, `WatchdogSec`) every process says READY=1 once its loop starts
/// and feeds the watchdog while the loop turns: a datagram socket plays systemd's.
#[test]
fn every_process_notifies_systemd_and_feeds_the_watchdog() {
    use std::os::unix::net::UnixDatagram;
    let dir = scratch("notify");
    let sock_path = dir.join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(std::time::Duration::from_millis(200)))
        .unwrap();
    let cfg = hand_tests::config_copy(&dir, "thumb-sine-preview", 2.0);
    let prefix = format!("notify-{}", std::process::id());
    let mut hand = Command::new(bin("hand"))
        .args([
            "sim", "--mode", "realtime", "--prefix", &prefix, "--config", &cfg, "--out",
        ])
        .arg(dir.join("run"))
        .env("NOTIFY_SOCKET", &sock_path)
        .env("WATCHDOG_USEC", "100000")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut messages = Vec::new();
    let mut buf = [0u8; 4096];
    while hand.try_wait().unwrap().is_none() {
        if let Ok(n) = sock.recv(&mut buf) {
            messages.push(String::from_utf8_lossy(&buf[..n]).to_string());
        }
    }
    assert!(hand.wait().unwrap().success());
    let ready: Vec<&String> = messages.iter().filter(|m| m.contains("READY=1")).collect();
    for p in ["reference-gen", "controller", "plant-sim"] {
        assert!(
            ready.iter().any(|m| m.contains(&format!("STATUS={p}: "))),
            "{p} sent no READY=1: {messages:?}"
        );
    }
    // 2 s of loop at a ping every 50 ms from three processes: about 120; a few prove it.
    let pings = messages.iter().filter(|m| m.contains("WATCHDOG=1")).count();
    assert!(pings >= 3, "{pings} watchdog pings: {messages:?}");
}
