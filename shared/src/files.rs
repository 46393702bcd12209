//! Reading the files a user hands the project (configurations, recorded references) with
//! bounds: only a regular file (a FIFO, a device such as `/dev/zero` or a directory is refused
//! before anything is read, so nothing blocks or grows without end) and at most a documented
//! size.

use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Largest configuration file (bytes): 1 MiB.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// Largest recorded reference file (bytes): 512 MiB (10 million rows of five joints).
pub const MAX_RECORDED_BYTES: u64 = 512 << 20;

fn invalid(message: String) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidInput, message)
}

/// The text of the regular file at `path`, of at most `limit` bytes.
pub fn read_text(path: &Path, limit: u64) -> std::io::Result<String> {
    // Opened without blocking (a FIFO would wait for a writer), then checked by its descriptor.
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(nix::libc::O_NONBLOCK)
        .open(path)?;
    let meta = f.metadata()?;
    if !meta.is_file() {
        return Err(invalid(
            "not a regular file (a FIFO, a device or a directory is not read)".into(),
        ));
    }
    if meta.len() > limit {
        return Err(invalid(format!(
            "{} bytes, more than the {limit} bytes allowed",
            meta.len()
        )));
    }
    let mut text = String::new();
    // The size was checked; a file that grows while it is read is still cut at the limit.
    f.take(limit + 1).read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(invalid(format!("more than the {limit} bytes allowed")));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_bounded_regular_files_are_read() {
        let dir = std::env::temp_dir().join(format!("hand-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = dir.join("ok.toml");
        std::fs::write(&ok, "a = 1\n").unwrap();
        assert_eq!(read_text(&ok, 100).unwrap(), "a = 1\n");
        let err = read_text(&ok, 3).unwrap_err().to_string();
        assert!(err.contains("6 bytes, more than the 3"), "{err}");
        for p in [Path::new("/dev/zero"), dir.as_path()] {
            let err = read_text(p, 100).unwrap_err().to_string();
            assert!(err.contains("not a regular file"), "{}: {err}", p.display());
        }
        let fifo = dir.join("fifo");
        nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).unwrap();
        let err = read_text(&fifo, 100).unwrap_err().to_string();
        assert!(err.contains("not a regular file"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
