//! `hand sim`: the simulated finger, as a process set over iceoryx2 (default) or in-process.

use crate::base::signal::interrupted;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::report::{label, write_summary, Report};

use anyhow::{anyhow, Context};
use clap::Args;
use shared::config::{self, Config, Hand, Mode, Wake};
use shared::sdre::Variant;

use crate::base::failure::{runtime, usage, Failure};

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
    /// event | spin | hybrid (overrides `ipc.wake`; unset: spin in lockstep, event in realtime).
    #[arg(long)]
    pub wake: Option<Wake>,
    /// Service name prefix (overrides `ipc.prefix`).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Output directory (default: runs/<name>-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an --out directory that exists and is not empty (files of the same names
    /// are replaced); without it such a directory is refused.
    #[arg(long, requires = "out")]
    pub overwrite: bool,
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

/// The hand with the command line's overrides, recorded as used.
pub(crate) fn resolve_hand(args: &SimArgs) -> Result<Hand, Failure> {
    let o = config::Overrides {
        prefix: args.prefix.clone(),
        mode: args.mode,
        wake: args.wake,
        variant: args.variant,
        schedule: args.schedule,
    };
    crate::base::config::hand_of(args.config.as_deref(), &o)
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
    let out = crate::base::run_dir::claim(args.out.as_deref(), args.overwrite, &hand.name)?;
    for cfg in &hand.fingers {
        println!("{}", crate::report::describe_config(cfg));
    }
    let lock = if args.in_process {
        None
    } else {
        Some(crate::set_run::own_prefix(&hand.fingers[0])?)
    };
    crate::base::run_dir::create(&out)?;
    let result = match &lock {
        None => in_process(&hand.fingers[0], &out),
        Some(lock) => crate::set_run::processes(&hand, &out, lock).map(|_| ()),
    };
    crate::plot::plot_fingers(&hand, &out);
    result
}

/// The in-process chain, streamed to `trajectory.csv` period by period (flushed every second).
fn in_process(cfg: &Config, out: &Path) -> Result<(), Failure> {
    let started = Instant::now();
    let meta = crate::meta::Meta::now(cfg, "in-process");
    crate::base::signal::polled()?;
    crate::base::run_dir::write_config(&cfg.source, out)?;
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
