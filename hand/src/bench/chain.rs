//! `hand bench loop`: the real process set in realtime mode at a given rate, reporting the
//! per-stage latency table; `--find-max-rate` searches the highest rate with no deadline miss.

use std::path::PathBuf;

use anyhow::{anyhow, Result};
use clap::Args;
use serde::Serialize;
use shared::config::{self, Config, Mode};

use super::machine::{self, Machine};
use crate::failure::Failure;
use crate::sim_cmd::{self, Report};

#[derive(Debug, Args)]
pub struct LoopArgs {
    /// Configuration (default: the built-in thumb-sine-preview).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Control rate in Hz (1000, 2000, 5000, 10000, …).
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Seconds per run.
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// SCHED_FIFO priority for every process, with memory locked (0: the configuration's
    /// `[realtime]` settings).
    #[arg(long, default_value_t = 0)]
    pub priority: u8,
    /// Search the highest rate with no deadline miss and no lost sample (runs of `--duration`
    /// seconds, doubling from `--rate`, then bisecting).
    #[arg(long)]
    pub find_max_rate: bool,
    /// Service prefix.
    #[arg(long, default_value = "hand-bench")]
    pub prefix: String,
    /// Directory for the runs (default: runs/bench-loop-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write the results as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
pub struct Trial {
    pub rate_hz: f64,
    pub passed: bool,
    pub deadline_misses: u64,
    pub lost: u64,
    pub report: Report,
}

#[derive(Debug, Serialize)]
pub struct LoopReport {
    pub machine: Machine,
    pub trials: Vec<Trial>,
    /// Highest passing rate found (with `--find-max-rate`).
    pub max_rate_hz: Option<f64>,
}

fn configure(base: &Config, args: &LoopArgs, rate: f64) -> Result<Config> {
    let mut cfg = base.clone();
    if !(rate.is_finite() && rate > 0.0) {
        return Err(anyhow!("--rate must be positive, got {rate}"));
    }
    cfg.period = 1.0 / rate;
    let steps = (args.duration * rate).round().max(1.0);
    cfg.duration = steps / rate;
    cfg.mode = Mode::Realtime;
    cfg.prefix = args.prefix.clone();
    cfg.name = format!("{}-{}hz", cfg.name, rate.round());
    let src = &mut cfg.source;
    src.run.period = Some(cfg.period);
    src.run.duration = Some(cfg.duration);
    src.ipc.mode = Some(Mode::Realtime);
    src.ipc.prefix = Some(args.prefix.clone());
    src.name = Some(cfg.name.clone());
    if args.priority > 0 {
        src.realtime.priority = Some(args.priority);
        src.realtime.lock_memory = Some(true);
    }
    Ok(cfg)
}

fn trial(
    base: &Config,
    args: &LoopArgs,
    dir: &std::path::Path,
    rate: f64,
) -> Result<Trial, Failure> {
    let cfg = configure(base, args, rate).map_err(crate::failure::usage)?;
    println!("== {rate} Hz for {} s", cfg.duration);
    let report = sim_cmd::processes(&cfg, &dir.join(format!("{}hz", rate.round())))?;
    let misses: u64 = report.streams.iter().map(|s| s.deadline_misses).sum();
    let lost: u64 = report
        .streams
        .iter()
        .map(|s| s.lost + s.lost_by_consumer)
        .sum();
    Ok(Trial {
        rate_hz: rate,
        passed: misses == 0 && lost == 0 && report.missing_periods == 0,
        deadline_misses: misses,
        lost,
        report,
    })
}

pub fn run(args: &LoopArgs) -> Result<LoopReport, Failure> {
    let base = match &args.config {
        Some(p) => config::load(p).map_err(crate::failure::usage)?,
        None => config::builtin_default(),
    };
    let dir = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("bench-loop-{}", crate::timestamp::now_utc()))
    });
    let machine = machine::describe();
    println!("{}", machine.line());
    let mut trials = Vec::new();
    let mut max_rate = None;
    if !args.find_max_rate {
        trials.push(trial(&base, args, &dir, args.rate)?);
    } else {
        let mut lo: Option<f64> = None;
        let mut hi: Option<f64> = None;
        let mut rate = args.rate;
        while hi.is_none() && rate <= 100_000.0 && !sim_cmd::interrupted() {
            let t = trial(&base, args, &dir, rate)?;
            if t.passed {
                lo = Some(rate);
                rate *= 2.0;
            } else {
                hi = Some(rate);
            }
            trials.push(t);
        }
        if let (Some(mut l), Some(mut h)) = (lo, hi) {
            for _ in 0..3 {
                if sim_cmd::interrupted() {
                    break;
                }
                let mid = ((l + h) / 2.0 / 100.0).round() * 100.0;
                if mid <= l || mid >= h {
                    break;
                }
                let t = trial(&base, args, &dir, mid)?;
                if t.passed {
                    l = mid;
                } else {
                    h = mid;
                }
                trials.push(t);
            }
            lo = Some(l);
        }
        max_rate = lo;
    }
    println!("rate [Hz]  passed  deadline misses  lost  end-to-end p50 / p99 / max [µs]");
    for t in &trials {
        let e2e = t.report.latency.iter().find(|s| s.stage == "end to end");
        let (p50, p99, max) = e2e.map_or((f64::NAN, f64::NAN, f64::NAN), |s| {
            (s.p50_us, s.p99_us, s.max_us)
        });
        println!(
            "{:>9}  {:>6}  {:>15}  {:>4}  {p50:.1} / {p99:.1} / {max:.1}",
            t.rate_hz, t.passed, t.deadline_misses, t.lost
        );
    }
    if args.find_max_rate {
        match max_rate {
            Some(r) => println!("highest rate with no deadline miss and no loss: {r} Hz"),
            None => println!("no rate from {} Hz up passed", args.rate),
        }
    }
    Ok(LoopReport {
        machine,
        trials,
        max_rate_hz: max_rate,
    })
}
