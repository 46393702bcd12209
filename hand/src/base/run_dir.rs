//! Run directories: their names (UTC time stamps, no time-zone database needed), their
//! creation, and the configuration and JSON written into them.

use std::path::{Path, PathBuf};

use anyhow::Context;

use super::failure::{runtime, Failure};

use std::time::{SystemTime, UNIX_EPOCH};

/// `YYYYmmdd-HHMMSS` in UTC.
pub fn now_utc() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    format_utc(secs)
}

/// `YYYY-mm-ddTHH:MM:SSZ` (ISO 8601) in UTC.
pub fn iso_utc() -> String {
    let s = now_utc();
    format!(
        "{}-{}-{}T{}:{}:{}Z",
        &s[0..4],
        &s[4..6],
        &s[6..8],
        &s[9..11],
        &s[11..13],
        &s[13..15]
    )
}

/// Format seconds since the epoch (civil-from-days, Howard Hinnant's algorithm).
pub fn format_utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// A fresh run directory `runs/<name>-<UTC time>`, never one that exists: runs started in the
/// same second get `-2`, `-3`, … (the directory is not created here).
pub fn run_dir(name: &str) -> std::path::PathBuf {
    let base = std::path::PathBuf::from("runs").join(format!("{name}-{}", now_utc()));
    if !base.exists() {
        return base;
    }
    (2..)
        .map(|i| std::path::PathBuf::from(format!("{}-{i}", base.display())))
        .find(|p| !p.exists())
        .unwrap_or(base)
}

/// The run directory of a command: `--out` when given, else a fresh [`run_dir`]. A given one
/// that exists and holds anything is refused (exit 2), a run directory is never reused, unless
/// `overwrite` says to write into it (its files of the same names are then replaced).
pub fn claim(out: Option<&Path>, overwrite: bool, name: &str) -> Result<PathBuf, Failure> {
    let Some(out) = out else {
        return Ok(run_dir(name));
    };
    let used = match std::fs::read_dir(out) {
        Ok(mut entries) => entries.next().is_some(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => {
            return Err(super::failure::usage(anyhow::anyhow!(
                "--out {}: a file, not a directory; give a directory for the run's files",
                out.display()
            )))
        }
        Err(e) => {
            return Err(super::failure::usage(anyhow::anyhow!(
                "--out {}: cannot read it ({e})",
                out.display()
            )))
        }
    };
    if used && !overwrite {
        return Err(super::failure::usage(anyhow::anyhow!(
            "--out {}: the directory exists and is not empty (a run directory is never reused); \
             give a new one, or add --overwrite to replace its files",
            out.display()
        )));
    }
    Ok(out.to_path_buf())
}

/// Create the run directory `out` (and its parents); a failure names it.
pub fn create(out: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("creating the output directory {}", out.display()))
        .map_err(runtime)
}

/// Write `config.toml` (the configuration as used) into `out`, created if need be; its path.
pub fn write_config(source: &shared::config::ConfigFile, out: &Path) -> Result<PathBuf, Failure> {
    create(out)?;
    let path = out.join("config.toml");
    let text = toml::to_string_pretty(source).map_err(runtime)?;
    std::fs::write(&path, text)
        .with_context(|| format!("writing {}", path.display()))
        .map_err(runtime)?;
    Ok(path)
}

/// Write `value` as pretty JSON to `path`, ending with a newline.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), Failure> {
    let json = serde_json::to_string_pretty(value).map_err(runtime)?;
    std::fs::write(path, json + "\n")
        .with_context(|| format!("writing {}", path.display()))
        .map_err(runtime)
}

/// Where a finger's files go: the run directory for a hand of one, else its subdirectory.
pub fn finger_dir(
    hand: &shared::config::Hand,
    cfg: &shared::config::Config,
    out: &Path,
) -> PathBuf {
    if hand.fingers.len() > 1 {
        out.join(&cfg.finger_name)
    } else {
        out.to_path_buf()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn an_used_out_directory_is_refused_unless_overwrite() {
        let base = std::env::temp_dir().join(format!("hand-claim-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(&base).unwrap();
        let fresh = base.join("fresh");
        assert_eq!(claim(Some(&fresh), false, "x").unwrap(), fresh);
        assert!(claim(Some(&base), false, "x").is_ok(), "empty: usable");
        std::fs::write(base.join("f"), "").unwrap();
        assert_eq!(claim(Some(&base), true, "x").unwrap(), base);
        let e = claim(Some(&base), false, "x").unwrap_err();
        assert_eq!(e.code(), 2);
        assert!(e.to_string().contains("--overwrite"), "{e}");
        std::fs::create_dir_all(&fresh).unwrap();
        assert!(claim(Some(&fresh), false, "x").is_ok(), "empty: usable");
        std::fs::write(base.join("f"), "").unwrap();
        assert_eq!(
            claim(Some(&base.join("f")), true, "x").unwrap_err().code(),
            2
        );
        assert!(claim(None, false, "x").unwrap().starts_with("runs"));
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn a_run_directory_is_never_one_that_exists() {
        let name = format!("run-dir-test-{}", std::process::id());
        let base = std::path::PathBuf::from("runs").join(format!("{name}-{}", now_utc()));
        let second = std::path::PathBuf::from(format!("{}-2", base.display()));
        std::fs::create_dir_all(&base).unwrap();
        std::fs::create_dir_all(&second).unwrap();
        let fresh = run_dir(&name);
        let _ = std::fs::remove_dir(&base);
        let _ = std::fs::remove_dir(&second);
        // The directory only if this test made it (it fails when other runs are in it).
        let _ = std::fs::remove_dir("runs");
        assert!(fresh != base && fresh != second, "{}", fresh.display());
        assert!(!fresh.exists());
    }

    #[test]
    fn known_dates() {
        assert_eq!(super::format_utc(0), "19700101-000000");
        assert_eq!(super::format_utc(1_797_202_845), "20261213-230045");
        assert_eq!(super::format_utc(951_782_400), "20000229-000000");
    }
}
