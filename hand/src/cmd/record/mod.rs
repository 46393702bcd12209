//! `hand record --prefix P`: attach to a set that something else started (systemd, a shell)
//! and write the same run directory as `hand sim` (stream CSVs, trajectory, summary, figures)
//! when the set stops or on Ctrl-C. It only subscribes: it neither creates a service nor
//! imposes settings, and the set never waits for it.

#[cfg(feature = "zenoh")]
pub mod remote;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::anyhow;
use clap::Args;
use iceoryx2::prelude::Node;
use record::inlets::{Attaching, Inlets};
use shared::ipc::{Bus, Inlet, Stream, Svc, RECORD_BUFFER};
use shared::msg::StateSample;

use crate::base::failure::{runtime, usage, Failure};
use crate::base::signal::interrupted;
use crate::recorder::Recorder;
use crate::report::{write_summary, Report};
use crate::summary::RunLabel;

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Service prefix of the set to record.
    #[arg(long, default_value = "hand")]
    pub prefix: String,
    /// Finger name in the service names.
    #[arg(long, default_value = "thumb")]
    pub finger: String,
    /// Output directory (default: runs/record-<prefix>-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an --out directory that exists and is not empty (files of the same names
    /// are replaced); without it such a directory is refused.
    #[arg(long, requires = "out")]
    pub overwrite: bool,
    /// How long to wait for the set to publish a state (s), 0 to 3600.
    #[arg(long, default_value_t = 30.0)]
    pub wait: f64,
    /// Record from another machine through its `hand gateway`: a Zenoh endpoint
    /// (tcp/HOST:7447, tls/HOST:7447) or a Zenoh JSON5 configuration file.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh: Option<String>,
}

/// Subscribe to the streams of the set on `bus` as their services appear (the set creates them
/// when its processes start and publishes only once they have found each other, so the
/// recording has its first samples), and take the joints from the state service's
/// `hand.joints` attribute (else from a first state, read by a probe of its own); waiting up
/// to `wait` s. The node is made first: it takes milliseconds, as long as the set's start.
fn attach(bus: &Bus, wait: f64) -> Result<(Node<Svc>, Inlets, usize), Failure> {
    let (node, _) =
        shared::ipc::named_node(&format!("{}/hand-record", bus.prefix)).map_err(runtime)?;
    let name = bus.service_name(Stream::State);
    let start = Instant::now();
    let mut attaching = Attaching::default();
    let mut probe: Option<Inlet<StateSample>> = None;
    let mut joints = None;
    loop {
        attaching.poll(&node, bus, RECORD_BUFFER);
        if joints.is_none() {
            joints = joints_of(&node, bus, &attaching, &mut probe)?;
        }
        if let Some(n) = joints {
            if !(1..=shared::model::MAX_JOINTS).contains(&n) {
                return Err(runtime(anyhow!("{name} carries {n} joints")));
            }
            if let Some(inlets) = attaching.take() {
                return Ok((node, inlets, n));
            }
        }
        if interrupted() || start.elapsed().as_secs_f64() > wait {
            return Err(runtime(anyhow!(
                "no set publishes on {name} (waited {wait} s): start one with this --prefix and --finger"
            )));
        }
        std::thread::sleep(Duration::from_micros(100));
    }
}

/// The set's joints: its state service's `hand.joints` attribute, or (a publisher that
/// declares none) the first state a probe of its own receives; None while neither is known.
fn joints_of(
    node: &Node<Svc>,
    bus: &Bus,
    attaching: &Attaching,
    probe: &mut Option<Inlet<StateSample>>,
) -> Result<Option<usize>, Failure> {
    let Some(states) = attaching.states() else {
        return Ok(None);
    };
    let declared = states
        .attributes()
        .into_iter()
        .find(|(k, _)| k == shared::ipc::ATTR_JOINTS)
        .and_then(|(_, v)| v.parse::<usize>().ok());
    if declared.is_some() {
        return Ok(declared);
    }
    if probe.is_none() {
        *probe = Inlet::open_existing(node, bus, Stream::State, 1).ok();
    }
    let Some(p) = probe.as_mut() else {
        return Ok(None);
    };
    Ok(p.newest()
        .map_err(runtime)?
        .map(|s| s.payload().joints as usize))
}

