//! `hand sim`: the simulated finger, as a process set over iceoryx2 (default) or in-process.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context};
use clap::Args;
use serde::Serialize;
use shared::config::{self, Config, Mode, Wake};
use shared::ipc::Bus;
use shared::latency::StageSummary;
use shared::sdre::Variant;
use shared::sim::Row;
use shared::summary::{summarise, RunLabel, Summary};

use crate::failure::{runtime, usage, Failure};
use crate::recorder::{Recorder, StreamStats};
use crate::supervise::{describe, ProcessSet};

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
}

/// One paragraph describing a configuration.
pub fn describe_config(cfg: &Config) -> String {
    format!(
        "{}: {} finger ({} joints), {} reference, variant {}, period {} s, duration {} s ({} periods), preview {} points × {} s, {} mode",
        cfg.name,
        cfg.finger_name,
        cfg.joints(),
        cfg.reference_name,
        cfg.variant.name(),
        cfg.period,
        cfg.duration,
        cfg.steps(),
        cfg.preview_points,
        cfg.preview_spacing,
        cfg.mode.name()
    )
}

/// The configuration with the command line's overrides, recorded as used.
fn resolve(args: &SimArgs) -> Result<Config, Failure> {
    let mut cfg = match &args.config {
        Some(p) => config::load(p).map_err(usage)?,
        None => config::builtin_default(),
    };
    if let Some(v) = args.variant {
        cfg.variant = v;
        cfg.name = format!("{}-{}", cfg.name.trim_end_matches("-preview"), v.name());
        cfg.source.controller.variant = Some(v);
        cfg.source.name = Some(cfg.name.clone());
    }
    if let Some(m) = args.mode {
        cfg.mode = m;
        cfg.source.ipc.mode = Some(m);
    }
    if let Some(w) = args.wake {
        cfg.wake = w;
        cfg.source.ipc.wake = Some(w);
    }
    if let Some(p) = &args.prefix {
        config::check_name(Path::new("--prefix"), "--prefix", p).map_err(usage)?;
        cfg.prefix = p.clone();
        cfg.source.ipc.prefix = Some(p.clone());
    }
    Ok(cfg)
}

/// The summary of a run, as printed and as `summary.json`.
#[derive(Debug, Serialize)]
pub struct Report {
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
    pub failed_steps: usize,
    /// Per-stage latency (process runs only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub latency: Vec<StageSummary>,
}

impl Report {
    fn print(&self) {
        print!("{}", self.summary.table());
        if !self.streams.is_empty() {
            println!("stream                          sent  received  lost  lost by consumer  deadline misses");
            for s in &self.streams {
                println!(
                    "{:<28} {:>7} {:>9} {:>5} {:>17} {:>16}",
                    s.stream, s.sent, s.received, s.lost, s.lost_by_consumer, s.deadline_misses
                );
            }
        }
        if !self.latency.is_empty() {
            print!("{}", shared::latency::table(&self.latency));
        }
        if self.missing_periods > 0 {
            println!(
                "{} periods lack a sample and are not in trajectory.csv",
                self.missing_periods
            );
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
    let cfg = resolve(&args)?;
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", cfg.name, crate::timestamp::now_utc()))
    });
    println!("{}", describe_config(&cfg));
    std::fs::create_dir_all(&out)
        .with_context(|| format!("creating the output directory {}", out.display()))
        .map_err(runtime)?;
    let result = if args.in_process {
        in_process(&cfg, &out)
    } else {
        processes(&cfg, &out).map(|_| ())
    };
    // Figures of whatever was recorded, also after a failed run.
    if out.join("trajectory.csv").exists() {
        match crate::plot::plot_run(&out) {
            Ok(paths) => {
                for p in paths {
                    println!("figure {}", p.display());
                }
            }
            Err(e) => eprintln!("hand: warning: could not draw the figures: {e:#}"),
        }
    }
    result
}

fn label(cfg: &Config) -> RunLabel<'_> {
    RunLabel {
        name: &cfg.name,
        finger: &cfg.finger_name,
        reference: &cfg.reference_name,
        variant: cfg.variant.name(),
    }
}

