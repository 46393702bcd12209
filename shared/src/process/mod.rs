//! The plumbing every process of the set shares: which process it is, what it is started
//! with, its configuration with the overrides applied, the wait for its peers, and the
//! markers of its periodic loop. Each process's own logic is in its crate.
//!
//! Start-up is race-free without counting subscribers: every process creates its subscribers
//! before its publisher, so a publisher on a stream proves that its process has subscribed to
//! everything it needs. Each process waits for the publishers of the other two before it sends
//! anything (the recorder subscribes before the set starts).

pub mod plant_side;
pub mod resume;
pub mod sd;
pub mod wake;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use thiserror::Error;

pub use crate::config::ConfigError;
use crate::config::{self, Config, Mode, Wake};
use crate::ipc::{Bus, IpcError};

pub use crate::config::ProcessKind;
pub use resume::Resume;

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
    /// The finger of the hand this process serves (controller only; needed when the hand has
    /// several).
    pub finger: Option<String>,
    /// Log verbosity: −1 quiet, 0 normal, 1 debug, 2 trace.
    pub verbosity: i8,
    /// The state each finger's twin starts from (servo-bridge only: a restarted bridge goes on
    /// from the last state the set published).
    pub resume: Vec<Resume>,
}

impl ProcArgs {
    /// Started with `config` and nothing overridden.
    pub fn new(config: impl Into<PathBuf>) -> Self {
        ProcArgs {
            config: config.into(),
            prefix: None,
            mode: None,
            wake: None,
            linger: 10.0,
            port: None,
            finger: None,
            verbosity: 0,
            resume: Vec::new(),
        }
    }

    /// The command line that starts a process with these arguments (the inverse of the
    /// processes' parsers).
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = vec!["--config".into(), self.config.clone().into()];
        let mut opt = |k: &str, v: Option<String>| {
            if let Some(v) = v {
                a.push(k.into());
                a.push(v.into());
            }
        };
        opt("--prefix", self.prefix.clone());
        opt("--mode", self.mode.map(|m| m.name().to_string()));
        opt("--wake", self.wake.map(|w| w.name().to_string()));
        opt("--linger", Some(self.linger.to_string()));
        opt("--port", self.port.clone());
        opt("--finger", self.finger.clone());
        for r in &self.resume {
            opt("--resume", Some(r.to_string()));
        }
        match self.verbosity {
            ..=-1 => a.push("-q".into()),
            0 => {}
            1 => a.push("-v".into()),
            _ => a.push("-vv".into()),
        }
        a
    }

    /// The overrides these arguments carry.
    pub fn overrides(&self) -> config::Overrides {
        config::Overrides {
            prefix: self.prefix.clone(),
            mode: self.mode,
            wake: self.wake,
            variant: None,
            schedule: None,
        }
    }
}

/// Why a process stopped with an error.
#[derive(Debug, Error)]
pub enum ProcError {
    /// Bad configuration or arguments (exit 2).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A bad command line: what is wrong and what would fix it (exit 2).
    #[error("{0}")]
    Usage(String),
    /// Transport failures (exit 1).
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Anything else at run time (exit 1).
    #[error("{0}")]
    Runtime(String),
    /// A step of the process's own logic failed at run time (exit 1).
    #[error("{what}")]
    Step {
        what: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl ProcError {
    pub fn exit_code(&self) -> i32 {
        match self {
            ProcError::Config(_) | ProcError::Usage(_) => 2,
            _ => 1,
        }
    }
}

/// The loaded configuration with the overrides applied, and the bus it implies; applies the
/// process's real-time request and reports the outcome in one line.
pub fn setup(process: ProcessKind, args: &ProcArgs) -> Result<(Config, Bus), ProcError> {
    let hand = config::load_hand(&args.config)?;
    let cfg = hand.select(args.finger.as_deref(), &args.config)?;
    let mut fingers = setup_fingers(process, args, vec![cfg])?;
    Ok(fingers.remove(0))
}

/// [`setup`] for a process that serves every finger of the hand (reference-gen, plant-sim):
/// each finger's configuration and services.
pub fn setup_hand(process: ProcessKind, args: &ProcArgs) -> Result<Vec<(Config, Bus)>, ProcError> {
    let hand = config::load_hand(&args.config)?;
    setup_fingers(process, args, hand.fingers)
}

fn setup_fingers(
    process: ProcessKind,
    args: &ProcArgs,
    fingers: Vec<Config>,
) -> Result<Vec<(Config, Bus)>, ProcError> {
    let mut out = Vec::with_capacity(fingers.len());
    for mut cfg in fingers {
        cfg.apply(&args.overrides(), &args.config)?;
        let bus = Bus::of(&cfg);
        out.push((cfg, bus));
    }
    crate::notice::start();
    if let Some((cfg, _)) = out.first() {
        crate::ipc::set_node_timeout(Duration::from_secs_f64(cfg.peer_timeout));
        let rt = &cfg.source.realtime;
        // Asked before the request is applied: the layout picks from the CPUs allowed now.
        let laid_out = rt.laid_out(process);
        let outcome = crate::rt::apply(process.name(), &rt.request(process));
        let line = outcome.line.as_str();
        let prefix = format!("{}: ", process.name());
        let why = if laid_out {
            " (its CPU from realtime.layout = \"split\")"
        } else {
            ""
        };
        tracing::info!(
            "{}{why}",
            line.strip_prefix(prefix.as_str()).unwrap_or(line)
        );
    }
    Ok(out)
}

pub use crate::probe::{in_periodic_loop, LoopGuard};

/// Wait (up to `ipc.peer_timeout`) until each `(service, hint, publishers)` stream has a
/// publisher, which proves its process has subscribed to everything it needs; the timeout error
/// names the first stream still missing one and the hint says which process to start.
pub fn wait_for_publishers(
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

/// A peer whose publisher left may come back within `ipc.peer_timeout` (a restart by the
/// supervisor, `[supervise]`); only after that is it gone.
pub struct Absence {
    since: Option<std::time::Instant>,
    timeout: Duration,
}

impl Absence {
    pub fn new(cfg: &Config) -> Self {
        Absence {
            since: None,
            timeout: Duration::from_secs_f64(cfg.peer_timeout),
        }
    }

    /// A sample came: the peer is there.
    pub fn back(&mut self) {
        self.since = None;
    }

    /// Whether the peer has been gone longer than the timeout (`present`: the stream has a
    /// publisher now).
    pub fn gone(&mut self, present: bool) -> bool {
        if present {
            self.since = None;
            return false;
        }
        let since = *self.since.get_or_insert_with(std::time::Instant::now);
        since.elapsed() > self.timeout
    }
}

pub fn stopped(stop: &AtomicBool) -> bool {
    stop.load(Ordering::Relaxed)
}

/// After the last period: wait for the stop request (the supervisor's SIGTERM) so the last
/// samples stay available until everyone has them; give up after `linger` seconds.
pub fn linger(stop: &AtomicBool, linger: f64) {
    let start = Instant::now();
    while !stopped(stop) && start.elapsed().as_secs_f64() < linger {
        std::thread::sleep(WAIT_SLICE);
    }
}
