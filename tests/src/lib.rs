//! Helpers for the integration tests: locating (and if need be building) the real binaries,
//! scratch directories.

pub mod gw;
pub mod set;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

static BUILT: std::sync::Once = std::sync::Once::new();

/// Path of a workspace binary in the same profile as the running test, built once per test
/// executable (a stale binary would test old code) by the README's test command with
/// `--no-run`: every package with a binary has an integration test, so `cargo test` builds its
/// binary with the test build's features. Under that command itself this build has nothing
/// left to do; `cargo build --bins` (the features without the tests' dev-dependencies) would
/// build half the tree a second time.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("test executable lives in target/<profile>/deps")
        .to_path_buf();
    let path = dir.join(name);
    BUILT.call_once(|| {
        let release = dir.file_name().is_some_and(|p| p == "release");
        let mut cmd = Command::new(env!("CARGO"));
        cmd.current_dir(root()).args([
            "test",
            "--no-run",
            "--quiet",
            "--workspace",
            "--features",
            "hand/zenoh",
        ]);
        // The variables cargo sets for a test (its package's name and directory, …) would reach
        // build scripts that rerun when they change (ring's), rebuilding half the tree on every
        // test executable: the build sees the environment a shell's `cargo` would.
        for (k, _) in std::env::vars_os() {
            let k = k.to_string_lossy().into_owned();
            let ours =
                k.starts_with("CARGO_") && !matches!(k.as_str(), "CARGO_HOME" | "CARGO_TARGET_DIR");
            if ours || k == "OUT_DIR" {
                cmd.env_remove(&k);
            }
        }
        if release {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("run cargo test --no-run");
        assert!(status.success(), "building the binaries failed");
    });
    path
}

/// A test's scratch directory under the system temp dir, removed when the test passes and kept
/// (its path printed) when it fails, for a look at what the run left.
#[derive(Debug)]
pub struct Scratch(PathBuf);

impl Scratch {
    pub fn as_path(&self) -> &Path {
        &self.0
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept the failed test's directory {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh scratch directory under the system temp dir (see [`Scratch`]).
pub fn scratch(tag: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("hand-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch directory");
    Scratch(d)
}

/// A copy of a shipped configuration (`configs/<name>.toml`) in `dir`, `duration` seconds long;
/// its path.
pub fn config_copy(dir: &Path, name: &str, duration: f64) -> String {
    let text = std::fs::read_to_string(root().join("configs").join(format!("{name}.toml")))
        .expect("a shipped configuration")
        .replace("duration = 10.0", &format!("duration = {duration:?}"));
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).expect("write the configuration copy");
    p.display().to_string()
}

/// PIDs of the running processes whose command line has `/<binary> ` and `needle`.
pub fn pids(binary: &str, needle: &str) -> Vec<i32> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.flatten()
        .filter_map(|e| {
            let pid = e.file_name().to_string_lossy().parse::<i32>().ok()?;
            let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            (cmd.contains(&format!("/{binary} ")) && cmd.contains(needle)).then_some(pid)
        })
        .collect()
}

