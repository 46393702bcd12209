//! `hand bench loop`: the real process set in realtime mode at a given rate, reporting the
//! per-stage latency table; `--find-max-rate` searches the highest rate with no deadline miss.

use std::path::PathBuf;

use anyhow::{anyhow, Result};
use clap::Args;
use serde::Serialize;
use shared::config::{self, Fingers, Grouping, Hand, Layout, Mode, Schedule, Wake};
use shared::process::ProcessKind;

use super::beside;
use super::setting::{resolved, settings, Setting};
use crate::base::failure::Failure;
use crate::machine::{self, Machine};
use crate::report::Report;

#[derive(Debug, Args, Serialize)]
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
    /// Wake-up strategies to compare, comma separated: event, spin, hybrid (default: the
    /// configuration's `ipc.wake`). Each runs in turn, the same way.
    #[arg(long, value_delimiter = ',')]
    pub wake: Vec<Wake>,
    /// Controller schedules to compare, comma separated: measured, predicted (default: the
    /// configuration's `controller.schedule`). Every wake-up runs with each.
    #[arg(long, value_delimiter = ',')]
    pub schedule: Vec<Schedule>,
    /// Controller processes to compare for a hand of several fingers, comma separated:
    /// per-finger, one (default: the configuration's `supervise.controllers`). Every other
    /// setting runs with each.
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<Grouping>,
    /// plant-sim's threads to compare for a hand of several fingers, comma separated:
    /// per-finger, one (one loop for every finger), two (two loops, the last third of the
    /// fingers on the controllers' CPU; default: the configuration's
    /// `supervise.plant_threads`). Every other setting runs with each.
    #[arg(long, value_delimiter = ',')]
    pub plant_threads: Vec<Grouping>,
    /// Layouts to compare, comma separated: split, free (default: the configuration's
    /// `realtime.layout`). split pins the processes at SCHED_FIFO (`--priority`), the plant
    /// side on one CPU, reference-gen and the controllers on another; free leaves them to
    /// the scheduler. Every other setting runs with each.
    #[arg(long, value_delimiter = ',')]
    pub layout: Vec<Layout>,
    /// Leads to compare, comma separated, in seconds (default: the configuration's
    /// `ipc.lead`; unset, a twentieth of the period, 0 with `event` wake-up): how long before
    /// each deadline reference-gen sends the period's references, the controller holding its
    /// commands until the deadline. Every other setting runs with each.
    #[arg(long, value_delimiter = ',')]
    pub lead: Vec<f64>,
    /// Gateways to compare, comma separated: off, zenoh, ros2 (default: off). With zenoh a
    /// `hand gateway` republishes the set on Zenoh during the run (ros2: also on ROS 2), at
    /// normal priority; every other setting runs with each, so the table shows what it costs.
    #[arg(long, value_delimiter = ',')]
    pub gateway: Vec<super::beside::GatewayMode>,
    /// The gateway's decimation rate (Hz per stream; 0 = every sample).
    #[arg(long, default_value_t = 100)]
    pub gateway_rate: u32,
    /// The servo bridge on a built-in emulated board (pseudo-terminal) in plant-sim's place:
    /// adds the bridge's serial write to the table.
    #[arg(long)]
    pub emulated_board: bool,
    /// Run every setting this many times, in turn (round 1 of each, then round 2, …), so a
    /// machine whose pace drifts weighs on each alike; with more than one, a table of each
    /// setting's medians over the rounds follows. 1 to 100.
    #[arg(long, default_value_t = 1, conflicts_with = "find_max_rate",
          value_parser = clap::value_parser!(u32).range(1..=100))]
    pub rounds: u32,
    /// Service prefix.
    #[arg(long, default_value = "hand-bench")]
    pub prefix: String,
    /// Directory for the runs (default: runs/bench-loop-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an --out directory that exists and is not empty (files of the same names
    /// are replaced); without it such a directory is refused.
    #[arg(long, requires = "out")]
    pub overwrite: bool,
    /// Also write the results as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
pub struct Trial {
    /// The setting as named in the run directories: `<rate>hz-<wake-up>[-measured]…`.
    pub setting: String,
    /// Which of `--rounds` (from 1).
    pub round: u32,
    pub rate_hz: f64,
    pub wake: String,
    pub schedule: String,
    /// per-finger or one (`supervise.controllers`).
    pub controllers: String,
    /// per-finger, one or two (`supervise.plant_threads`).
    pub plant_threads: String,
    /// split or free (`realtime.layout`).
    pub layout: String,
    /// The gateway beside the set: off, zenoh, ros2.
    pub gateway: String,
    /// `ipc.lead` (s).
    pub lead_s: f64,
    /// The gateway's closing line (its counts), when one ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gateway_done: Option<String>,
    /// plant-sim, or servo-bridge (emulated board).
    pub plant: String,
    pub passed: bool,
    pub deadline_misses: u64,
    pub lost: u64,
    /// CPU time the hypervisor took from the machine during the run, every CPU summed
    /// (/proc/stat's steal, in ticks of 10 ms); None where the kernel does not count it.
    pub host_steal_ms: Option<f64>,
    /// The (first) finger's report.
    pub report: Report,
    /// Every finger's report, for a hand of several.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fingers: Vec<Report>,
}

