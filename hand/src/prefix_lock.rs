//! A set owns its prefix: the supervisor holds an exclusive `flock` on
//! `<runtime dir>/hand-<prefix>.lock` for as long as its set runs, with its PID written in the
//! file, and removes the file when the set ends. A second `hand` on a live prefix is refused at
//! once, naming the PID that holds it; a lock left by a dead `hand` is free again (the kernel
//! drops a dead process's flocks) and is taken over with a note.
//!
//! The runtime directory is one only the user can write: `$XDG_RUNTIME_DIR` when it is such a
//! directory, else `<tmp>/hand-<uid>`, created with mode 0700 and checked (a directory, not a
//! symlink, owned by the user, no access for others) before use. The lock file is opened with
//! `O_NOFOLLOW`, so a symlink planted there is refused, never written through.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};

/// The held lock; dropping it removes the file and releases the prefix.
#[derive(Debug)]
pub struct PrefixLock {
    file: File,
    pub path: PathBuf,
}

impl Drop for PrefixLock {
    fn drop(&mut self) {
        // Removed while still locked: a `hand` waiting on this file finds, once it has the
        // lock, that the path is no longer its file, and opens the path anew.
        if same_file(&self.file, &self.path) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Whether `path` names the open `file` (not a file created there since, nor a symlink).
fn same_file(file: &File, path: &Path) -> bool {
    match (file.metadata(), std::fs::symlink_metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// Whether `dir` is a directory of this user that nobody else can write to.
fn private_dir(dir: &Path) -> Result<(), String> {
    let m = std::fs::symlink_metadata(dir).map_err(|e| e.to_string())?;
    let uid = nix::unistd::geteuid().as_raw();
    if !m.file_type().is_dir() {
        return Err("not a directory (a symlink or a file)".into());
    }
    if m.uid() != uid {
        return Err(format!(
            "owned by uid {}, not by this user ({uid})",
            m.uid()
        ));
    }
    if m.mode() & 0o022 != 0 {
        return Err(format!("writable by others (mode {:o})", m.mode() & 0o777));
    }
    Ok(())
}

/// Where the lock files live: `$XDG_RUNTIME_DIR` if it is private, else `<tmp>/hand-<uid>`,
/// made with mode 0700 if absent and refused if it is not private.
pub fn lock_dir() -> Result<PathBuf> {
    if let Some(d) = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from) {
        if private_dir(&d).is_ok() {
            return Ok(d);
        }
    }
    let uid = nix::unistd::geteuid().as_raw();
    let dir = std::env::temp_dir().join(format!("hand-{uid}"));
    match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => {
            return Err(anyhow!(
                "cannot create the runtime directory {}: {e}",
                dir.display()
            ))
        }
    }
    private_dir(&dir).map_err(|why| {
        anyhow!(
            "the runtime directory {} is {why}: it is not used for the prefix locks; remove it, \
             or set XDG_RUNTIME_DIR to a directory only you can write",
            dir.display()
        )
    })?;
    Ok(dir)
}

/// Whether a PID names a live process.
fn alive(pid: i32) -> bool {
    // Signal "none" only checks that the process exists.
    pid > 0 && nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None).is_ok()
}

/// Open (or create, mode 0600) the lock file without following a symlink.
fn open_lock(path: &Path) -> Result<File> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
        .map_err(|e| match e.raw_os_error() {
            Some(libc::ELOOP) => anyhow!(
                "the prefix lock {} is a symlink: refused (it is never written through); remove it",
                path.display()
            ),
            _ => anyhow!("opening the prefix lock {}: {e}", path.display()),
        })
}

/// Take the prefix, or say who holds it. `Err` carries a message for the operator.
pub fn take(prefix: &str) -> Result<PrefixLock> {
    let path = lock_dir()?.join(format!("hand-{prefix}.lock"));
    // A holder that ended removes the file after we opened it: open the path anew.
    for _ in 0..100 {
        let mut file = open_lock(&path)?;
        let mut before = String::new();
        let _ = file.read_to_string(&mut before);
        let holder: Option<i32> = before.trim().parse().ok();
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let who = holder.map_or("another hand".to_string(), |p| format!("hand (PID {p})"));
                return Err(anyhow!(
                    "prefix `{prefix}` is in use by {who}, lock {}; stop that set or choose another prefix (--prefix or ipc.prefix)",
                    path.display()
                ));
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(anyhow!(
                    "cannot lock the prefix lock {}: {e}",
                    path.display()
                ))
            }
        }
        if !same_file(&file, &path) {
            continue;
        }
        if let Some(pid) = holder.filter(|p| !alive(*p) && *p != std::process::id() as i32) {
            eprintln!(
                "hand: note: prefix `{prefix}` was last held by PID {pid}, which is gone; taking it over"
            );
        }
        file.set_len(0)?;
        file.rewind()?;
        write!(file, "{}", std::process::id())?;
        file.flush()
            .with_context(|| format!("writing {}", path.display()))?;
        return Ok(PrefixLock { file, path });
    }
    Err(anyhow!(
        "the prefix lock {} kept changing under us",
        path.display()
    ))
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
        let path = first.path.clone();
        drop(first);
        assert!(!path.exists(), "the lock file is removed with the lock");
        let again = take(&prefix).unwrap();
        assert!(again.path.exists());
    }

    #[test]
    fn a_symlink_in_the_lock_s_place_is_refused_and_its_target_untouched() {
        let prefix = format!("lock-link-{}", std::process::id());
        let dir = std::env::temp_dir().join(format!("hand-lock-victim-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let victim = dir.join("victim");
        std::fs::write(&victim, "keep\n").unwrap();
        let path = lock_dir().unwrap().join(format!("hand-{prefix}.lock"));
        std::os::unix::fs::symlink(&victim, &path).unwrap();
        let e = take(&prefix).unwrap_err().to_string();
        assert!(e.contains("symlink"), "{e}");
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep\n");
        let _ = std::fs::remove_file(&path);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_runtime_directory_is_private() {
        let d = lock_dir().unwrap();
        private_dir(&d).unwrap();
    }
}
