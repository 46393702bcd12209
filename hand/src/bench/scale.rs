//! `hand bench scale`: how the cost grows, in one run: the controller step against the number
//! of joints (1 … 4, both schedules), lockstep throughput through the processes against the
//! number of fingers (1 … 5 of the five-finger hand), and the highest realtime rate the hand
//! runs with no deadline miss and no lost sample; a table and a figure of each.

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use clap::Args;
use serde::Serialize;
use shared::config::{self, Hand, Schedule};

use super::step::{profile, Profile};
use crate::base::failure::{runtime, usage, Failure};
use crate::machine::{self, Machine};

#[derive(Debug, Args, Serialize)]
pub struct ScaleArgs {
    /// Periods profiled per joint count (from a third of a 10 s run on).
    #[arg(long, default_value_t = 2000)]
    pub periods: usize,
    /// Seconds of simulated time per lockstep throughput run.
    #[arg(long, default_value_t = 10.0)]
    pub lockstep_duration: f64,
    /// Seconds per realtime run of the rate search.
    #[arg(long, default_value_t = 30.0)]
    pub rate_duration: f64,
    /// Rates tried in turn (Hz), until one misses a deadline or loses a sample.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "500,1000,2000,5000,10000"
    )]
    pub rates: Vec<f64>,
    /// Fingers of the hand in the throughput runs and the rate search (1 … 5).
    #[arg(long, default_value_t = 5)]
    pub fingers: usize,
    /// Wake-up of the lockstep throughput runs (spin: a lockstep hop is then a poll, not an
    /// event's wake-up).
    #[arg(long, default_value = "spin")]
    pub lockstep_wake: config::Wake,
    /// controller.schedule of the throughput runs and the rate search.
    #[arg(long, default_value = "predicted")]
    pub schedule: Schedule,
    /// SCHED_FIFO priority of every process in the rate search, memory locked (0: none).
    #[arg(long, default_value_t = 80)]
    pub priority: u8,
    /// Service prefix.
    #[arg(long, default_value = "hand-scale")]
    pub prefix: String,
    /// Directory for the runs and figures (default: runs/bench-scale-<UTC time>/).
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
pub struct Throughput {
    pub fingers: usize,
    pub simulated_s: f64,
    pub wall_s: f64,
    pub times_real_time: f64,
}

#[derive(Debug, Serialize)]
pub struct RateTrial {
    pub rate_hz: f64,
    pub passed: bool,
    pub deadline_misses: u64,
    pub lost: u64,
    pub end_to_end_p99_us: f64,
}

#[derive(Debug, Serialize)]
pub struct ScaleReport {
    #[serde(flatten)]
    pub meta: crate::meta::BenchMeta,
    pub machine: Machine,
    pub joints: Vec<Profile>,
    pub throughput: Vec<Throughput>,
    pub rates: Vec<RateTrial>,
    pub max_clean_rate_hz: Option<f64>,
}

/// A finger of `n` links: the thesis' index's first `n` (a fourth: its distal link scaled by
/// 0.8, masses by the ratio and inertias by its cube, as the presets scale), the index's
/// weights for every joint, the thesis' sine, `preview`.
fn finger_of(n: usize) -> String {
    let index = shared::model::Finger::index();
    let base = index.links();
    let links: String = (0..n)
        .map(|k| {
            let (l, m, i) = match base.get(k) {
                Some(l) => (l.length, l.mass, l.inertia),
                None => {
                    let d = base[base.len() - 1];
                    (0.8 * d.length, 0.8 * d.mass, 0.512 * d.inertia)
                }
            };
            format!("[[finger.links]]\nlength = {l:e}\nmass = {m:e}\ninertia = {i:e}\n")
        })
        .collect();
    format!(
        "name = \"joints-{n}\"\n{links}[controller]\nvariant = \"preview\"\nq = [0.7e8, 7.7e2]\nr = [0.2e12]\nf = [0.7e8, 7.7e2]\n[reference]\nkind = \"sine\"\n"
    )
}

/// The first `n` fingers of the five-finger hand with the grasp's weights, sine references,
/// and the run's own `settings` (TOML tables), as one validated hand.
fn hand_of(n: usize, schedule: Schedule, settings: &str) -> Result<Hand, Failure> {
    let names = ["thumb", "index", "middle", "ring", "little"];
    let fingers: String = names[..n]
        .iter()
        .map(|f| format!("[[finger]]\npreset = \"{f}\"\n"))
        .collect();
    let text = format!(
        "name = \"hand-{n}\"\n{fingers}[controller]\nvariant = \"preview\"\nschedule = \"{}\"\nq = [0.7e9, 7.7e3]\nr = [0.2e12]\nf = [0.7e9, 7.7e3]\n[reference]\nkind = \"sine\"\namplitude = 0.3\noffset = 0.5\n{settings}",
        schedule.name()
    );
    config::parse_hand(&text, Path::new("hand bench scale"), &format!("hand-{n}")).map_err(usage)
}

