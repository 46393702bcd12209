//! `hand sim`: the simulated finger, as a process set over iceoryx2 (default) or in-process.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::latency::StageSummary;
use crate::summary::{RunLabel, Summary};
use anyhow::{anyhow, Context};
use clap::Args;
use serde::Serialize;
use shared::config::{self, Config, Hand, Mode, Wake};
use shared::sdre::Variant;

use crate::failure::{runtime, usage, Failure};
use crate::recorder::StreamStats;

#[derive(Debug, Args)]
pub struct SimArgs {
    /// Configuration file (default: the built-in thumb-sine-preview).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Run reference, controller and plant in this one process (the offline design loop).
    #[arg(long)]
    pub in_process: bool,
    /// lockstep | realtime (overrides `ipc.mode`).
    #[arg(long)]
    pub mode: Option<Mode>,
    /// event | spin (overrides `ipc.wake`).
    #[arg(long)]
    pub wake: Option<Wake>,
    /// Service name prefix (overrides `ipc.prefix`).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Output directory (default: runs/<name>-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override the configuration's controller variant.
    #[arg(long)]
    pub variant: Option<Variant>,
    /// measured | predicted: override `controller.schedule` (when the SDRE is solved).
    #[arg(long)]
    pub schedule: Option<config::Schedule>,
    /// With --in-process: the finger of a hand of several to run alone.
    #[arg(long)]
    pub finger: Option<String>,
}

/// One paragraph describing a configuration.
pub fn describe_config(cfg: &Config) -> String {
    format!(
        "{}: {} finger ({} joints), {} reference, variant {} ({} schedule), period {} s, duration {} s ({} periods), preview {} points × {} s, {} mode",
        cfg.name,
        cfg.finger_name,
        cfg.joints(),
        cfg.reference_name,
        cfg.variant.name(),
        cfg.prediction.schedule.name(),
        cfg.period,
        cfg.duration,
        cfg.steps(),
        cfg.preview_points,
        cfg.preview_spacing,
        cfg.mode.name()
    )
}

/// The hand with the command line's overrides, recorded as used.
pub(crate) fn resolve_hand(args: &SimArgs) -> Result<Hand, Failure> {
    let mut hand = match &args.config {
        Some(p) => config::load_hand(p).map_err(usage)?,
        None => Hand::from(config::builtin_default()),
    };
    let o = config::Overrides {
        prefix: args.prefix.clone(),
        mode: args.mode,
        wake: args.wake,
        variant: args.variant,
        schedule: args.schedule,
    };
    hand.apply(&o, Path::new("the command line"))
        .map_err(usage)?;
    Ok(hand)
}

/// The one finger's configuration with the command line's overrides (`--finger` picks one of
/// a hand of several).
pub(crate) fn resolve(args: &SimArgs) -> Result<Config, Failure> {
    let origin = args
        .config
        .clone()
        .unwrap_or_else(|| "the command line".into());
    resolve_hand(args)?
        .select(args.finger.as_deref(), &origin)
        .map_err(usage)
}

/// The summary of a run, as printed and as `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    #[serde(flatten)]
    pub meta: crate::meta::Meta,
    #[serde(flatten)]
    pub summary: Summary,
    /// `in-process`, `lockstep` or `realtime`.
    pub mode: String,
    pub wall_time_s: f64,
    /// Per stream (process runs only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub streams: Vec<StreamStats>,
    /// Periods missing a reference, state or command sample (process runs only).
    pub missing_periods: usize,
    /// Samples of periods already written or given up: repeated or out of order.
    pub late_samples: usize,
    /// Samples the recorder dropped because its writer fell behind (the disk stalled).
    pub recorder_dropped: u64,
    pub failed_steps: usize,
    /// Per-stage latency (process runs only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub latency: Vec<StageSummary>,
    /// What the servo outputs did (runs with the servo bridge).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub servo_outputs: Option<OutputTimes>,
    /// Resident memory of every process once the set was warm and at the end (process runs).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub memory: Vec<crate::memory::ProcessMemory>,
    /// Every restart of a failed process (`[supervise] restart = "on-failure"`).
    pub restarts: Vec<crate::restart::RestartRecord>,
    /// A recording over Zenoh (`hand record --zenoh`): where from and at what decimation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remote: Option<RemoteInfo>,
}

