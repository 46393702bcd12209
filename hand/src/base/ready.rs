//! Readiness as systemd reads it (`Type=notify`), for a child `hand` starts: a datagram socket
//! of its own passed as `NOTIFY_SOCKET`, on which the child sends `READY=1` once it is up.

use std::os::unix::fs::DirBuilderExt;
use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::process::{Child, Command};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context, Result};

/// A notification socket in a private directory, removed when dropped.
pub struct Notify {
    socket: UnixDatagram,
    dir: PathBuf,
}

impl Notify {
    /// A socket nobody else has (under the temporary directory, mode 0700).
    pub fn new() -> Result<Self> {
        static N: AtomicU64 = AtomicU64::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("hand-notify-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&dir)
            .with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join("notify");
        let socket = UnixDatagram::bind(&path)
            .with_context(|| format!("binding the notification socket {}", path.display()))?;
        socket.set_read_timeout(Some(Duration::from_millis(100)))?;
        Ok(Notify { socket, dir })
    }

    /// Give the child this socket (as systemd would).
    pub fn pass_to(&self, cmd: &mut Command) {
        cmd.env("NOTIFY_SOCKET", self.dir.join("notify"));
    }

    /// Wait until `child` says `READY=1`; fails when it exits first or `within` runs out.
    pub fn wait_ready(&self, child: &mut Child, what: &str, within: Duration) -> Result<()> {
        let start = Instant::now();
        let mut buf = [0u8; 4096];
        loop {
            if let Ok(n) = self.socket.recv(&mut buf) {
                let text = String::from_utf8_lossy(&buf[..n]);
                if text.lines().any(|l| l == "READY=1") {
                    return Ok(());
                }
            }
            if let Some(status) = child.try_wait()? {
                return Err(anyhow!("{what} exited before it was ready ({status})"));
            }
            if start.elapsed() > within {
                let _ = child.kill();
                let _ = child.wait();
                return Err(anyhow!(
                    "{what} was not ready within {} s",
                    within.as_secs()
                ));
            }
        }
    }
}

impl Drop for Notify {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_is_ready_when_it_says_so_and_not_before() {
        let n = Notify::new().unwrap();
        let mut cmd = Command::new("sh");
        // A shell cannot send a datagram; python3 can, and is on every box these tests run on.
        cmd.args(["-c", "sleep 0.2; python3 -c \"import os,socket; s=socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM); s.sendto(b'STATUS=up\\nREADY=1', os.environ['NOTIFY_SOCKET'])\"; sleep 5"]);
        n.pass_to(&mut cmd);
        let mut child = cmd.spawn().unwrap();
        n.wait_ready(&mut child, "the child", Duration::from_secs(20))
            .unwrap();
        assert!(child.try_wait().unwrap().is_none(), "ready while it runs");
        let _ = child.kill();
        let _ = child.wait();
        let mut early = Command::new("true").spawn().unwrap();
        let e = n
            .wait_ready(&mut early, "true", Duration::from_secs(20))
            .unwrap_err();
        assert!(e.to_string().contains("exited before"), "{e}");
    }
}
