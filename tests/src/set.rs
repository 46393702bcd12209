//! Helpers for the tests of a running set: starting `hand` on a prefix, signalling its
//! processes, reading what it has recorded so far.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Whether a process has ended (gone, or a zombie).
pub fn gone(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        // A zombie has ended.
        Ok(s) => s
            .rsplit(')')
            .next()
            .is_some_and(|r| r.trim_start().starts_with('Z')),
    }
}

/// Send `sig` to `pid`.
pub fn signal(pid: i32, sig: i32) {
    // SAFETY: kill(2) on a PID this test started (or found as one of its set).
    unsafe { libc::kill(pid, sig) };
}

/// `hand <command…> --prefix P --config C --out O`, its output piped.
pub fn hand_set(command: &[&str], cfg: &str, prefix: &str, out: &Path) -> Child {
    Command::new(crate::bin("hand"))
        .current_dir(crate::root())
        .args(command)
        .args(["--prefix", prefix, "--config", cfg, "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A realtime `hand sim`.
pub fn sim(cfg: &str, prefix: &str, out: &Path) -> Child {
    hand_set(&["sim", "--mode", "realtime"], cfg, prefix, out)
}

/// `hand run` on its built-in emulated board.
pub fn run_emulated(cfg: &str, prefix: &str, out: &Path) -> Child {
    hand_set(&["run", "--emulated-board"], cfg, prefix, out)
}

/// The whole lines of a file (a kill may leave a partial last one).
pub fn whole_lines(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut lines: Vec<String> = text.split_inclusive('\n').map(str::to_string).collect();
    if lines.last().is_some_and(|l| !l.ends_with('\n')) {
        lines.pop();
    }
    lines
        .into_iter()
        .map(|l| l.trim_end().to_string())
        .collect()
}

/// Wait until the run's trajectory has `rows` rows (the set is running, not starting: a
/// process killed in the middle of creating its iceoryx2 node leaves a node nobody can reclaim).
pub fn wait_for_rows(run: &Path, rows: usize) {
    let start = Instant::now();
    while whole_lines(&run.join("trajectory.csv")).len() < rows {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "fewer than {rows} rows"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}