fn write(cfg: &Config, out: &Path, rows: &[Row], report: &Report) -> Result<(), Failure> {
    shared::record::write_run(out, &cfg.source, rows, cfg.joints(), &report.summary)
        .with_context(|| format!("writing the run to {}", out.display()))
        .map_err(runtime)?;
    // summary.json carries the whole report.
    let path = out.join("summary.json");
    let json = serde_json::to_string_pretty(report).map_err(runtime)?;
    std::fs::write(&path, json + "\n")
        .with_context(|| format!("writing {}", path.display()))
        .map_err(runtime)
}

fn in_process(cfg: &Config, out: &Path) -> Result<(), Failure> {
    let started = Instant::now();
    let show = cfg.duration > 1.0;
    let rows = shared::sim::run_in_process(cfg, |done, total| {
        if show && (done % 5_000 == 0 || done == total) {
            eprint!("\r  simulated {done}/{total} periods");
            let _ = std::io::stderr().flush();
        }
    });
    if show {
        eprintln!();
    }
    let rows = rows.map_err(runtime)?;
    let report = Report {
        summary: summarise(&label(cfg), &rows, cfg.joints()),
        mode: "in-process".into(),
        wall_time_s: started.elapsed().as_secs_f64(),
        streams: Vec::new(),
        missing_periods: 0,
        failed_steps: 0,
        latency: Vec::new(),
    };
    report.print();
    write(cfg, out, &rows, &report)?;
    println!(
        "wrote {}/{{config.toml,trajectory.csv,summary.json}}",
        out.display()
    );
    Ok(())
}

