//! `hand sim`.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use shared::config::{self, Config};
use shared::sdre::Variant;
use shared::summary::{summarise, RunLabel};

use crate::failure::{runtime, usage, Failure};

#[derive(Debug, Args)]
pub struct SimArgs {
    /// Configuration file (default: the built-in thumb-sine-preview).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Run reference, controller and plant in this one process.
    #[arg(long)]
    pub in_process: bool,
    /// Output directory (default: runs/<name>-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override the configuration's controller variant.
    #[arg(long, value_parser = parse_variant)]
    pub variant: Option<Variant>,
}

fn parse_variant(s: &str) -> Result<Variant, String> {
    Variant::ALL
        .into_iter()
        .find(|v| v.name() == s)
        .ok_or_else(|| {
            let names: Vec<&str> = Variant::ALL.iter().map(|v| v.name()).collect();
            format!(
                "unknown variant `{s}`; expected one of {}",
                names.join(", ")
            )
        })
}

/// One paragraph describing a configuration.
pub fn describe(cfg: &Config) -> String {
    format!(
        "{}: {} finger ({} joints), {} reference, variant {}, period {} s, duration {} s ({} periods), preview {} points × {} s",
        cfg.name,
        cfg.finger_name,
        cfg.joints(),
        cfg.reference_name,
        cfg.variant.name(),
        cfg.period,
        cfg.duration,
        cfg.steps(),
        cfg.preview_points,
        cfg.preview_spacing
    )
}

pub fn sim(args: SimArgs) -> Result<(), Failure> {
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
    if !args.in_process {
        return Err(usage(anyhow::anyhow!(
            "the multi-process simulation is not built yet; add --in-process"
        )));
    }
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", cfg.name, crate::timestamp::now_utc()))
    });
    println!("{}", describe(&cfg));
    let started = Instant::now();
    let show = cfg.duration > 1.0;
    let rows = shared::sim::run_in_process(&cfg, |done, total| {
        if show && (done % 5_000 == 0 || done == total) {
            eprint!("\r  simulated {done}/{total} periods");
            let _ = std::io::stderr().flush();
        }
    });
    if show {
        eprintln!();
    }
    let rows = rows.map_err(runtime)?;
    let wall = started.elapsed();
    let label = RunLabel {
        name: &cfg.name,
        finger: &cfg.finger_name,
        reference: &cfg.reference_name,
        variant: cfg.variant.name(),
    };
    let summary = summarise(&label, &rows, cfg.joints());
    print!("{}", summary.table());
    println!("wall time {:.3} s (in-process)", wall.as_secs_f64());
    shared::record::write_run(&out, &cfg.source, &rows, cfg.joints(), &summary)
        .with_context(|| format!("writing the run to {}", out.display()))
        .map_err(runtime)?;
    println!(
        "wrote {}/{{config.toml,trajectory.csv,summary.json}}",
        out.display()
    );
    Ok(())
}
