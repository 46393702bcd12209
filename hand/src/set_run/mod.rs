//! A run of the process set: record what it publishes, watch it to its end, stop it, write
//! the run directory and say how it ended. `hand sim`, `hand run` and `hand bench loop` all run
//! their sets through here.

use std::path::Path;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context};
use shared::config::{Config, Grouping, Hand, Mode, Wake};
use shared::ipc::Bus;
use shared::process::{ProcArgs, ProcessKind};

use crate::base::failure::{runtime, usage, Failure};
use crate::bridge_watch;
use crate::memory::MemoryWatch;
use crate::prefix_lock::PrefixLock;
use crate::recorder::Recorder;
use crate::report::{label, write_summary, Report};
use crate::restart::Restarts;
use crate::supervise::{Member, ProcessSet};

mod end;
mod watch;

use end::{conclude, End};
use watch::{watch, Watched};

static VERBOSITY: std::sync::atomic::AtomicI8 = std::sync::atomic::AtomicI8::new(0);

/// The log verbosity the processes of every set are started with (hand's own -v/-q).
pub fn set_verbosity(v: i8) {
    VERBOSITY.store(v, std::sync::atomic::Ordering::Relaxed);
}

/// The verbosity set by [`set_verbosity`] (0 by default).
pub fn verbosity() -> i8 {
    VERBOSITY.load(std::sync::atomic::Ordering::Relaxed)
}

