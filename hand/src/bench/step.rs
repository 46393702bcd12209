//! `hand bench step`: where a controller step spends its time, part by part (docs/architecture.md §5),
//! at the states and references of a real closed-loop run, for each schedule: `measured`
//! solves everything on the critical path; `predicted` leaves the checks and the control law
//! there and solves the rest in the period before.

use std::path::PathBuf;

use anyhow::{anyhow, Result};
use clap::Args;
use controller::Controller;
use reference_gen::RefGen;
use serde::Serialize;
use shared::config::{self, Config, Schedule};
use shared::msg::ReferenceSample;
use shared::sdre::{Laps, Part, PartClock};

use crate::inprocess::{run_in_process, Row};
use crate::machine::{self, Machine};

/// The thesis' index tracking its sine with `preview`, built in beside the thumb.
const INDEX: &str = include_str!("../../../configs/index-sine-preview.toml");

#[derive(Debug, Args, Serialize)]
pub struct StepArgs {
    /// Configurations to profile (default: the built-in thumb and index, sine, `preview`).
    #[arg(long)]
    pub config: Vec<PathBuf>,
    /// Consecutive periods profiled, from a third of the run on.
    #[arg(long, default_value_t = 2000)]
    pub periods: usize,
    /// Times the periods are stepped (the warm start restarts cold at each).
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Also write the results as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Median and 99th percentile (µs) of one part.
#[derive(Debug, Clone, Serialize)]
pub struct PartTime {
    pub part: String,
    pub median_us: f64,
    pub p99_us: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Profile {
    pub name: String,
    pub joints: usize,
    pub variant: String,
    pub schedule: String,
    /// Per part, on the critical path (the step).
    pub parts: Vec<PartTime>,
    /// The step: every part of it.
    pub step: PartTime,
    /// `predicted`: the parts solved ahead (off the critical path) and their total.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ahead_parts: Vec<PartTime>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ahead: Option<PartTime>,
}

/// The controller's whole period through its ports, in one process (`bench::period`).
#[derive(Debug, Clone, Serialize)]
pub struct PeriodProfile {
    pub name: String,
    pub schedule: String,
    /// Receive the reference, receive the state, the step, publish the command, and the period.
    pub parts: Vec<PartTime>,
}

#[derive(Debug, Serialize)]
pub struct StepReport {
    #[serde(flatten)]
    pub meta: crate::meta::BenchMeta,
    pub machine: Machine,
    pub profiles: Vec<Profile>,
    /// Per configuration, the controller's period through iceoryx2 with `predicted`.
    pub periods: Vec<PeriodProfile>,
}

/// Histograms of nanoseconds, one per part and one for the sum.
pub(super) struct Times {
    parts: Vec<hdrhistogram::Histogram<u64>>,
    total: hdrhistogram::Histogram<u64>,
}

impl Times {
    fn new() -> Result<Self> {
        let h = || hdrhistogram::Histogram::new_with_bounds(1, 1_000_000_000, 3);
        Ok(Times {
            parts: (0..Part::ALL.len())
                .map(|_| h())
                .collect::<Result<_, _>>()?,
            total: h()?,
        })
    }
    fn record(&mut self, clock: &PartClock) {
        for (h, ns) in self.parts.iter_mut().zip(clock.ns) {
            h.saturating_record(ns.max(1));
        }
        self.total
            .saturating_record(clock.ns.iter().sum::<u64>().max(1));
    }
    pub(super) fn time(h: &hdrhistogram::Histogram<u64>, part: &str) -> PartTime {
        PartTime {
            part: part.to_string(),
            median_us: h.value_at_quantile(0.5) as f64 / 1e3,
            p99_us: h.value_at_quantile(0.99) as f64 / 1e3,
        }
    }
    /// The parts that ran in most steps (a part that did not run records 1 ns).
    fn parts(&self) -> Vec<PartTime> {
        Part::ALL
            .iter()
            .zip(&self.parts)
            .filter(|(_, h)| h.value_at_quantile(0.5) > 1)
            .map(|(p, h)| Times::time(h, p.name()))
            .collect()
    }
}

/// The states and references of `periods` consecutive periods of a real run from period
/// `start` (`None`: a third of the run on); the references filled beforehand (sampling the
/// reference is not the controller's work).
pub fn workload(
    cfg: &Config,
    start: Option<usize>,
    periods: usize,
) -> Result<(Vec<Row>, Vec<Box<ReferenceSample>>)> {
    let rows = run_in_process(cfg, |_, _| {}).map_err(|e| anyhow!("{e}"))?;
    let start = start.unwrap_or(rows.len() / 3).min(rows.len());
    let end = (start + periods).min(rows.len());
    let gen = RefGen::new(cfg);
    let refs = (start..end)
        .map(|k| {
            let mut r = Box::new(shared::msg::blank::<ReferenceSample>());
            gen.fill(k as u64, 0, 0, &mut r);
            r
        })
        .collect();
    Ok((rows[start..end].to_vec(), refs))
}

/// Profile one configuration under one schedule.
pub fn profile(cfg: &Config, schedule: Schedule, periods: usize, repeat: usize) -> Result<Profile> {
    let mut cfg = cfg.clone();
    cfg.prediction.schedule = schedule;
    let (rows, refs) = workload(&cfg, None, periods)?;
    let (mut step, mut ahead) = (Times::new()?, Times::new()?);
    for _ in 0..repeat.max(1) {
        let mut c = Controller::new(&cfg);
        for (row, r) in rows.iter().zip(&refs) {
            let mut clock = PartClock::start();
            let out = c.step_with(r, &row.q, &row.qd, &mut clock);
            if let Some(e) = out.error {
                return Err(anyhow!("{}: step failed at t = {} s: {e}", cfg.name, r.t));
            }
            step.record(&clock);
            if c.computes_ahead() {
                let mut clock = PartClock::start();
                let _rejected = c.plan(r, &row.q, &row.qd, &out.tau);
                clock.lap(Part::Predict);
                c.solve_ahead_with(&mut clock);
                ahead.record(&clock);
            }
        }
    }
    let predicted = schedule == Schedule::Predicted;
    Ok(Profile {
        name: cfg.name.clone(),
        joints: cfg.joints(),
        variant: cfg.variant.name().to_string(),
        schedule: schedule.name().to_string(),
        parts: step.parts(),
        step: Times::time(&step.total, "step"),
        ahead_parts: if predicted { ahead.parts() } else { Vec::new() },
        ahead: predicted.then(|| Times::time(&ahead.total, "ahead")),
    })
}

fn configs(args: &StepArgs) -> Result<Vec<Config>, crate::base::failure::Failure> {
    if args.config.is_empty() {
        let index = config::parse(INDEX, "built-in index".as_ref(), "index-sine-preview")
            .map_err(crate::base::failure::usage)?;
        return Ok(vec![config::builtin_default(), index]);
    }
    args.config
        .iter()
        .map(|p| config::load(p).map_err(crate::base::failure::usage))
        .collect()
}

pub fn run(args: &StepArgs) -> Result<StepReport, crate::base::failure::Failure> {
    if args.periods == 0 {
        return Err(crate::base::failure::usage(anyhow!(
            "--periods must be at least 1"
        )));
    }
    let meta = crate::meta::BenchMeta::bench("step", args);
    let machine = machine::describe();
    println!("{}", machine.line());
    let (mut profiles, mut periods) = (Vec::new(), Vec::new());
    for cfg in configs(args)? {
        for schedule in [Schedule::Measured, Schedule::Predicted] {
            let p = profile(&cfg, schedule, args.periods, args.repeat)
                .map_err(crate::base::failure::runtime)?;
            print_profile(&p, args);
            profiles.push(p);
        }
        let parts =
            super::period::profile(&cfg, args.periods).map_err(crate::base::failure::runtime)?;
        let p = PeriodProfile {
            name: cfg.name.clone(),
            schedule: Schedule::Predicted.name().to_string(),
            parts,
        };
        print_period(&p, args);
        periods.push(p);
    }
    Ok(StepReport {
        meta,
        machine,
        profiles,
        periods,
    })
}

fn print_period(p: &PeriodProfile, args: &StepArgs) {
    println!(
        "{}, the controller's period through iceoryx2 in one process, {} schedule, {} periods:",
        p.name, p.schedule, args.periods
    );
    println!("  part               median [µs]  p99 [µs]");
    for t in &p.parts {
        println!("  {:<18} {:>11.2} {:>9.2}", t.part, t.median_us, t.p99_us);
    }
}

fn print_profile(p: &Profile, args: &StepArgs) {
    println!(
        "{} ({} joints, {}), {} schedule, {} periods × {}:",
        p.name, p.joints, p.variant, p.schedule, args.periods, args.repeat
    );
    println!("  part         median [µs]  p99 [µs]");
    let line = |t: &PartTime, tag: &str| {
        println!(
            "  {:<11} {:>12.2} {:>9.2}{tag}",
            t.part, t.median_us, t.p99_us
        )
    };
    for t in &p.parts {
        line(t, "");
    }
    line(&p.step, "   (on the critical path)");
    for t in &p.ahead_parts {
        line(t, "   (ahead)");
    }
    if let Some(a) = &p.ahead {
        line(a, "   (ahead, in the period before)");
    }
}