/// Where a recording over Zenoh came from.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RemoteInfo {
    /// The `--zenoh` endpoint or configuration file.
    pub zenoh: String,
    /// The gateway's decimation rate (Hz per stream, in the set's time; 0 = every sample).
    pub decimation_hz: u32,
    /// Messages that were not samples of the gateway's binary layout.
    pub undecodable: u64,
    /// Samples refused as untrusted (no gateway alive, a value not finite, out of the
    /// gateway's sequence): never recorded.
    pub rejected: u64,
}

/// How long the servo outputs tracked, held and were safe, from the frames the bridge wrote
/// (each lasting one servo frame period), and the frames that never reached the board.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct OutputTimes {
    pub track_s: f64,
    pub hold_s: f64,
    pub safe_s: f64,
    pub frames: usize,
    /// Frames with no write stamps: the port was down, or a newer frame superseded them.
    pub frames_not_written: usize,
    /// Time between the first and the last frame in which the bridge wrote no frame at all
    /// (a hung or restarting bridge), s.
    pub silent_s: f64,
    /// From the first frame to the last, the time the board was not driven by tracking frames
    /// that were written: held, released or parked, not written, or silent (s).
    pub untracked_s: f64,
    /// `untracked_s` as a share of that span (0 to 1); above `servo.max_untracked` the run
    /// fails.
    pub untracked_share: f64,
    /// Every channel: the written frames whose pulse was clipped at its limits.
    pub channels: Vec<ChannelClipping>,
}

/// A channel's clipped frames in a run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ChannelClipping {
    pub channel: u32,
    pub finger: String,
    pub frames_at_min: u64,
    pub frames_at_max: u64,
    /// The largest excess of the pulse asked over the limit, µs and in the channel's angle.
    pub largest_excess_us: f64,
    pub largest_excess_rad: f64,
}

impl OutputTimes {
    pub fn of(c: &crate::recorder::OutputCounts, cfg: &shared::config::Config) -> Self {
        let period = 1.0 / cfg.servo.frame_rate;
        let channels = cfg
            .servo
            .channels
            .iter()
            .zip(&c.clip)
            .map(|(m, k)| ChannelClipping {
                channel: m.channel as u32,
                finger: cfg.finger_name.clone(),
                frames_at_min: k.at_min,
                frames_at_max: k.at_max,
                largest_excess_us: k.largest_us,
                largest_excess_rad: k.largest_us / m.gain,
            })
            .collect();
        let span = match c.frames {
            0 => 0.0,
            _ => c.last_ns.saturating_sub(c.first_ns) as f64 * 1e-9 + period,
        };
        let covered = c.frames as f64 * period;
        let tracked = c.track.saturating_sub(c.track_not_written) as f64 * period;
        let untracked = (span - tracked).max(0.0);
        OutputTimes {
            track_s: c.track as f64 * period,
            hold_s: c.hold as f64 * period,
            safe_s: c.safe as f64 * period,
            frames: c.frames as usize,
            frames_not_written: c.not_written as usize,
            silent_s: (span - covered).max(0.0),
            untracked_s: untracked,
            untracked_share: if span > 0.0 { untracked / span } else { 0.0 },
            channels,
        }
    }
}

impl Report {
    /// The report of what `recorder` saw and wrote (`recorded`), labelled; the servo outputs,
    /// memory and restarts are the caller's to add.
    pub fn recorded(
        meta: crate::meta::Meta,
        label: &RunLabel,
        mode: &str,
        wall_time_s: f64,
        recorder: &crate::recorder::Recorder,
        recorded: &crate::recorder::Recorded,
    ) -> Self {
        Report {
            meta,
            summary: recorded.written.summary.finish(label),
            mode: mode.to_string(),
            wall_time_s,
            streams: recorder.stats(),
            missing_periods: recorded.written.missing_periods,
            late_samples: recorded.written.late_samples,
            recorder_dropped: recorded.dropped,
            failed_steps: recorder.failed_steps,
            latency: recorder
                .stages
                .iter()
                .map(|s| s.summary())
                .filter(|s| s.count > 0)
                .collect(),
            servo_outputs: None,
            memory: Vec::new(),
            restarts: Vec::new(),
            remote: None,
        }
    }

