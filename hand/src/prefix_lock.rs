//! A set owns its prefix: the supervisor holds an exclusive `flock` on
//! `<runtime dir>/hand-<prefix>.lock` for as long as its set runs, with its PID written in the
//! file. A second `hand` on a live prefix is refused at once, naming the PID that holds it; a
//! lock left by a dead `hand` is free again (the kernel drops a dead process's flocks) and is
//! taken over with a note.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::PathBuf;

use anyhow::{anyhow, Context, Result};

/// The held lock; dropping it releases the prefix.
#[derive(Debug)]
pub struct PrefixLock {
    _file: File,
    pub path: PathBuf,
}

/// Where the lock files live: `$XDG_RUNTIME_DIR`, else the temporary directory.
fn lock_dir() -> PathBuf {
    std::env::var_os("XDG_RUNTIME_DIR")
        .map(PathBuf::from)
        .filter(|d| d.is_dir())
        .unwrap_or_else(std::env::temp_dir)
}

/// Whether a PID names a live process.
fn alive(pid: i32) -> bool {
    // Signal "none" only checks that the process exists.
    pid > 0 && nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None).is_ok()
}

/// Take the prefix, or say who holds it. `Err` carries a message for the operator.
pub fn take(prefix: &str) -> Result<PrefixLock> {
    let path = lock_dir().join(format!("hand-{prefix}.lock"));
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("opening the prefix lock {}", path.display()))?;
    let mut before = String::new();
    let _ = file.read_to_string(&mut before);
    let holder: Option<i32> = before.trim().parse().ok();
    let locked = match file.try_lock() {
        Ok(()) => true,
        Err(std::fs::TryLockError::WouldBlock) => false,
        Err(std::fs::TryLockError::Error(e)) => {
            return Err(anyhow!(
                "cannot lock the prefix lock {}: {e}",
                path.display()
            ))
        }
    };
    if !locked {
        let who = holder.map_or("another hand".to_string(), |p| format!("hand (PID {p})"));
        return Err(anyhow!(
            "prefix `{prefix}` is in use by {who}, lock {}; stop that set or choose another prefix (--prefix or ipc.prefix)",
            path.display()
        ));
    }
    if let Some(pid) = holder.filter(|p| !alive(*p) && *p != std::process::id() as i32) {
        eprintln!(
            "hand: note: prefix `{prefix}` was last held by PID {pid}, which is gone; taking it over"
        );
    }
    file.set_len(0)?;
    file.rewind()?;
    write!(file, "{}", std::process::id())?;
    file.flush()?;
    Ok(PrefixLock { _file: file, path })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_and_the_first_release_frees_the_prefix() {
        let prefix = format!("lock-test-{}", std::process::id());
        let first = take(&prefix).unwrap();
        // flock is per open file description: a second open in the same process conflicts too.
        let second = take(&prefix).unwrap_err().to_string();
        assert!(
            second.contains(&prefix) && second.contains("in use by hand (PID"),
            "{second}"
        );
        drop(first);
        let again = take(&prefix).unwrap();
        let _ = std::fs::remove_file(&again.path);
    }
}
