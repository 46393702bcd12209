//! What `hand bench loop --gateway` runs beside the set: a `hand-gateway` on the bench's prefix
//! (Zenoh on a loopback port of its own, with `ros2` also ROS 2), at normal priority as it
//! would run on a controller box, started before the set (once it notifies `READY=1`, as its
//! systemd unit would wait for) and stopped after it.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crate::base::ready::Notify;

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

/// Start a gateway on `prefix` at `rate` Hz (listening on a free loopback port), once it is
/// ready; None for [`GatewayMode::Off`].
pub fn start(mode: GatewayMode, prefix: &str, rate: u32) -> Result<Option<Beside>> {
    if mode == GatewayMode::Off {
        return Ok(None);
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .context("finding a free loopback port for the gateway")?
        .port();
    let exe = crate::supervise::binary("hand-gateway")?;
    let mut cmd = Command::new(exe);
    cmd.args([
        "--prefix",
        prefix,
        "--rate",
        &rate.to_string(),
        "--listen",
        &format!("tcp/127.0.0.1:{port}"),
    ]);
    if mode == GatewayMode::Ros2 {
        // DDS as the environment says (unset: LOCALHOST, loopback only).
        cmd.arg("--ros2");
    }
    let notify = Notify::new()?;
    notify.pass_to(&mut cmd);
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .context("starting hand-gateway")?;
    let (tx, lines) = mpsc::channel();
    let out = child.stdout.take().context("the gateway's output")?;
    std::thread::spawn(move || {
        for l in BufReader::new(out).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    notify.wait_ready(&mut child, "hand-gateway", Duration::from_secs(30))?;
    Ok(Some(Beside { child, lines }))
}

impl Beside {
    /// Stop the gateway (SIGINT) and return its closing line.
    pub fn stop(mut self) -> Result<String> {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT);
        let status = self.child.wait().context("waiting for hand-gateway")?;
        let done = self
            .lines
            .recv_timeout(Duration::from_secs(1))
            .into_iter()
            .chain(self.lines.try_iter())
            .find(|l| l.contains("done:"))
            .unwrap_or_default();
        // 130: ended by the SIGINT, as asked.
        if status.code() != Some(130) {
            return Err(anyhow!("hand-gateway failed ({status}): {done}"));
        }
        Ok(done)
    }
}