    pub fn print(&self) {
        print!("{}", self.summary.table());
        if !self.streams.is_empty() {
            println!("stream                          sent  received  lost  lost by consumer  rejected by consumer  deadline misses");
            for s in &self.streams {
                println!(
                    "{:<28} {:>7} {:>9} {:>5} {:>17} {:>21} {:>16}",
                    s.stream,
                    s.sent,
                    s.received,
                    s.lost,
                    s.lost_by_consumer,
                    s.rejected_by_consumer,
                    s.deadline_misses
                );
            }
        }
        if !self.latency.is_empty() {
            print!("{}", crate::latency::table(&self.latency));
        }
        if self.missing_periods > 0 {
            println!(
                "{} periods lack a sample and are not in trajectory.csv",
                self.missing_periods
            );
        }
        if self.late_samples > 0 {
            println!(
                "{} samples came after their period was written (repeated or out of order)",
                self.late_samples
            );
        }
        if self.recorder_dropped > 0 {
            println!(
                "the recorder dropped {} samples: its writer fell behind (a stalled disk)",
                self.recorder_dropped
            );
        }
        if let Some(o) = &self.servo_outputs {
            println!(
                "servo outputs: track {:.2} s, hold {:.2} s, safe {:.2} s over {} frames; {} frames not written (port down or superseded), {:.2} s with no frame; not tracking {:.2} s ({:.1} %)",
                o.track_s, o.hold_s, o.safe_s, o.frames, o.frames_not_written, o.silent_s,
                o.untracked_s, 100.0 * o.untracked_share
            );
            for c in o
                .channels
                .iter()
                .filter(|c| c.frames_at_min + c.frames_at_max > 0)
            {
                println!(
                    "servo channel {} ({}): clipped in {} frames at its min and {} at its max, by up to {:.0} µs ({:.1}°)",
                    c.channel, c.finger, c.frames_at_min, c.frames_at_max,
                    c.largest_excess_us, c.largest_excess_rad.to_degrees()
                );
            }
        }
        for r in &self.restarts {
            println!(
                "restart: {} {} at {:.3} s; restarted as PID {}, {}",
                r.process,
                r.ended,
                r.at_s,
                r.pid,
                r.down_s
                    .map_or("never back".to_string(), |d| format!("back after {d:.3} s"))
            );
        }
        if !self.memory.is_empty() {
            print!("{}", crate::memory::table(&self.memory));
        }
        println!("wall time {:.3} s ({})", self.wall_time_s, self.mode);
    }
}

static STOP: AtomicBool = AtomicBool::new(false);
static HANDLER: std::sync::Once = std::sync::Once::new();

/// Install the Ctrl-C/SIGTERM handler once per process (several runs may follow each other).
pub fn install_handler() -> Result<(), Failure> {
    let mut result = Ok(());
    HANDLER.call_once(|| {
        result = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst))
            .context("installing the signal handler")
            .map_err(runtime);
    });
    result
}

/// True once Ctrl-C or SIGTERM has been received.
pub fn interrupted() -> bool {
    STOP.load(Ordering::SeqCst)
}

pub fn sim(args: SimArgs) -> Result<(), Failure> {
    if args.finger.is_some() && !args.in_process {
        return Err(usage(anyhow::anyhow!(
            "--finger runs one finger of a hand alone, which only --in-process does; drop it to run the whole hand"
        )));
    }
    let hand = if args.in_process {
        Hand::from(resolve(&args)?)
    } else {
        resolve_hand(&args)?
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::timestamp::run_dir(&hand.name));
    for cfg in &hand.fingers {
        println!("{}", describe_config(cfg));
    }
    let lock = if args.in_process {
        None
    } else {
        Some(crate::set_run::own_prefix(&hand.fingers[0])?)
    };
    std::fs::create_dir_all(&out)
        .with_context(|| format!("creating the output directory {}", out.display()))
        .map_err(runtime)?;
    let result = match &lock {
        None => in_process(&hand.fingers[0], &out),
        Some(lock) => crate::set_run::processes(&hand, &out, lock).map(|_| ()),
    };
    plot_fingers(&hand, &out);
    result
}