/// The recording's directory (`--out`, or runs/<name>-<UTC time>/), claimed (one in use is
/// refused) but not created yet.
pub fn out_dir(args: &RecordArgs, name: &str) -> Result<PathBuf, Failure> {
    crate::base::run_dir::claim(args.out.as_deref(), args.overwrite, name)
}

/// Check the names and the wait of `hand record`.
pub fn check(args: &RecordArgs) -> Result<(), Failure> {
    let origin = Path::new("the command line");
    shared::config::check_name(origin, "--prefix", &args.prefix).map_err(usage)?;
    shared::config::check_name(origin, "--finger", &args.finger).map_err(usage)?;
    if !(0.0..=3600.0).contains(&args.wait) {
        return Err(usage(anyhow!(
            "--wait must be 0 to 3600 s, got {}",
            args.wait
        )));
    }
    Ok(())
}

pub fn record(args: RecordArgs) -> Result<(), Failure> {
    check(&args)?;
    if args.zenoh.is_some() {
        #[cfg(feature = "zenoh")]
        return remote::record(args);
        #[cfg(not(feature = "zenoh"))]
        return Err(crate::base::failure::usage(anyhow::anyhow!(
            crate::base::failure::WITHOUT_ZENOH
        )));
    }
    let bus = Bus::passive(&args.prefix, &args.finger);
    crate::base::signal::polled()?;
    let name = format!("record-{}", args.prefix);
    let out = crate::cmd::record::out_dir(&args, &name)?;
    println!(
        "waiting for a set on {}/{}/… (up to {} s)",
        args.prefix, args.finger, args.wait
    );
    let (node, inlets, joints) = attach(&bus, args.wait)?;
    crate::base::run_dir::create(&out)?;
    let meta = crate::meta::Meta::recorded(&args.prefix, &args.finger);
    let started = Instant::now();
    let mut recorder = Recorder::attached(node, inlets, &out, joints).map_err(runtime)?;
    println!(
        "recording {}/{}/… into {} (Ctrl-C to stop)",
        args.prefix,
        args.finger,
        out.display()
    );
    let stopped = watch(&mut recorder)?;
    let report = report_of(meta, (&name, &args.finger), started, &mut recorder)?;
    conclude(&out, &report, stopped)
}

/// The report of a recording named `name` of `finger`, its recorder stopped.
fn report_of(
    meta: crate::meta::Meta,
    (name, finger): (&str, &str),
    started: Instant,
    recorder: &mut Recorder,
) -> Result<Report, Failure> {
    let recorded = recorder.finish().map_err(runtime)?;
    let label = RunLabel {
        name,
        finger,
        // What the set tracked was generated elsewhere: hand record does not know it.
        reference: "external",
        variant: "recorded",
    };
    let wall = started.elapsed().as_secs_f64();
    Ok(Report::recorded(
        meta, &label, "recorded", wall, recorder, &recorded,
    ))
}

/// Write the summary, print it, draw the figures; exit 130 when Ctrl-C ended the recording.
pub fn conclude(out: &Path, report: &Report, stopped: bool) -> Result<(), Failure> {
    write_summary(out, report)?;
    report.print();
    if let Ok(paths) = crate::plot::plot_run(out) {
        for p in paths {
            println!("figure {}", p.display());
        }
    }
    if stopped {
        return Err(Failure::Interrupted(anyhow!(
            "interrupted; the recording is written"
        )));
    }
    Ok(())
}

/// Record until Ctrl-C (true) or until the set has had no publisher for a second (false).
fn watch(recorder: &mut Recorder) -> Result<bool, Failure> {
    let mut gone_since: Option<Instant> = None;
    loop {
        recorder.poll(Duration::from_millis(10)).map_err(runtime)?;
        if interrupted() {
            return Ok(true);
        }
        if recorder.set_alive() {
            gone_since = None;
        } else if gone_since.get_or_insert_with(Instant::now).elapsed() > Duration::from_secs(1) {
            // What the set published on its way out is in.
            recorder.poll(Duration::ZERO).map_err(runtime)?;
            return Ok(false);
        }
    }
}
