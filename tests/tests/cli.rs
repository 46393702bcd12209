//! The `hand` binary: exit codes, messages, and the files an in-process simulation writes.

use std::path::Path;
use std::process::Command;

use hand_tests::{bin, root, scratch};

fn hand() -> Command {
    let mut c = Command::new(bin("hand"));
    c.current_dir(root());
    c
}

#[test]
fn in_process_sim_writes_trajectory_and_summary() {
    let out = scratch("inproc");
    let cfg = out.join("short.toml");
    let text = std::fs::read_to_string(root().join("configs/index-sine-preview.toml"))
        .unwrap()
        .replace("duration = 10.0", "duration = 2.0");
    std::fs::write(&cfg, text).unwrap();
    let run = out.join("run");
    let o = hand()
        .args(["sim", "--in-process", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&run)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("rms err [deg]") && stdout.contains("median"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(run.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "k,t,q1,q2,q3,qd1,qd2,qd3,z1,z2,z3,zd1,zd2,zd3,tau1,tau2,tau3"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2001);
    // k, then t.
    assert_eq!((rows[0][0], rows[0][1]), (0.0, 0.0));
    assert_eq!(rows[2000][0], 2000.0);
    assert!((rows[2000][1] - 2.0).abs() < 1e-12);
    // z is the sine and zd its rate, in SI.
    assert!(
        (rows[1000][8] - 1f64.sin()).abs() < 1e-12 && (rows[1000][11] - 1f64.cos()).abs() < 1e-12
    );
    let summary = hand_tests::summary(&run);
    assert_eq!(summary["joints"].as_array().unwrap().len(), 3);
    assert_eq!(summary["variant"], "preview");
    // It says what it is and what made it.
    assert_eq!(summary["schema_version"], 2);
    assert_eq!(summary["hand_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(summary["settings"]["mode"], "in-process");
    assert_eq!(summary["settings"]["period_s"], 0.001);
    assert!(summary["started_utc"].as_str().unwrap().ends_with('Z'));
    let lock = std::fs::read_to_string(root().join("Cargo.lock")).unwrap();
    let pinned = format!(
        "name = \"iceoryx2\"\nversion = \"{}\"",
        summary["iceoryx2_version"].as_str().unwrap()
    );
    assert!(lock.contains(&pinned), "Cargo.lock does not pin {pinned}");
    assert!(run.join("config.toml").exists());
    // The recorded configuration reproduces the run.
    let again = out.join("again");
    let o = hand()
        .args(["sim", "--in-process", "--config"])
        .arg(run.join("config.toml"))
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert_eq!(
        csv,
        std::fs::read_to_string(again.join("trajectory.csv")).unwrap()
    );
}

#[test]
fn configuration_errors_exit_2_naming_the_key() {
    let dir = scratch("badcfg");
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\n[run]\nperoid = 0.001\n",
    )
    .unwrap();
    let o = hand()
        .args(["sim", "--in-process", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml") && err.contains("peroid"), "{err}");

    let o = hand()
        .args(["validate", "/nonexistent/x.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/nonexistent/x.toml"), "{err}");
    assert_eq!(
        err.matches("No such file or directory").count(),
        1,
        "the cause is said once: {err}"
    );

    std::fs::write(
        &bad,
        "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\n[run]\nperiod = -1\n",
    )
    .unwrap();
    let o = hand().arg("validate").arg(&bad).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("run.period"));

    let o = hand().args(["sim", "--no-such-flag"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = hand()
        .args(["sim", "--in-process", "--variant", "fancy"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    // Bad values that only the command can judge.
    for args in [
        &["bench", "loop", "--rate", "0"][..],
        &["bench", "loop", "--duration", "0"][..],
        &["bench", "loop", "--wake", "hybrid", "--duration=-1"][..],
    ] {
        let o = hand().args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("must be positive"));
    }
    // The monitor without a terminal to draw on (standard output is a pipe here).
    let o = hand()
        .args(["monitor", "--prefix", "nobody"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("terminal"));
}

#[test]
fn validate_accepts_every_shipped_configuration() {
    for entry in std::fs::read_dir(root().join("configs")).unwrap() {
        let path = entry.unwrap().path();
        // Configurations, not the recorded references beside them.
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let o = hand().arg("validate").arg(&path).output().unwrap();
        assert!(
            o.status.success(),
            "{}: {}",
            path.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(String::from_utf8_lossy(&o.stdout).contains("valid"));
    }
}

/// A file with five faults of every kind, parse errors among them, is reported whole: one line
/// each, with line and column for the parse errors; and `--out` onto a run directory in use is
/// refused before anything starts.
#[test]
fn validate_reports_every_fault_of_a_file_at_once() {
    let dir = scratch("validate-five");
    let path = dir.join("five.toml");
    std::fs::write(
        &path,
        "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\n[run]\nperiod = 0.0\n\
         duration = \"long\"\ncolour = 1\n[ipc]\nwake = \"sometimes\"\n[controller]\n\
         preview_spacing = -1.0\n",
    )
    .unwrap();
    let o = hand().arg("validate").arg(&path).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("5 problems"), "{err}");
    for says in [
        "run.duration (line 7, column 12)",
        "run.colour (line 8, column 1): unknown field `colour`",
        "ipc.wake (line 10, column 8)",
        "run.period: must be",
        "controller.preview_spacing",
    ] {
        assert!(err.contains(says), "`{says}` missing from:\n{err}");
    }
    // A run directory in use is refused (exit 2) unless --overwrite, before anything starts.
    let used = dir.join("used");
    std::fs::create_dir_all(&used).unwrap();
    std::fs::write(used.join("summary.json"), "{}").unwrap();
    let o = hand()
        .args(["sim", "--in-process", "--out"])
        .arg(&used)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--overwrite"), "{err}");
    assert_eq!(
        std::fs::read_to_string(used.join("summary.json")).unwrap(),
        "{}"
    );
    let o = hand()
        .args(["sim", "--in-process", "--overwrite", "--out"])
        .arg(&used)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        std::fs::read_to_string(used.join("summary.json"))
            .unwrap()
            .len()
            > 2
    );
}

#[test]
fn config_schema_and_show() {
    let o = hand().args(["config", "schema"]).output().unwrap();
    assert!(o.status.success());
    let schema: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(schema["properties"]["servo"].is_object(), "{schema}");
    let o = hand()
        .args(["config", "show", "configs/thumb-sine.toml"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let shown = String::from_utf8_lossy(&o.stdout);
    for key in [
        "timeout_periods = 5",
        "spin_margin = 0.0003",
        "[[servo.channels]]",
    ] {
        assert!(shown.contains(key), "{key}:\n{shown}");
    }
    // What it shows is a configuration that validates.
    let dir = scratch("config-show");
    let resolved = dir.join("resolved.toml");
    std::fs::write(&resolved, shown.as_bytes()).unwrap();
    let o = hand().arg("validate").arg(&resolved).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = hand()
        .args(["config", "show", "/nonexistent/x.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    // Each process binary's own options: its package's tests/cli.rs.
}

#[test]
fn hand_alone_refuses_to_start_a_set_before_creating_anything() {
    let dir = scratch("hand-alone");
    let alone = dir.join("hand");
    std::fs::copy(bin("hand"), &alone).unwrap();
    let run = dir.join("run");
    let o = Command::new(&alone)
        .args(["sim", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot find `reference-gen`"), "{err}");
    assert!(!run.exists(), "a run directory was left behind");
    // The in-process simulation needs no sibling.
    let o = Command::new(&alone)
        .args(["sim", "--in-process", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The processes whose memory a `soak.json` lists.
fn process_names(soak: &serde_json::Value) -> Vec<String> {
    soak["memory"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["process"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn soak_reports_the_memory_of_every_process_and_the_losses() {
    let dir = scratch("soak");
    let out = dir.join("soak");
    let prefix = format!("soak-{}", std::process::id());
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args(["soak", "--duration", "2", "--prefix", &prefix, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let soak: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("soak.json")).unwrap()).unwrap();
    let mem = soak["memory"].as_array().unwrap();
    assert_eq!(soak["schema_version"], 2, "{soak}");
    assert!(soak["hand_version"].is_string() && soak["settings"]["mode"] == "realtime");
    let names = process_names(&soak);
    for p in ["hand", "reference-gen", "controller", "plant-sim"] {
        assert!(names.iter().any(|n| n == p), "{p} missing: {soak}");
    }
    assert!(mem.iter().all(|m| m["rss_start_kib"].as_u64().unwrap() > 0));
    assert!(
        soak["samples_lost"].is_u64() && soak["deadline_misses"].is_u64(),
        "{soak}"
    );
    assert!(
        soak["host_steal_ms"].as_f64().is_some_and(|ms| ms >= 0.0),
        "{soak}"
    );
    assert_eq!(soak["duration_s"], 2.0);
    // A length that is not a whole number of periods is refused before anything starts.
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args(["soak", "--duration", "0.0015", "--out"])
        .arg(dir.join("never"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(!dir.join("never").exists());
    // A hand soaks too: every finger's streams summed, one controller process for the hand.
    std::fs::copy(
        root().join("configs/hand-grasp.csv"),
        dir.join("hand-grasp.csv"),
    )
    .unwrap();
    let grasp = hand_tests::config_copy(&dir, "hand-grasp", 2.0);
    let out = dir.join("hand-soak");
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args(["soak", "--duration", "2", "--config", &grasp, "--prefix"])
        .arg(format!("hsoak-{}", std::process::id()))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let soak: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("soak.json")).unwrap()).unwrap();
    let names = process_names(&soak);
    assert!(names.contains(&"controller".to_string()), "{soak}");
    assert!(
        !names.iter().any(|n| n.starts_with("controller[")),
        "{soak}"
    );
    // Every finger's streams summed, the fewest periods recorded: each finger's periods are
    // recorded or counted missing (how many of each is the machine's: a loaded one makes the
    // set skip periods).
    let fingers = ["thumb", "index", "middle", "ring", "little"];
    let each =
        |key: &str| fingers.map(|f| hand_tests::summary(&out.join(f))[key].as_u64().unwrap());
    let (periods, missing) = (each("periods"), each("missing_periods"));
    for (f, (p, m)) in fingers.iter().zip(periods.iter().zip(&missing)) {
        assert_eq!(p + m, 2001, "{f}: {soak}");
    }
    let fewest = *periods.iter().min().unwrap();
    assert!(fewest > 0 && soak["periods"] == fewest, "{soak}");
    assert_eq!(
        soak["missing_periods"],
        missing.iter().sum::<u64>(),
        "{soak}"
    );
}

/// What a user hands `hand` is read within bounds: a device, a FIFO or a directory as the
/// configuration (or a recorded reference) is refused at once, a huge file too, and a closed
/// standard output ends `hand validate` quietly.
#[test]
fn inputs_are_read_within_bounds() {
    let dir = scratch("bounded");
    let fifo = dir.join("fifo.toml");
    let ok = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(ok.success());
    let huge = dir.join("huge.toml");
    std::fs::write(&huge, vec![b'#'; 2 << 20]).unwrap();
    let refs = dir.join("refs.toml");
    let text = std::fs::read_to_string(root().join("configs/hand-grasp.toml"))
        .unwrap()
        .replace("hand-grasp.csv", "/dev/zero");
    std::fs::write(&refs, text).unwrap();
    for (path, says) in [
        (Path::new("/dev/zero"), "not a regular file"),
        (fifo.as_path(), "not a regular file"),
        (dir.as_path(), "not a regular file"),
        (huge.as_path(), "more than the 1048576 bytes allowed"),
        (refs.as_path(), "not a regular file"),
    ] {
        let o = hand().arg("validate").arg(path).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", path.display());
        assert!(err.contains(says), "{}: {err}", path.display());
    }
    // `hand validate F | true`: no panic, no backtrace.
    let mut child = Command::new(bin("hand"))
        .current_dir(root())
        .args(["validate", "configs/hand-grasp.toml"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "{:?}: {err}",
        o.status
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn record_writes_the_run_of_a_set_that_something_else_started() {
    let dir = scratch("record");
    let cfg = hand_tests::config_copy(&dir, "thumb-sine-preview", 2.0);
    let prefix = format!("rec-{}", std::process::id());
    let out = dir.join("recorded");
    let record = Command::new(bin("hand"))
        .current_dir(root())
        .args(["record", "--prefix", &prefix, "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut record = record;
    // Started before the set, it says it waits (and has claimed --out).
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(record.stdout.take().unwrap()));
    let first = lines.next().unwrap().unwrap();
    assert!(first.starts_with("waiting for a set on"), "{first}");
    let rest =
        std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>().join("\n"));
    // The set, started by hand here as a unit file would (no `hand` supervising it).
    let set: Vec<_> = ["plant-sim", "controller", "reference-gen"]
        .iter()
        .map(|p| {
            Command::new(bin(p))
                .args([
                    "--config", &cfg, "--prefix", &prefix, "--mode", "realtime", "--linger", "0",
                ])
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut p in set {
        assert!(p.wait().unwrap().success());
    }
    let o = record.wait_with_output().unwrap();
    let stdout = rest.join().unwrap();
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let summary = hand_tests::summary(&out);
    assert_eq!(summary["mode"], "recorded");
    assert_eq!(
        summary["reference"], "external",
        "it did not generate the reference"
    );
    // How many periods have all three samples is the machine's (a loaded one makes the set
    // itself skip periods): each is recorded or counted missing, and the recorder lost nothing
    // it was sent.
    let periods = summary["periods"].as_u64().unwrap();
    let missing = summary["missing_periods"].as_u64().unwrap();
    assert!(
        periods > 0 && periods + missing == 2001,
        "{periods} + {missing}: {stdout}"
    );
    for s in summary["streams"].as_array().unwrap() {
        assert_eq!(s["lost"], 0, "the recorder lost samples of {s}: {stdout}");
    }
    let first = stream_ks(&out.join("trajectory.csv"), 0).first().copied();
    println!("recorded {periods} periods, the first {first:?}");
    // Subscribed as each service appeared, the first samples taken from the streams' history
    // (the set may publish them while the recorder still opens its services; without the
    // history 3 of 5 runs here missed them): every stream from its first sample (sequence
    // number 0), whichever periods the set itself then answered.
    for f in ["reference.csv", "state.csv", "command.csv"] {
        let seqs = stream_ks(&out.join(f), 0);
        assert_eq!(
            seqs.first(),
            Some(&0),
            "{f} misses the stream's first samples"
        );
    }
    for f in [
        "trajectory.csv",
        "state.csv",
        "command.csv",
        "reference.csv",
        "angles.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // Recorded to the end: newest-wins always keeps a stream's last sample, and reference-gen
    // and the controller both publish period 2,000 (a loaded machine may make the controller
    // skip a period, so the plant's last state can be older; see stream_ks).
    let refs = stream_ks(&out.join("reference.csv"), 3);
    let states = stream_ks(&out.join("state.csv"), 3);
    let cmds = stream_ks(&out.join("command.csv"), 3);
    assert_eq!(refs.last(), Some(&2000), "the last reference is recorded");
    assert_eq!(cmds.last(), Some(&2000), "the last command is recorded");
    let common = refs
        .iter()
        .rev()
        .find(|k| states.binary_search(k).is_ok() && cmds.binary_search(k).is_ok());
    let traj = stream_ks(&out.join("trajectory.csv"), 0);
    assert_eq!(
        traj.last(),
        common,
        "the trajectory ends at the last whole period"
    );
}

/// The period column (`col`) of every row of a run's CSV, sorted.
fn stream_ks(path: &std::path::Path, col: usize) -> Vec<u64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut ks: Vec<u64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    ks.sort_unstable();
    ks
}

#[test]
fn compare_lists_every_requested_variant_in_its_table_json_and_csv() {
    let dir = scratch("compare");
    let cfg = hand_tests::config_copy(&dir, "thumb-sine-preview", 2.0);
    let out = dir.join("cmp");
    let o = hand()
        .args([
            "compare",
            "--config",
            &cfg,
            "--variants",
            "preview,computed-torque,lqr",
        ])
        .arg("--robustness")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    let lines = v["lines"].as_array().unwrap();
    // Three variants × two joints, in the order asked.
    let names: Vec<&str> = lines
        .iter()
        .map(|l| l["variant"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "preview",
            "preview",
            "computed-torque",
            "computed-torque",
            "lqr",
            "lqr"
        ]
    );
    for l in lines {
        assert!(l["max_error_deg"].as_f64().unwrap().is_finite(), "{l}");
        assert!(l["peak_torque_rate_nm_s"].as_f64().unwrap() > 0.0, "{l}");
        assert!(text.contains(l["variant"].as_str().unwrap()));
    }
    assert_eq!(v["settings"]["bench"], "compare");
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "{csv}");
    // Ten wrong plants × three variants, each with a figure.
    assert_eq!(v["robustness"].as_array().unwrap().len(), 30);
    let robust = std::fs::read_to_string(out.join("robustness.csv")).unwrap();
    assert_eq!(robust.lines().count(), 31);
    assert!(
        text.contains("mass +20%") && text.contains("delay 1"),
        "{text}"
    );
    for f in ["errors.png", "torques.png"] {
        assert!(
            std::fs::metadata(out.join(f)).unwrap().len() > 10_000,
            "{f}"
        );
    }
    // An unknown variant is bad usage naming the choices.
    let bad = hand()
        .args(["compare", "--config", &cfg, "--variants", "pid"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("computed-torque"));
}
