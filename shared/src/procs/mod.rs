//! The logic of the three processes of the simulated set (reference-gen, controller,
//! plant-sim). Each binary's `main` parses its arguments and calls `run` here.
//!
//! Start-up is race-free without counting subscribers: every process creates its subscribers
//! before its publisher, so a publisher on a stream proves that its process has subscribed to
//! everything it needs. Each process waits for the publishers of the other two before it sends
//! anything (the recorder subscribes before the set starts).

pub mod bridge;
pub mod cli;
pub mod controller;
pub mod plant;
pub mod plant_side;
pub mod refgen;
mod serial_line;
pub mod wake;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use thiserror::Error;

use crate::config::{self, Config, ConfigError, Mode, Wake};
use crate::ipc::{Bus, IpcError};

/// What every process of the set is started with.
#[derive(Debug, Clone)]
pub struct ProcArgs {
    /// The run's configuration file.
    pub config: PathBuf,
    /// Overrides of the configuration's `ipc` keys.
    pub prefix: Option<String>,
    pub mode: Option<Mode>,
    pub wake: Option<Wake>,
    /// Seconds to wait for the stop request after the last period (default 10).
    pub linger: f64,
    /// Serial port (servo-bridge only; overrides `servo.port`).
    pub port: Option<String>,
}

/// Why a process stopped with an error.
#[derive(Debug, Error)]
pub enum ProcError {
    /// Bad configuration or arguments (exit 2).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Transport failures (exit 1).
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Anything else at run time (exit 1).
    #[error("{0}")]
    Runtime(String),
}

impl ProcError {
    pub fn exit_code(&self) -> i32 {
        match self {
            ProcError::Config(_) => 2,
            _ => 1,
        }
    }
}

/// The loaded configuration with the overrides applied, and the bus it implies; applies the
/// process's real-time request and reports the outcome in one line.
pub fn setup(process: &str, args: &ProcArgs) -> Result<(Config, Bus), ProcError> {
    let mut cfg = config::load(&args.config)?;
    if let Some(p) = &args.prefix {
        config::check_name(&args.config, "--prefix", p)?;
        cfg.prefix = p.clone();
    }
    if let Some(m) = args.mode {
        cfg.mode = m;
    }
    if let Some(w) = args.wake {
        cfg.wake = w;
    }
    let outcome = crate::rt::apply(process, &cfg.source.realtime.request(process));
    eprintln!("{}", outcome.line);
    let bus = Bus {
        prefix: cfg.prefix.clone(),
        finger: cfg.finger_name.clone(),
        lossless: cfg.mode == Mode::Lockstep,
    };
    Ok((cfg, bus))
}

thread_local! {
    static IN_LOOP: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// True while the calling thread is inside a process's periodic loop (what the allocation test
/// of the loops watches).
pub fn in_periodic_loop() -> bool {
    IN_LOOP.try_with(|c| c.get()).unwrap_or(false)
}

/// Marks the calling thread as inside its periodic loop until dropped.
pub(crate) struct LoopGuard;

impl LoopGuard {
    pub(crate) fn enter() -> Self {
        IN_LOOP.with(|c| c.set(true));
        LoopGuard
    }
}

impl Drop for LoopGuard {
    fn drop(&mut self) {
        let _ = IN_LOOP.try_with(|c| c.set(false));
    }
}

/// Wait (up to `ipc.peer_timeout`) until each `(service, hint, publishers)` stream has a
/// publisher, which proves its process has subscribed to everything it needs; the timeout error
/// names the first stream still missing one and the hint says which process to start.
pub(crate) fn wait_for_publishers(
    peers: &[(&str, &str, &dyn Fn() -> usize)],
    cfg: &Config,
    stop: &AtomicBool,
) -> Result<(), ProcError> {
    let mut ready: Vec<_> = peers
        .iter()
        .map(|(_, _, count)| move || count() >= 1)
        .collect();
    let mut conditions: Vec<(&str, &str, &str, &mut dyn FnMut() -> bool)> = peers
        .iter()
        .zip(ready.iter_mut())
        .map(|((name, hint, _), r)| (*name, "a publisher", *hint, r as &mut dyn FnMut() -> bool))
        .collect();
    crate::ipc::wait_for_peers(
        &mut conditions,
        Duration::from_secs_f64(cfg.peer_timeout),
        &|| stopped(stop),
    )?;
    Ok(())
}

/// Poll interval of blocking waits, so a stop request is seen quickly.
pub use wake::WAIT_SLICE;

pub(crate) fn stopped(stop: &AtomicBool) -> bool {
    stop.load(Ordering::Relaxed)
}

/// After the last period: wait for the stop request (the supervisor's SIGTERM) so the last
/// samples stay available until everyone has them; give up after `linger` seconds.
pub(crate) fn linger(stop: &AtomicBool, linger: f64) {
    let start = Instant::now();
    while !stopped(stop) && start.elapsed().as_secs_f64() < linger {
        std::thread::sleep(WAIT_SLICE);
    }
}