#[derive(Debug, Serialize)]
pub struct LoopReport {
    #[serde(flatten)]
    pub meta: crate::meta::BenchMeta,
    pub machine: Machine,
    /// What stood in the plant's place.
    pub plant: String,
    pub trials: Vec<Trial>,
    /// Highest passing rate found per wake-up strategy (with `--find-max-rate`).
    pub max_rates: Vec<MaxRate>,
    /// Each setting and finger over the rounds (with `--rounds` above 1).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub over_rounds: Vec<super::rounds::OverRounds>,
}

#[derive(Debug, Serialize)]
pub struct MaxRate {
    pub wake: String,
    pub schedule: String,
    pub controllers: String,
    pub plant_threads: String,
    pub layout: String,
    pub gateway: String,
    pub max_rate_hz: Option<f64>,
}

fn configure(base: &Hand, args: &LoopArgs, rate: f64, set: Setting) -> Result<Hand> {
    let cfg = base;
    if !(rate.is_finite() && rate > 0.0) {
        return Err(anyhow!("--rate must be positive, got {rate}"));
    }
    if !(args.duration.is_finite() && args.duration > 0.0) {
        return Err(anyhow!(
            "--duration must be positive, got {}",
            args.duration
        ));
    }
    let mut src = cfg.source.clone();
    src.run.period = 1.0 / rate;
    let steps = (args.duration * rate).round().max(1.0);
    src.run.duration = steps / rate;
    src.ipc.wake = Some(set.wake);
    src.ipc.mode = Mode::Realtime;
    src.ipc.prefix = args.prefix.clone();
    src.controller.schedule = set.schedule;
    src.supervise.controllers = set.controllers;
    src.supervise.plant_threads = set.plant_threads;
    src.realtime.layout = Some(set.layout);
    if !args.lead.is_empty() {
        // Asked for; else the configuration's, unset following the rate (`--find-max-rate`).
        src.ipc.lead = Some(set.lead);
    }
    if let Some(Fingers::Many(list)) = src.finger.as_mut() {
        for c in list.iter_mut().filter_map(|f| f.controller.as_mut()) {
            c.schedule = set.schedule;
        }
    }
    src.name = Some(format!("{}-{}hz-{}", cfg.name, rate.round(), set.name()));
    if args.priority > 0 {
        src.realtime.priority = Some(args.priority);
        src.realtime.lock_memory = Some(true);
    }
    // Checked again as a whole: a rate the configuration cannot run at is refused here.
    let name = src.name.clone().unwrap_or_default();
    config::hand_from_file(src, std::path::Path::new("hand bench loop"), &name)
        .map_err(|e| anyhow!("{e}"))
}

fn trial(
    base: &Hand,
    args: &LoopArgs,
    lock: &crate::prefix_lock::PrefixLock,
    dir: &std::path::Path,
    rate: f64,
    (set, round): (Setting, u32),
) -> Result<Trial, Failure> {
    let hand = configure(base, args, rate, set).map_err(crate::base::failure::usage)?;
    let cfg = hand.fingers[0].clone();
    let plant = if args.emulated_board {
        ProcessKind::ServoBridge
    } else {
        ProcessKind::PlantSim
    };
    println!(
        "== {rate} Hz for {} s, {} wake-up, {} schedule, controllers {}, {plant} threads {}, layout {}, lead {} µs, gateway {}",
        cfg.duration,
        set.wake.name(),
        set.schedule.name(),
        set.controllers.name(),
        set.plant_threads.name(),
        set.layout.name(),
        cfg.lead_ns as f64 / 1e3,
        set.gateway.name()
    );
    let setting = format!("{}hz-{}", rate.round(), set.name());
    let out = match args.rounds {
        1 => dir.join(&setting),
        _ => dir.join(format!("{setting}-round{round}")),
    };
    let gateway = beside::start(set.gateway, &args.prefix, args.gateway_rate)
        .map_err(crate::base::failure::runtime)?;
    let steal = machine::Steal::now();
    let report = run_set(&hand, &cfg, args, &out, lock, plant);
    let host_steal_ms = steal.zip(machine::Steal::now()).map(|(a, b)| b.ms_since(a));
    let gateway_done = match gateway {
        Some(g) => Some(g.stop().map_err(crate::base::failure::runtime)?),
        None => None,
    };
    if let Some(done) = &gateway_done {
        println!("{done}");
    }
    let report = report?;
    let streams = || report.iter().flat_map(|r| r.streams.iter());
    let misses: u64 = streams().map(|s| s.deadline_misses).sum();
    let lost: u64 = streams().map(|s| s.lost + s.lost_by_consumer).sum();
    let missing: usize = report.iter().map(|r| r.missing_periods).sum();
    let mut fingers = report;
    let report = fingers.first().cloned().ok_or_else(|| {
        crate::base::failure::runtime(anyhow::anyhow!("the run reported no finger"))
    })?;
    if fingers.len() == 1 {
        fingers.clear();
    }
    Ok(Trial {
        setting,
        round,
        rate_hz: rate,
        wake: set.wake.name().to_string(),
        schedule: set.schedule.name().to_string(),
        controllers: set.controllers.name().to_string(),
        plant_threads: set.plant_threads.name().to_string(),
        layout: set.layout.name().to_string(),
        gateway: set.gateway.name().to_string(),
        lead_s: cfg.lead_ns as f64 / 1e9,
        gateway_done,
        plant: plant.to_string(),
        passed: misses == 0 && lost == 0 && missing == 0,
        deadline_misses: misses,
        lost,
        host_steal_ms,
        report,
        fingers,
    })
}