/// The step against the joint count, both schedules.
fn joints(args: &ScaleArgs) -> Result<Vec<Profile>, Failure> {
    let mut out = Vec::new();
    for n in 1..=shared::model::MAX_JOINTS {
        let name = format!("joints-{n}");
        let cfg =
            config::parse(&finger_of(n), Path::new("hand bench scale"), &name).map_err(usage)?;
        for schedule in [Schedule::Measured, Schedule::Predicted] {
            let p = profile(&cfg, schedule, args.periods, 3).map_err(runtime)?;
            let ahead = p.ahead.as_ref().map_or(String::new(), |a| {
                format!(", ahead median {:.2} µs", a.median_us)
            });
            println!(
                "  {n} joint(s), {}: step median {:.2} µs, p99 {:.2} µs{ahead}",
                p.schedule, p.step.median_us, p.step.p99_us
            );
            out.push(p);
        }
    }
    Ok(out)
}

/// Lockstep through the processes, 1 … `fingers` fingers.
fn throughput(
    args: &ScaleArgs,
    dir: &Path,
    lock: &crate::prefix_lock::PrefixLock,
) -> Result<Vec<Throughput>, Failure> {
    let mut out = Vec::new();
    for n in 1..=args.fingers {
        let settings = format!(
            "[run]\nduration = {:?}\n[ipc]\nmode = \"lockstep\"\nwake = \"{}\"\nprefix = \"{}\"\n",
            args.lockstep_duration,
            args.lockstep_wake.name(),
            args.prefix
        );
        let hand = hand_of(n, args.schedule, &settings)?;
        let run_dir = dir.join(format!("lockstep-{n}-fingers"));
        let started = std::time::Instant::now();
        crate::set_run::processes(&hand, &run_dir, lock)?;
        let wall = started.elapsed().as_secs_f64();
        let t = Throughput {
            fingers: n,
            simulated_s: args.lockstep_duration,
            wall_s: wall,
            times_real_time: args.lockstep_duration / wall,
        };
        println!(
            "  lockstep, {n} finger(s): {:.1} s simulated in {wall:.2} s: {:.1}× real time",
            t.simulated_s, t.times_real_time
        );
        out.push(t);
    }
    Ok(out)
}

/// The hand in realtime at each rate in turn, until one fails.
fn rates(
    args: &ScaleArgs,
    dir: &Path,
    lock: &crate::prefix_lock::PrefixLock,
) -> Result<Vec<RateTrial>, Failure> {
    let mut out = Vec::new();
    for &rate in &args.rates {
        if crate::base::signal::interrupted() {
            break;
        }
        let mut settings = format!(
            "[run]\nperiod = {:?}\nduration = {:?}\n[ipc]\nmode = \"realtime\"\nwake = \"hybrid\"\nprefix = \"{}\"\n",
            1.0 / rate,
            (args.rate_duration * rate).round().max(1.0) / rate,
            args.prefix
        );
        if args.priority > 0 {
            settings += &format!(
                "[realtime]\npriority = {}\nlock_memory = true\n",
                args.priority
            );
        }
        let name = format!("hand-{}-{}hz", args.fingers, rate.round());
        let hand = hand_of(args.fingers, args.schedule, &settings)?;
        let reports = crate::set_run::processes(&hand, &dir.join(&name), lock)?;
        let streams = || reports.iter().flat_map(|r| r.streams.iter());
        let misses: u64 = streams().map(|s| s.deadline_misses).sum();
        let lost: u64 = streams().map(|s| s.lost + s.lost_by_consumer).sum();
        let missing: usize = reports.iter().map(|r| r.missing_periods).sum();
        let p99 = reports
            .iter()
            .flat_map(|r| r.latency.iter().filter(|s| s.stage == "end to end"))
            .map(|s| s.p99_us)
            .fold(0.0, f64::max);
        let t = RateTrial {
            rate_hz: rate,
            passed: misses == 0 && lost == 0 && missing == 0,
            deadline_misses: misses,
            lost,
            end_to_end_p99_us: p99,
        };
        println!(
            "  realtime {rate} Hz, {} finger(s), {} s: {} ({misses} deadline misses, {lost} lost, worst finger's end-to-end p99 {p99:.1} µs)",
            args.fingers,
            args.rate_duration,
            if t.passed { "clean" } else { "not clean" }
        );
        let passed = t.passed;
        out.push(t);
        if !passed {
            break;
        }
    }
    Ok(out)
}

