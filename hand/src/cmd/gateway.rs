//! `hand gateway …`: the gateway is a process of its own (`hand-gateway`, beside `hand`);
//! this command becomes it, with the same arguments (`hand gateway --help` is its help).

use std::ffi::OsString;
use std::os::unix::process::CommandExt;

use anyhow::anyhow;

use crate::base::failure::{runtime, Failure};

/// Replace this process with `hand-gateway ARGS` (with `hand`'s -v/-q passed on): its signals,
/// its readiness and its exit code are the command's. Returns only when it cannot start.
pub fn gateway(args: Vec<OsString>, verbose: u8, quiet: bool) -> Result<(), Failure> {
    let path = crate::supervise::binary("hand-gateway").map_err(runtime)?;
    let mut cmd = std::process::Command::new(&path);
    for _ in 0..verbose {
        cmd.arg("-v");
    }
    if quiet {
        cmd.arg("-q");
    }
    let e = cmd.args(args).exec();
    Err(runtime(anyhow!("cannot start {}: {e}", path.display())))
}