/// The first process of `binary` with `needle` in its command line, waiting up to 20 s.
pub fn wait_for_process(binary: &str, needle: &str) -> i32 {
    let start = std::time::Instant::now();
    loop {
        if let Some(p) = pids(binary, needle).first() {
            return *p;
        }
        assert!(
            start.elapsed() < std::time::Duration::from_secs(20),
            "{binary} never started"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// A run directory's `summary.json`.
pub fn summary(dir: &Path) -> serde_json::Value {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `hand run --emulated-board` of the configuration `cfg` in `mode` into `out`.
pub fn emulated_run(mode: &str, prefix: &str, cfg: &str, out: &Path) -> std::process::Output {
    hand_output(&[
        "run",
        "--emulated-board",
        "--mode",
        mode,
        "--prefix",
        prefix,
        "--config",
        cfg,
        "--out",
        out.to_str().unwrap(),
    ])
}

/// Run `hand` with `args` from the workspace root; its output, echoed for a failing test.
pub fn hand_output(args: &[&str]) -> std::process::Output {
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args(args)
        .output()
        .expect("run hand");
    println!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Run `finger` of the hand `cfg` alone in-process into `alone` and assert that its
/// `trajectory.csv` equals, byte for byte, the one the hand's run wrote in `hand_run/<finger>`.
pub fn assert_finger_alone_equals_the_hand(cfg: &str, finger: &str, hand_run: &Path, alone: &Path) {
    let o = hand_output(&[
        "sim",
        "--in-process",
        "--config",
        cfg,
        "--finger",
        finger,
        "--out",
        alone.to_str().expect("a UTF-8 path"),
    ]);
    assert!(o.status.success());
    let a = std::fs::read(alone.join("trajectory.csv")).expect("the finger's trajectory");
    let b = std::fs::read(hand_run.join(finger).join("trajectory.csv")).expect("the hand's");
    assert!(
        a == b,
        "{finger}: the hand's trajectory differs from the finger alone"
    );
}

/// Every column of a CSV file holds one type in every row, as `pandas.read_csv` would type it:
/// all integers, or all numbers, or all names; no empty cell (which would make an integer
/// column float).
pub fn assert_columns_have_one_type(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    // Per column: 0 integer, 1 float, 2 name; the widest seen so far and whether names mixed.
    let mut kind = vec![None::<u8>; header.len()];
    for (i, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(
            fields.len(),
            header.len(),
            "{}: row {}",
            path.display(),
            i + 1
        );
        for (c, f) in fields.iter().enumerate() {
            assert!(
                !f.is_empty(),
                "{}: column {} row {} is empty",
                path.display(),
                header[c],
                i + 1
            );
            let k = if f.parse::<i64>().is_ok() {
                0
            } else if f.parse::<f64>().is_ok() {
                1
            } else {
                2
            };
            let was = kind[c].get_or_insert(k);
            // An integer in a float column is still a float column; a name never mixes.
            assert!(
                (*was == 2) == (k == 2),
                "{}: column {} mixes names and numbers (row {}: {f})",
                path.display(),
                header[c],
                i + 1
            );
            *was = (*was).max(k);
        }
    }
}

/// The interpreter to use: `HAND_PYTHON`, the CI venv, or `python3`.
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("HAND_PYTHON") {
        return p.into();
    }
    let venv = root().join("target/py-venv/bin/python");
    if venv.exists() {
        return venv;
    }
    "python3".into()
}

/// Whether `python` runs and has `module`; why not otherwise.
pub fn has_python(module: &str) -> Result<(), String> {
    match std::process::Command::new(python())
        .args(["-c", &format!("import {module}")])
        .output()
    {
        Err(e) => Err(format!("{} does not run: {e}", python().display())),
        Ok(o) if !o.status.success() => Err(format!(
            "{} has no `{module}` ({})",
            python().display(),
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )),
        Ok(_) => Ok(()),
    }
}

/// Let a realtime run through the servo bridge end well however long this shared test
/// machine held its outputs (`servo.max_untracked = 1` in the configuration file at `cfg`):
/// what those tests check is elsewhere, and scheduling must not decide them. The limit itself
/// is tested deterministically, with a stopped controller (`reliability.rs`).
pub fn tolerate_untracked(cfg: &str) {
    let text = std::fs::read_to_string(cfg).expect("the configuration copy");
    let line = "max_untracked = 1.0\n";
    if text.contains(line) {
        return;
    }
    let text = if let Some(i) = text.find("\n[servo]\n") {
        let at = i + "\n[servo]\n".len();
        format!("{}{line}{}", &text[..at], &text[at..])
    } else if let Some(i) = text.find("\n[[servo.channels]]") {
        format!("{}\n[servo]\n{line}{}", &text[..i], &text[i..])
    } else {
        format!("{text}\n[servo]\n{line}")
    };
    std::fs::write(cfg, text).expect("write the configuration copy");
}
