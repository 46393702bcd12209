//! What `hand bench loop --gateway` runs beside the set: a `hand gateway` on the bench's prefix
//! (Zenoh on a loopback port of its own, with `ros2` also ROS 2), at normal priority as it
//! would run on a controller box, started before the set and stopped after it.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context, Result};
use serde::Serialize;

/// Whether and how a trial runs a gateway beside the set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GatewayMode {
    /// No gateway.
    Off,
    /// A gateway republishing on Zenoh.
    Zenoh,
    /// A gateway republishing on Zenoh and ROS 2.
    Ros2,
}

impl GatewayMode {
    pub fn name(self) -> &'static str {
        match self {
            GatewayMode::Off => "off",
            GatewayMode::Zenoh => "zenoh",
            GatewayMode::Ros2 => "ros2",
        }
    }
}

/// A running gateway and its output lines.
pub struct Beside {
    child: Child,
    lines: mpsc::Receiver<String>,
}

/// Start a gateway on `prefix` at `rate` Hz (listening on a free loopback port), once it says
/// it republishes; None for [`GatewayMode::Off`].
pub fn start(mode: GatewayMode, prefix: &str, rate: u32) -> Result<Option<Beside>> {
    if mode == GatewayMode::Off {
        return Ok(None);
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .context("finding a free loopback port for the gateway")?
        .port();
    let exe = std::env::current_exe().context("locating the hand binary")?;
    let mut cmd = Command::new(exe);
    cmd.args([
        "gateway",
        "--prefix",
        prefix,
        "--rate",
        &rate.to_string(),
        "--listen",
        &format!("tcp/127.0.0.1:{port}"),
    ]);
    if mode == GatewayMode::Ros2 {
        cmd.arg("--ros2");
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .context("starting hand gateway")?;
    let (tx, lines) = mpsc::channel();
    let out = child.stdout.take().context("the gateway's output")?;
    std::thread::spawn(move || {
        for l in BufReader::new(out).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    let start = Instant::now();
    loop {
        match lines.recv_timeout(Duration::from_millis(100)) {
            Ok(l) if l.contains("republishing") => break,
            Ok(_) => {}
            Err(_) if start.elapsed() > Duration::from_secs(30) => {
                let _ = child.kill();
                return Err(anyhow!("hand gateway did not start within 30 s"));
            }
            Err(_) => {}
        }
        if let Some(status) = child.try_wait()? {
            return Err(anyhow!("hand gateway exited at start ({status})"));
        }
    }
    Ok(Some(Beside { child, lines }))
}

impl Beside {
    /// Stop the gateway (SIGINT) and return its closing line.
    pub fn stop(mut self) -> Result<String> {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT);
        let status = self.child.wait().context("waiting for hand gateway")?;
        let done = self
            .lines
            .recv_timeout(Duration::from_secs(1))
            .into_iter()
            .chain(self.lines.try_iter())
            .find(|l| l.contains("done:"))
            .unwrap_or_default();
        if !status.success() {
            return Err(anyhow!("hand gateway failed ({status}): {done}"));
        }
        Ok(done)
    }
}