/// Whether a set run prints its reports and the files it wrote.
static REPORTS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// Print each set run's reports (the default) or not (a bench of many sub-runs prints a line
/// of its own per run instead).
pub fn print_reports(on: bool) {
    REPORTS.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// Run the process set of `hand` with plant-sim, record into `out`, print the reports and
/// return them (one per finger).
pub fn processes(hand: &Hand, out: &Path, lock: &PrefixLock) -> Result<Vec<Report>, Failure> {
    processes_with(hand, out, ProcessKind::PlantSim, None, lock)
}

/// Take the configuration's prefix for a set (exit 2 naming who holds it): the first thing a
/// command that starts a set does, before it creates anything.
pub fn own_prefix(cfg: &Config) -> Result<PrefixLock, Failure> {
    // Every process binary is there, or nothing starts (and no run directory is left).
    for kind in [
        ProcessKind::ReferenceGen,
        ProcessKind::Controller,
        ProcessKind::PlantSim,
        ProcessKind::ServoBridge,
    ] {
        crate::supervise::binary(kind.name()).map_err(usage)?;
    }
    crate::prefix_lock::take(&cfg.prefix).map_err(usage)
}

pub use crate::base::run_dir::finger_dir;

/// The processes of a hand's set: the plant, one controller per finger (or one for the hand:
/// `supervise.controllers = "one"`), reference-gen.
fn members(
    hand: &Hand,
    plant: ProcessKind,
    common: &ProcArgs,
    port: Option<String>,
) -> Vec<(Member, ProcArgs)> {
    let mut plant_args = common.clone();
    plant_args.port = port;
    let mut specs = vec![(Member::of(plant), plant_args)];
    let several = hand.fingers.len() > 1;
    let one = hand
        .fingers
        .first()
        .is_some_and(|c| c.supervise.controllers == Grouping::One);
    if several && one {
        // No --finger: the controller serves every finger of the hand.
        specs.push((Member::of(ProcessKind::Controller), common.clone()));
        specs.push((Member::of(ProcessKind::ReferenceGen), common.clone()));
        return specs;
    }
    for f in &hand.fingers {
        let mut args = common.clone();
        let finger = several.then(|| f.finger_name.clone());
        args.finger = finger.clone();
        specs.push((
            Member {
                kind: ProcessKind::Controller,
                finger,
            },
            args,
        ));
    }
    specs.push((Member::of(ProcessKind::ReferenceGen), common.clone()));
    specs
}

/// What a set's start says of its real-time setting: polling on too few CPUs, device
/// interrupts on its CPUs (docs/process-set.md).
fn say_at_start(hand: &Hand, cfg: &Config, plant: ProcessKind) {
    warn_of_polling(hand, cfg, plant);
    if let Some(note) = crate::base::irqs::report(&cfg.source.realtime, plant) {
        eprintln!("hand: note: {note}");
    }
}

/// Warn of controllers and plants that would poll without sleeping (spin in realtime, spin
/// or hybrid in lockstep) at SCHED_FIFO on too few CPUs (docs/process-set.md).
fn warn_of_polling(hand: &Hand, cfg: &Config, plant: ProcessKind) {
    let polling =
        cfg.wake == Wake::Spin || (cfg.mode == Mode::Lockstep && cfg.wake == Wake::Hybrid);
    if let Some(w) = polling
        .then(|| {
            let n = hand.fingers.len();
            let each = |g: Grouping| match g {
                Grouping::One => 1,
                Grouping::Two => n.min(2),
                Grouping::PerFinger => n,
            };
            let plants = match plant {
                ProcessKind::PlantSim => each(cfg.supervise.plant_threads),
                _ => 1, // the bridge: one loop for the hand
            };
            let controllers = each(cfg.supervise.controllers);
            cfg.source.realtime.spin_warning(controllers, plants, plant)
        })
        .flatten()
    {
        eprintln!("hand: warning: {w}");
    }
}

/// As [`processes`] with `plant` in the plant's place (plant-sim or the servo bridge, with
/// its serial port).
pub fn processes_with(
    hand: &Hand,
    out: &Path,
    plant: ProcessKind,
    port: Option<String>,
    // Proof that this `hand` holds the prefix.
    _lock: &PrefixLock,
) -> Result<Vec<Report>, Failure> {
    let cfg = hand
        .fingers
        .first()
        .ok_or_else(|| usage(anyhow!("the hand has no finger")))?;
    let cfg_path = crate::base::run_dir::write_config(&hand.source, out)?;
    let metas = hand
        .fingers
        .iter()
        .map(|f| crate::meta::Meta::now(f, f.mode.name()))
        .collect();
    let servo = plant == ProcessKind::ServoBridge; // then its frames are recorded too
    shared::ipc::set_node_timeout(Duration::from_secs_f64(cfg.peer_timeout));
    say_at_start(hand, cfg, plant);
    let mut recorders = open_recorders(hand, out, servo)?;
    // The recorders' writers keep the scheduling hand started with; this thread polls them.
    let own_realtime = crate::base::own_realtime::apply(&cfg.source.realtime);
    crate::base::signal::polled()?;
    let common = common_args(cfg, cfg_path);
    let plant_port = port.filter(|_| plant == ProcessKind::ServoBridge);
    let started = Instant::now();
    let mut set =
        ProcessSet::spawn(&members(hand, plant, &common, plant_port.clone())).map_err(runtime)?;
    let mut memory = MemoryWatch::default();
    let mut restarts = Restarts::new(cfg);
    let members: Vec<u32> = set.pids().into_iter().map(|(_, p)| p).collect();
    for r in &mut recorders {
        r.trust_only(&members);
    }
    let mut watched = Watched {
        members,
        hand,
        set: &mut set,
        memory: &mut memory,
        restarts: &mut restarts,
        port: plant_port.as_deref(),
        bridge_started_ns: 0,
    };
    let end = watch(hand, &mut recorders, &mut watched)?;
    // The memory while every child is still there, then the set stopped.
    let memory = memory.finish();
    let (statuses, last_words) =
        stop_set(hand, &end, &mut set, &mut recorders, plant_port.as_deref());
    drop(own_realtime); // the report at the scheduling hand started with
    let wall = started.elapsed().as_secs_f64();
    // A child that was killed leaves its node behind; reclaim it.
    if let Ok((node, _)) = shared::ipc::named_node("hand-cleanup") {
        let _ = node.try_cleanup_dead_nodes();
    }
    let extra = Extra {
        metas,
        wall,
        servo,
        memory,
        restarts: restarts.records,
    };
    let reports = record(hand, out, &mut recorders, extra)?;
    // Enforced in realtime only: lockstep runs at the machine's pace, so its servo frames hold
    // whenever the chain is slower than the wall clock; that is reported, not a failure.
    let max_untracked = match cfg.mode {
        shared::config::Mode::Realtime => cfg.servo.max_untracked,
        shared::config::Mode::Lockstep => f64::INFINITY,
    };
    conclude(
        end,
        reports,
        &statuses,
        &last_words,
        &mut set,
        max_untracked,
    )
}

/// Stop the set after its watch ended: a hung bridge killed at once and the board made safe,
/// the samples in flight taken, every child stopped, a bridge that died made safe from here,
/// and what the set published on its way out taken. Each child's status, and the last words
/// of the child whose death ended the run.
fn stop_set(
    hand: &Hand,
    end: &End,
    set: &mut ProcessSet,
    recorders: &mut [Recorder],
    port: Option<&str>,
) -> (Vec<(Member, ExitStatus)>, Vec<String>) {
    let hung = matches!(end, End::BridgeHung(_));
    if let (true, Some(port)) = (hung, port) {
        // Killed at once (a stopped process takes no SIGTERM), then the board made safe.
        set.kill(&Member::of(ProcessKind::ServoBridge));
        bridge_watch::safe_on_the_wire(hand, port);
    }
    let _ = poll_all(recorders, Duration::ZERO);
    let last_words = match end {
        End::ChildDied(name, _, _) => set.last_words(name),
        _ => Vec::new(),
    };
    let statuses = set.stop(Duration::from_millis(700));
    if let Some(port) = port {
        let bridge_failed = statuses
            .iter()
            .any(|(k, s)| k.kind == ProcessKind::ServoBridge && !s.success());
        if bridge_failed && !hung {
            bridge_watch::safe_on_the_wire(hand, port);
        }
    }
    // What the set published on its way out (the bridge's safe frame).
    let _ = poll_all(recorders, Duration::ZERO);
    (statuses, last_words)
}

/// The arguments every member of the set is started with.
fn common_args(cfg: &Config, cfg_path: std::path::PathBuf) -> ProcArgs {
    let mut common = ProcArgs::new(cfg_path);
    common.prefix = Some(cfg.prefix.clone());
    common.mode = Some(cfg.mode);
    common.wake = Some(cfg.wake);
    common.verbosity = VERBOSITY.load(std::sync::atomic::Ordering::Relaxed);
    common
}

/// A recorder per finger, each writing into its finger's directory.
fn open_recorders(hand: &Hand, out: &Path, servo: bool) -> Result<Vec<Recorder>, Failure> {
    let mut recorders = Vec::with_capacity(hand.fingers.len());
    for f in &hand.fingers {
        let dir = finger_dir(hand, f, out);
        crate::base::run_dir::create(&dir)?;
        let mut r = Recorder::open(&bus_of(f), &dir, f.joints(), servo, f.wake).map_err(runtime)?;
        if f.mode == shared::config::Mode::Realtime {
            r.set_lead(f.lead_ns);
        }
        recorders.push(r);
    }
    Ok(recorders)
}

fn bus_of(cfg: &Config) -> Bus {
    Bus::of(cfg)
}

/// Take what every recorder has pending (the first waits up to `timeout` for a command).
/// Every recorder is polled; the first error is returned.
fn poll_all(recorders: &mut [Recorder], timeout: Duration) -> anyhow::Result<()> {
    let mut result = Ok(());
    for (i, r) in recorders.iter_mut().enumerate() {
        let polled = r.poll(if i == 0 { timeout } else { Duration::ZERO });
        if result.is_ok() {
            result = polled;
        }
    }
    result
}

/// The report of what was recorded, with the run directory completed.
/// What the report holds besides what the recorder saw.
struct Extra {
    metas: Vec<crate::meta::Meta>,
    wall: f64,
    servo: bool,
    memory: Vec<crate::memory::ProcessMemory>,
    restarts: Vec<crate::report::RestartRecord>,
}

/// Every finger's report, its files completed (and, for a hand of several, the hand's
/// summary beside them).
fn record(
    hand: &Hand,
    out: &Path,
    recorders: &mut [Recorder],
    extra: Extra,
) -> Result<Vec<Report>, Failure> {
    let several = hand.fingers.len() > 1;
    let printing = REPORTS.load(std::sync::atomic::Ordering::Relaxed);
    let mut reports = Vec::with_capacity(recorders.len());
    for ((cfg, recorder), meta) in hand
        .fingers
        .iter()
        .zip(recorders.iter_mut())
        .zip(extra.metas)
    {
        let dir = finger_dir(hand, cfg, out);
        let recorded = recorder
            .finish()
            .with_context(|| format!("writing the run to {}", dir.display()))
            .map_err(runtime)?;
        let mut report = Report::recorded(
            meta,
            &label(cfg),
            cfg.mode.name(),
            extra.wall,
            recorder,
            &recorded,
        );
        report.servo_outputs = extra
            .servo
            .then(|| crate::report::OutputTimes::of(&recorder.outputs, cfg));
        report.memory = extra.memory.clone();
        report.restarts = extra.restarts.clone();
        write_summary(&dir, &report)?;
        if several && printing {
            println!("— finger {} —", cfg.finger_name);
        }
        if printing {
            report.print();
        }
        reports.push(report);
    }
    let files = format!(
        "trajectory.csv,reference.csv,state.csv,command.csv,{}summary.json,units.json",
        if extra.servo { "servo.csv," } else { "" }
    );
    if !printing {
        if several {
            crate::hand_summary::HandSummary::of(hand, &reports).write(out)?;
        }
        return Ok(reports);
    }
    if several {
        let total = crate::hand_summary::HandSummary::of(hand, &reports);
        total.print();
        total.write(out)?;
        println!(
            "wrote {}/{{config.toml,summary.json}} and {}/<finger>/{{{files}}} for {}",
            out.display(),
            out.display(),
            hand.names().join(", ")
        );
    } else {
        println!("wrote {}/{{config.toml,{files}}}", out.display());
    }
    Ok(reports)
}