fn check(args: &ScaleArgs) -> Result<(), Failure> {
    if !(1..=5).contains(&args.fingers) {
        return Err(usage(anyhow!(
            "--fingers must be 1 to 5, got {}",
            args.fingers
        )));
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !(positive(args.lockstep_duration) && positive(args.rate_duration)) {
        return Err(usage(anyhow!(
            "--lockstep-duration and --rate-duration must be positive"
        )));
    }
    if args.periods == 0 || args.rates.iter().any(|r| !positive(*r)) {
        return Err(usage(anyhow!(
            "--periods must be at least 1 and every --rates entry positive"
        )));
    }
    config::check_name(Path::new("the command line"), "--prefix", &args.prefix).map_err(usage)?;
    Ok(())
}

pub fn run(args: &ScaleArgs) -> Result<ScaleReport, Failure> {
    crate::base::signal::polled()?;
    check(args)?;
    let meta = crate::meta::BenchMeta::bench("scale", args);
    let lock = crate::prefix_lock::take(&args.prefix).map_err(usage)?;
    let dir = crate::base::run_dir::claim(args.out.as_deref(), args.overwrite, "bench-scale")?;
    crate::base::run_dir::create(&dir)?;
    // A line per sub-run, not its whole report and its processes' logs, unless -v.
    let verbose = crate::set_run::verbosity() > 0;
    crate::set_run::print_reports(verbose);
    if !verbose {
        crate::set_run::set_verbosity(-1);
    }
    let machine = machine::describe();
    println!("{}", machine.line());
    println!("step against joints ({} periods × 3):", args.periods);
    let joints = joints(args)?;
    println!(
        "lockstep throughput against fingers ({} schedule, {} wake-up):",
        args.schedule.name(),
        args.lockstep_wake.name()
    );
    let throughput = throughput(args, &dir, &lock)?;
    println!(
        "highest clean realtime rate, {} finger(s), hybrid wake-up:",
        args.fingers
    );
    let rates = rates(args, &dir, &lock)?;
    let max_clean_rate_hz = rates
        .iter()
        .take_while(|t| t.passed)
        .map(|t| t.rate_hz)
        .last();
    match max_clean_rate_hz {
        Some(r) => println!("highest clean rate: {r} Hz"),
        None => println!(
            "no rate from {} Hz up ran clean",
            args.rates.first().copied().unwrap_or(0.0)
        ),
    }
    let report = ScaleReport {
        meta,
        machine,
        joints,
        throughput,
        rates,
        max_clean_rate_hz,
    };
    figures(&report, &dir).map_err(runtime)?;
    Ok(report)
}

/// step-vs-joints.png, throughput-vs-fingers.png, rates.png in `dir`.
fn figures(r: &ScaleReport, dir: &Path) -> anyhow::Result<()> {
    use crate::plot::{color, xy, Line, XyMarks};
    let line = |schedule: &str, f: fn(&Profile) -> f64| -> Vec<(f64, f64)> {
        r.joints
            .iter()
            .filter(|p| p.schedule == schedule)
            .map(|p| (p.joints as f64, f(p)))
            .collect()
    };
    let counts = XyMarks {
        integer_x: true,
        failed: None,
    };
    let path = dir.join("step-vs-joints.png");
    xy(
        &path,
        "controller step against joints (critical path)",
        ("joints", "step [µs]"),
        &[
            Line::solid(
                "measured, median",
                line("measured", |p| p.step.median_us),
                color(0),
            ),
            Line::solid(
                "measured, p99",
                line("measured", |p| p.step.p99_us),
                color(1),
            ),
            Line::solid(
                "predicted, median",
                line("predicted", |p| p.step.median_us),
                color(2),
            ),
            Line::solid(
                "predicted: solved ahead, median",
                line("predicted", |p| {
                    p.ahead.as_ref().map_or(0.0, |a| a.median_us)
                }),
                color(3),
            ),
        ],
        &counts,
    )?;
    println!("figure {}", path.display());
    let path = dir.join("throughput-vs-fingers.png");
    let pts = r
        .throughput
        .iter()
        .map(|t| (t.fingers as f64, t.times_real_time))
        .collect();
    xy(
        &path,
        "lockstep through the processes",
        ("fingers", "× real time"),
        &[Line::solid("throughput", pts, color(0))],
        &counts,
    )?;
    println!("figure {}", path.display());
    rates_figure(r, dir)
}

/// rates.png: the worst finger's end-to-end p99 per rate, the first rate not clean marked.
fn rates_figure(r: &ScaleReport, dir: &Path) -> anyhow::Result<()> {
    use crate::plot::{color, xy, Line, XyMarks};
    let path = dir.join("rates.png");
    let pts = r
        .rates
        .iter()
        .map(|t| (t.rate_hz, t.end_to_end_p99_us))
        .collect();
    let failed = r.rates.iter().find(|t| !t.passed).map(|t| {
        (
            (t.rate_hz, t.end_to_end_p99_us),
            "not clean (misses, losses or gaps)",
        )
    });
    xy(
        &path,
        "realtime hand: worst finger's end-to-end p99 per rate",
        ("rate [Hz]", "end-to-end p99 [µs]"),
        &[Line::solid("p99", pts, color(0))],
        &XyMarks {
            integer_x: false,
            failed,
        },
    )?;
    println!("figure {}", path.display());
    Ok(())
}