/// The set of one trial, on plant-sim or on the emulated board.
fn run_set(
    hand: &Hand,
    cfg: &shared::config::Config,
    args: &LoopArgs,
    out: &std::path::Path,
    lock: &crate::prefix_lock::PrefixLock,
    plant: ProcessKind,
) -> Result<Vec<Report>, Failure> {
    if !args.emulated_board {
        return crate::set_run::processes(hand, out, lock);
    }
    crate::base::run_dir::create(out)?;
    let board = crate::emulated::start(cfg, out, &Default::default())?;
    let port = board.link.display().to_string();
    let r = crate::set_run::processes_with(hand, out, plant, Some(port), lock);
    crate::emulated::finish(&board, cfg, out)?;
    r
}

pub fn run(args: &LoopArgs) -> Result<LoopReport, Failure> {
    crate::base::signal::polled()?;
    let mut meta = crate::meta::BenchMeta::bench("loop", args);
    let base = match &args.config {
        Some(p) => config::load_hand(p).map_err(crate::base::failure::usage)?,
        None => Hand::from(config::builtin_default()),
    };
    if args.emulated_board && base.fingers.len() > 1 {
        return Err(crate::base::failure::usage(anyhow!(
            "--emulated-board runs the servo bridge, which drives one finger so far; the hand has {} (drop --emulated-board to run it on plant-sim)",
            base.fingers.len()
        )));
    }
    config::check_name(
        std::path::Path::new("the command line"),
        "--prefix",
        &args.prefix,
    )
    .map_err(crate::base::failure::usage)?;
    let lock = crate::prefix_lock::take(&args.prefix).map_err(crate::base::failure::usage)?;
    let dir = crate::base::run_dir::claim(args.out.as_deref(), args.overwrite, "bench-loop")?;
    let machine = machine::describe();
    println!("{}", machine.line());
    let settings = settings(&base, args);
    resolved(&mut meta, &settings, &base, args);
    let mut trials = Vec::new();
    let mut max_rates = Vec::new();
    let rounds = (1..=args.rounds).flat_map(|r| settings.iter().map(move |&s| (s, r)));
    for (set, round) in rounds {
        if crate::base::signal::interrupted() {
            break;
        }
        let found = search(&base, args, &lock, &dir, (set, round), &mut trials)?;
        if args.find_max_rate {
            max_rates.push(MaxRate {
                wake: set.wake.name().to_string(),
                schedule: set.schedule.name().to_string(),
                controllers: set.controllers.name().to_string(),
                plant_threads: set.plant_threads.name().to_string(),
                layout: set.layout.name().to_string(),
                gateway: set.gateway.name().to_string(),
                max_rate_hz: found,
            });
        }
    }
    super::loop_table::print_trials(args, &trials, &max_rates);
    let over_rounds = match args.rounds {
        1 => Vec::new(),
        _ => super::rounds::over_rounds(&trials),
    };
    super::rounds::print(&over_rounds);
    Ok(LoopReport {
        meta,
        machine,
        plant: if args.emulated_board {
            "servo-bridge (emulated board)".into()
        } else {
            "plant-sim".into()
        },
        trials,
        max_rates,
        over_rounds,
    })
}

/// One run at `--rate`, or (`--find-max-rate`) the search; the highest passing rate.
fn search(
    base: &Hand,
    args: &LoopArgs,
    lock: &crate::prefix_lock::PrefixLock,
    dir: &std::path::Path,
    (set, round): (Setting, u32),
    trials: &mut Vec<Trial>,
) -> Result<Option<f64>, Failure> {
    let mut max_rate = None;
    if !args.find_max_rate {
        trials.push(trial(base, args, lock, dir, args.rate, (set, round))?);
    } else {
        let mut lo: Option<f64> = None;
        let mut hi: Option<f64> = None;
        let mut rate = args.rate;
        while hi.is_none() && rate <= 100_000.0 && !crate::base::signal::interrupted() {
            let t = trial(base, args, lock, dir, rate, (set, round))?;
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
                if crate::base::signal::interrupted() {
                    break;
                }
                let mid = ((l + h) / 2.0 / 100.0).round() * 100.0;
                if mid <= l || mid >= h {
                    break;
                }
                let t = trial(base, args, lock, dir, mid, (set, round))?;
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
    Ok(max_rate)
}