/// How a process run ended.
enum End {
    Complete,
    Interrupted,
    ChildDied(&'static str, std::process::ExitStatus),
    Stalled(f64),
}

/// Run the process set for `cfg`, record into `out`, print the report and return it.
pub fn processes(cfg: &Config, out: &Path) -> Result<Report, Failure> {
    processes_with(cfg, out, "plant-sim", &[])
}

/// As [`processes`] with another process in the plant's place (the servo bridge) and extra
/// arguments for it.
pub fn processes_with(
    cfg: &Config,
    out: &Path,
    plant: &'static str,
    plant_args: &[String],
) -> Result<Report, Failure> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("creating the output directory {}", out.display()))
        .map_err(runtime)?;
    let cfg_path = out.join("config.toml");
    let text = toml::to_string_pretty(&cfg.source).map_err(runtime)?;
    std::fs::write(&cfg_path, text)
        .with_context(|| format!("writing {}", cfg_path.display()))
        .map_err(runtime)?;
    let bus = Bus {
        prefix: cfg.prefix.clone(),
        finger: cfg.finger_name.clone(),
        lossless: cfg.mode == Mode::Lockstep,
    };
    let periods = cfg.steps() + 1;
    // With the servo bridge, its frames too (about duration × frame rate of them).
    let frames =
        (plant == "servo-bridge").then_some((cfg.duration * cfg.servo.frame_rate).ceil() as usize);
    let mut recorder = Recorder::open(&bus, periods, frames).map_err(runtime)?;
    install_handler()?;
    let common = vec![
        "--config".to_string(),
        cfg_path.display().to_string(),
        "--prefix".to_string(),
        cfg.prefix.clone(),
        "--mode".to_string(),
        cfg.mode.name().to_string(),
        "--wake".to_string(),
        cfg.wake.name().to_string(),
    ];
    let started = Instant::now();
    let mut set = ProcessSet::spawn(&[
        (plant, [common.clone(), plant_args.to_vec()].concat()),
        ("controller", common.clone()),
        ("reference-gen", common.clone()),
    ])
    .map_err(runtime)?;
    let last = cfg.steps() as u64;
    let show = cfg.duration > 1.0 && std::io::stderr().is_terminal();
    let mut last_progress = Instant::now();
    let mut last_activity = Instant::now();
    let mut seen = 0usize;
    let stall_after = cfg.peer_timeout + 5.0 + 20.0 * cfg.period;
    let end = loop {
        if let Err(e) = recorder.poll(Duration::from_millis(10)) {
            set.stop(Duration::from_millis(700));
            return Err(runtime(e));
        }
        let total = recorder.cmd_rows.len() + recorder.state_rows.len() + recorder.ref_rows.len();
        if total != seen {
            seen = total;
            last_activity = Instant::now();
        }
        if show && last_progress.elapsed() >= Duration::from_millis(250) {
            last_progress = Instant::now();
            let k = recorder.last_command_k().map_or(0, |k| k + 1);
            eprint!(
                "\r  period {k}/{periods} ({:.0} %)",
                100.0 * k as f64 / periods as f64
            );
            let _ = std::io::stderr().flush();
        }
        if recorder.last_command_k() == Some(last) {
            break End::Complete;
        }
        if STOP.load(Ordering::SeqCst) {
            break End::Interrupted;
        }
        if let Some((name, status)) = set.ended() {
            break End::ChildDied(name, status);
        }
        if last_activity.elapsed().as_secs_f64() > stall_after {
            break End::Stalled(last_activity.elapsed().as_secs_f64());
        }
    };
    if show {
        eprintln!();
    }
    // Take what is still in flight, then stop the set.
    let _ = recorder.poll(Duration::ZERO);
    let last_words = match &end {
        End::ChildDied(name, _) => set.last_words(name),
        _ => Vec::new(),
    };
    let statuses = set.stop(Duration::from_millis(700));
    let wall = started.elapsed().as_secs_f64();
    // What the set published on its way out (the bridge's safe frame).
    let _ = recorder.poll(Duration::ZERO);
    // A child that was killed leaves its node behind; reclaim it.
    if let Ok((node, _)) = shared::ipc::node("hand-cleanup") {
        let _ = node.try_cleanup_dead_nodes();
    }
    let (rows, missing) = recorder.join(periods);
    let report = Report {
        summary: summarise(&label(cfg), &rows, cfg.joints()),
        mode: cfg.mode.name().to_string(),
        wall_time_s: wall,
        streams: recorder.stats(),
        missing_periods: missing,
        failed_steps: recorder.failed_steps(),
        latency: recorder
            .stages
            .iter()
            .map(|s| s.summary())
            .filter(|s| s.count > 0)
            .collect(),
    };
    // Whatever happened, keep what was recorded.
    recorder.write_streams(out, cfg.joints()).map_err(runtime)?;
    recorder.write_servo(out).map_err(runtime)?;
    write(cfg, out, &rows, &report)?;
    report.print();
    println!(
        "wrote {}/{{config.toml,trajectory.csv,reference.csv,state.csv,command.csv,{}summary.json}}",
        out.display(),
        if frames.is_some() { "servo.csv," } else { "" }
    );
    match end {
        End::Complete => {
            let bad: Vec<String> = statuses
                .iter()
                .filter(|(_, s)| !s.success())
                .map(|(n, s)| {
                    let words = set.last_words(n);
                    format!(
                        "{n} {}; its last words:\n  {}",
                        describe(s),
                        words.join("\n  ")
                    )
                })
                .collect();
            if !bad.is_empty() {
                return Err(runtime(anyhow!("the run completed but {}", bad.join("\n"))));
            }
            if report.failed_steps > 0 {
                return Err(runtime(anyhow!(
                    "{} controller steps failed",
                    report.failed_steps
                )));
            }
            Ok(report)
        }
        End::Interrupted => {
            let st: Vec<String> = statuses
                .iter()
                .map(|(n, s)| format!("{n} {}", describe(s)))
                .collect();
            Err(runtime(anyhow!(
                "interrupted; stopped the process set ({})",
                st.join(", ")
            )))
        }
        End::ChildDied(name, status) => {
            let mut msg = format!(
                "{name} {} during the run; stopped the others",
                describe(&status)
            );
            if !last_words.is_empty() {
                msg += &format!("\n{name}'s last words:\n  {}", last_words.join("\n  "));
            }
            // A child that refused its configuration (exit 2, e.g. a serial port that does not
            // open) makes the run a configuration error too.
            if status.code() == Some(2) {
                Err(usage(anyhow!(msg)))
            } else {
                Err(runtime(anyhow!(msg)))
            }
        }
        End::Stalled(s) => Err(runtime(anyhow!(
            "the run stalled: no sample for {s:.1} s; stopped the process set"
        ))),
    }
}
