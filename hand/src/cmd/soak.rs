//! `hand soak --duration S`: a long realtime run of the process set, reported as what a soak
//! should show — the resident memory of every process once warm and at the end, the samples
//! lost on every stream and the deadline misses — in `soak.json` beside the usual run files.

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use clap::Args;
use serde::Serialize;
use shared::config::{self, Mode, Wake};

use crate::base::failure::{runtime, usage, Failure};
use crate::memory::ProcessMemory;

#[derive(Debug, Args)]
pub struct SoakArgs {
    /// Length of the soak (s): a whole number of control periods, at most 1e7.
    #[arg(long)]
    pub duration: f64,
    /// Configuration file of a finger or a hand (default: the built-in thumb-sine-preview).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// event | spin | hybrid (overrides `ipc.wake`).
    #[arg(long)]
    pub wake: Option<Wake>,
    /// Service name prefix (overrides `ipc.prefix`).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Output directory (default: runs/<name>-soak-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an --out directory that exists and is not empty (files of the same names
    /// are replaced); without it such a directory is refused.
    #[arg(long, requires = "out")]
    pub overwrite: bool,
}

/// `soak.json`: what it is (schema version, versions, start, settings) and the verdict.
#[derive(Serialize)]
struct SoakFile<'a> {
    #[serde(flatten)]
    meta: crate::meta::Meta,
    #[serde(flatten)]
    soak: &'a SoakReport,
}

/// The soak's verdict figures, in `soak.json`.
#[derive(Debug, Serialize)]
pub struct SoakReport {
    pub machine: crate::machine::Machine,
    pub duration_s: f64,
    pub periods: usize,
    pub memory: Vec<ProcessMemory>,
    /// Samples lost on the way to the recorder and to each stream's consumer, all streams.
    pub samples_lost: u64,
    pub samples_lost_by_consumers: u64,
    pub deadline_misses: u64,
    pub missing_periods: usize,
    pub wall_time_s: f64,
    /// CPU time the hypervisor took from the machine during the run, every CPU summed
    /// (/proc/stat's steal, in ticks of 10 ms); None where the kernel does not count it.
    pub host_steal_ms: Option<f64>,
}

impl SoakReport {
    /// From the run's `summary.json` files (one per finger of a hand; written however the run
    /// ended): the streams of every finger summed, the set's memory, the fewest periods.
    fn of(summaries: &[serde_json::Value], duration: f64, host_steal_ms: Option<f64>) -> Self {
        let streams: Vec<serde_json::Value> = summaries
            .iter()
            .flat_map(|s| s["streams"].as_array().cloned().unwrap_or_default())
            .collect();
        let sum = |key: &str| streams.iter().filter_map(|s| s[key].as_u64()).sum();
        let first = summaries.first().cloned().unwrap_or_default();
        let memory = serde_json::from_value(first["memory"].clone()).unwrap_or_default();
        let each = |key: &'static str| summaries.iter().filter_map(move |s| s[key].as_u64());
        SoakReport {
            machine: crate::machine::describe(),
            duration_s: duration,
            periods: each("periods").min().unwrap_or(0) as usize,
            memory,
            samples_lost: sum("lost"),
            samples_lost_by_consumers: sum("lost_by_consumer"),
            deadline_misses: sum("deadline_misses"),
            missing_periods: each("missing_periods").sum::<u64>() as usize,
            wall_time_s: first["wall_time_s"].as_f64().unwrap_or(f64::NAN),
            host_steal_ms,
        }
    }

    fn print(&self) {
        println!(
            "soak of {:.0} s ({} periods recorded)",
            self.duration_s, self.periods
        );
        println!("{}", self.machine.line());
        for m in &self.memory {
            let growth = m.rss_end_kib as f64 - m.rss_start_kib as f64;
            println!(
                "  {:<14} RSS {} → {} KiB ({:+.0} KiB), peak {} KiB",
                m.process, m.rss_start_kib, m.rss_end_kib, growth, m.rss_peak_kib
            );
        }
        println!(
            "  samples lost {} (by the consumers {}), deadline misses {}, periods missing {}",
            self.samples_lost,
            self.samples_lost_by_consumers,
            self.deadline_misses,
            self.missing_periods
        );
        if let Some(ms) = self.host_steal_ms {
            println!("  the host's steal over the run {ms:.0} ms (every CPU; 0 on bare metal)");
        }
    }
}

/// The hand of the soak: the file (or built-in) in realtime mode, `duration` long.
fn resolve(args: &SoakArgs) -> Result<config::Hand, Failure> {
    let overrides = config::Overrides {
        prefix: args.prefix.clone(),
        mode: Some(Mode::Realtime),
        wake: args.wake,
        variant: None,
        schedule: None,
    };
    let hand = crate::base::config::hand_of(args.config.as_deref(), &overrides)?;
    let mut file = hand.source.clone();
    file.run.duration = args.duration;
    file.name = Some(format!("{}-soak", hand.name));
    let origin = Path::new("--duration");
    config::hand_from_file(file, origin, &hand.name).map_err(usage)
}

/// The run's `summary.json` of each finger (the run directory's own for a single finger).
fn summaries(hand: &config::Hand, out: &Path) -> Vec<serde_json::Value> {
    let paths: Vec<PathBuf> = match hand.fingers.len() {
        1 => vec![out.join("summary.json")],
        _ => hand
            .fingers
            .iter()
            .map(|f| out.join(&f.finger_name).join("summary.json"))
            .collect(),
    };
    paths
        .iter()
        .filter_map(|p| std::fs::read_to_string(p).ok())
        .filter_map(|t| serde_json::from_str(&t).ok())
        .collect()
}

pub fn soak(args: SoakArgs) -> Result<(), Failure> {
    let hand = resolve(&args)?;
    let cfg = &hand.fingers[0];
    let out = crate::base::run_dir::claim(args.out.as_deref(), args.overwrite, &hand.name)?;
    for f in &hand.fingers {
        println!("{}", crate::report::describe_config(f));
    }
    let lock = crate::set_run::own_prefix(cfg)?;
    crate::base::run_dir::create(&out)?;
    let meta = crate::meta::Meta::now(cfg, "realtime");
    // The soak's figures also when the run ended badly (summary.json is written either way).
    let steal = crate::machine::Steal::now();
    let run = crate::set_run::processes(&hand, &out, &lock);
    let steal = steal
        .zip(crate::machine::Steal::now())
        .map(|(a, b)| b.ms_since(a));
    let summaries = summaries(&hand, &out);
    if summaries.is_empty() {
        return run.map(|_| ());
    }
    let soak = SoakReport::of(&summaries, cfg.duration, steal);
    soak.print();
    let path = out.join("soak.json");
    let file = SoakFile { meta, soak: &soak };
    crate::base::run_dir::write_json(&path, &file)?;
    println!("wrote {}", path.display());
    run?;
    if soak.memory.is_empty() {
        return Err(runtime(anyhow!(
            "the set ended before its memory could be taken (a soak needs at least 1 s)"
        )));
    }
    Ok(())
}