/// Figures of whatever was recorded, also after a failed run: per finger, and the fingertip
/// paths of a hand of several.
pub(crate) fn plot_fingers(hand: &Hand, out: &Path) {
    let dirs: Vec<std::path::PathBuf> = hand
        .fingers
        .iter()
        .map(|cfg| crate::set_run::finger_dir(hand, cfg, out))
        .collect();
    let mut all = true;
    for dir in &dirs {
        if !dir.join("trajectory.csv").exists() {
            all = false;
            continue;
        }
        match crate::plot::plot_run(dir) {
            Ok(paths) => {
                for p in paths {
                    println!("figure {}", p.display());
                }
            }
            Err(e) => eprintln!(
                "hand: warning: could not draw the figures of {}: {e:#}",
                dir.display()
            ),
        }
    }
    if all && hand.fingers.len() > 1 {
        match crate::plot::fingertips(out, &hand.name, &hand.fingers, &dirs) {
            Ok(p) => println!("figure {}", p.display()),
            Err(e) => eprintln!("hand: warning: could not draw the fingertip paths: {e:#}"),
        }
    }
}

pub(crate) fn label(cfg: &Config) -> RunLabel<'_> {
    RunLabel {
        name: &cfg.name,
        finger: &cfg.finger_name,
        reference: &cfg.reference_name,
        variant: cfg.variant.name(),
    }
}

/// Write `summary.json`: the whole report.
pub(crate) fn write_summary(out: &Path, report: &Report) -> Result<(), Failure> {
    let path = out.join("summary.json");
    let json = serde_json::to_string_pretty(report).map_err(runtime)?;
    std::fs::write(&path, json + "\n")
        .with_context(|| format!("writing {}", path.display()))
        .map_err(runtime)
}

/// Write the configuration as used, as a run through the processes does.
fn write_config(cfg: &Config, out: &Path) -> Result<(), Failure> {
    let path = out.join("config.toml");
    let text = toml::to_string_pretty(&cfg.source).map_err(runtime)?;
    std::fs::write(&path, text)
        .with_context(|| format!("writing {}", path.display()))
        .map_err(runtime)
}

/// The in-process chain, streamed to `trajectory.csv` period by period (flushed every second).
fn in_process(cfg: &Config, out: &Path) -> Result<(), Failure> {
    let started = Instant::now();
    let meta = crate::meta::Meta::now(cfg, "in-process");
    install_handler()?;
    write_config(cfg, out)?;
    let path = out.join("trajectory.csv");
    let ctx = || format!("writing {}", path.display());
    let mut traj = crate::run_files::Trajectory::create(&path, cfg.joints())
        .with_context(ctx)
        .map_err(runtime)?;
    let mut chain = crate::inprocess::Chain::new(cfg);
    let total = chain.remaining();
    let mut progress = crate::progress::Progress::new(cfg.duration > 1.0, total as u64);
    let (mut done, mut flushed) = (0usize, Instant::now());
    let mut failure = None;
    while chain.remaining() > 0 && !interrupted() {
        match chain.step() {
            Ok(row) => traj.push(&row).map_err(runtime)?,
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
        done += 1;
        if flushed.elapsed() >= crate::run_files::FLUSH_EVERY {
            traj.flush().map_err(runtime)?;
            flushed = Instant::now();
        }
        progress.update(done as u64, String::new);
    }
    progress.finish();
    traj.flush().map_err(runtime)?;
    let report = Report {
        meta,
        summary: traj.summary.finish(&label(cfg)),
        mode: "in-process".into(),
        wall_time_s: started.elapsed().as_secs_f64(),
        streams: Vec::new(),
        missing_periods: 0,
        late_samples: 0,
        recorder_dropped: 0,
        failed_steps: traj.failed_steps,
        latency: Vec::new(),
        servo_outputs: None,
        memory: Vec::new(),
        restarts: Vec::new(),
        remote: None,
    };
    report.print();
    write_summary(out, &report)?;
    println!(
        "wrote {}/{{config.toml,trajectory.csv,summary.json}}",
        out.display()
    );
    if let Some(e) = failure {
        return Err(runtime(
            anyhow!(e).context(format!("the plant at period {done}")),
        ));
    }
    if interrupted() {
        return Err(Failure::Interrupted(anyhow!(
            "interrupted after {done} of {total} periods; what was simulated is written"
        )));
    }
    if report.failed_steps > 0 {
        // As a run through the processes: the torques were held, the run says so.
        return Err(runtime(anyhow!(
            "{} controller steps failed",
            report.failed_steps
        )));
    }
    Ok(())
}
