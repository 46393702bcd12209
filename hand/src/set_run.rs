//! A run of the process set: record what it publishes, watch it to its end, stop it, write
//! the run directory and say how it ended. `hand sim`, `hand run` and `hand bench loop` all run
//! their sets through here.

use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context};
use shared::config::{Config, ConfigFile, Hand};
use shared::ipc::Bus;
use shared::process::{ProcArgs, ProcessKind};

use crate::bridge_watch;
use crate::failure::{runtime, usage, Failure};
use crate::memory::MemoryWatch;
use crate::prefix_lock::PrefixLock;
use crate::recorder::Recorder;
use crate::restart::{Decision, Restarts};
use crate::sim_cmd::{install_handler, interrupted, label, write_summary, Report};
use crate::supervise::{describe, Member, ProcessSet};

static VERBOSITY: std::sync::atomic::AtomicI8 = std::sync::atomic::AtomicI8::new(0);

/// The log verbosity the processes of every set are started with (hand's own -v/-q).
pub fn set_verbosity(v: i8) {
    VERBOSITY.store(v, std::sync::atomic::Ordering::Relaxed);
}

/// How a process run ended.
enum End {
    Complete,
    Interrupted,
    /// A child ended and was not restarted (why not, when the policy would restart).
    ChildDied(Member, ExitStatus, String),
    Stalled(f64),
    /// No frame from the servo bridge for this long (s): killed, the safe frame written.
    BridgeHung(f64),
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

/// Where a finger's files go: the run directory for a hand of one, else its subdirectory.
pub fn finger_dir(hand: &Hand, cfg: &Config, out: &Path) -> PathBuf {
    if hand.fingers.len() > 1 {
        out.join(&cfg.finger_name)
    } else {
        out.to_path_buf()
    }
}

/// The processes of a hand's set: the plant, one controller per finger, reference-gen.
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
    let cfg_path = write_config(&hand.source, out)?;
    let metas = hand
        .fingers
        .iter()
        .map(|f| crate::meta::Meta::now(f, f.mode.name()))
        .collect();
    // With the servo bridge, its frames too.
    let servo = plant == ProcessKind::ServoBridge;
    shared::ipc::set_node_timeout(Duration::from_secs_f64(cfg.peer_timeout));
    let mut recorders = open_recorders(hand, out, servo)?;
    install_handler()?;
    let mut common = ProcArgs::new(cfg_path);
    common.prefix = Some(cfg.prefix.clone());
    common.mode = Some(cfg.mode);
    common.wake = Some(cfg.wake);
    common.verbosity = VERBOSITY.load(std::sync::atomic::Ordering::Relaxed);
    let plant_port = port.filter(|_| plant == ProcessKind::ServoBridge);
    let started = Instant::now();
    let mut set =
        ProcessSet::spawn(&members(hand, plant, &common, plant_port.clone())).map_err(runtime)?;
    let mut memory = MemoryWatch::default();
    let mut restarts = Restarts::new(cfg);
    let mut watched = Watched {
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

/// A recorder per finger, each writing into its finger's directory.
fn open_recorders(hand: &Hand, out: &Path, servo: bool) -> Result<Vec<Recorder>, Failure> {
    let mut recorders = Vec::with_capacity(hand.fingers.len());
    for f in &hand.fingers {
        let dir = finger_dir(hand, f, out);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("creating {}", dir.display()))
            .map_err(runtime)?;
        recorders
            .push(Recorder::open(&bus_of(f), &dir, f.joints(), servo, f.wake).map_err(runtime)?);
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

/// Write the configuration as used next to the run.
fn write_config(source: &ConfigFile, out: &Path) -> Result<std::path::PathBuf, Failure> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("creating the output directory {}", out.display()))
        .map_err(runtime)?;
    let cfg_path = out.join("config.toml");
    let text = toml::to_string_pretty(source).map_err(runtime)?;
    std::fs::write(&cfg_path, text)
        .with_context(|| format!("writing {}", cfg_path.display()))
        .map_err(runtime)?;
    Ok(cfg_path)
}

/// When the memory of a set is first taken: once it is warm (5 % of the run, 0.5 to 10 s).
fn warm_after(cfg: &Config) -> Duration {
    Duration::from_secs_f64((cfg.duration * 0.05).clamp(0.5, 10.0))
}

/// What a run's watch looks after besides the recorder.
struct Watched<'a> {
    hand: &'a Hand,
    set: &'a mut ProcessSet,
    memory: &'a mut MemoryWatch,
    restarts: &'a mut Restarts,
    /// The bridge's serial port (runs with the servo bridge).
    port: Option<&'a str>,
    /// When the bridge was last (re)started (CLOCK_MONOTONIC ns).
    bridge_started_ns: u64,
}

/// A child ended: restart it (the bridge's outputs made safe first) or end the run.
fn ended(
    w: &mut Watched,
    name: Member,
    status: ExitStatus,
    at_s: f64,
) -> Result<Option<End>, Failure> {
    match w.restarts.decide(&name, &status) {
        Decision::End(why) => Ok(Some(End::ChildDied(name, status, why))),
        Decision::Restart => {
            eprintln!(
                "hand: {name} {} at {at_s:.3} s; restarting it",
                describe(&status)
            );
            if let (ProcessKind::ServoBridge, Some(port)) = (name.kind, w.port) {
                bridge_watch::safe_on_the_wire(w.hand, port);
            }
            let pid = w.set.restart(&name).map_err(runtime)?;
            if name.kind == ProcessKind::ServoBridge {
                w.bridge_started_ns = shared::clock::monotonic_ns();
            }
            w.restarts.record(&name, &status, at_s, pid);
            Ok(None)
        }
    }
}

/// The memory of the set, taken once it is warm.
fn take_memory(w: &mut Watched) {
    let children: Vec<(String, u32)> = w
        .set
        .pids()
        .into_iter()
        .map(|(k, p)| (k.to_string(), p))
        .collect();
    w.memory.snapshot_start(&children);
}

/// Record until every finger's last period's command, an interruption, a child that ended
/// and was not restarted, or a stall; take the set's memory once it is warm.
fn watch(hand: &Hand, recorders: &mut [Recorder], w: &mut Watched) -> Result<End, Failure> {
    let cfg = &hand.fingers[0];
    let periods = cfg.steps() + 1;
    let last = cfg.steps() as u64;
    let mut progress = crate::progress::Progress::new(cfg.duration > 1.0, periods as u64);
    let mut last_activity = Instant::now();
    let mut seen = 0u64;
    let stall_after = cfg.peer_timeout + 5.0 + 20.0 * cfg.period;
    let started = Instant::now();
    let end = loop {
        if !w.memory.started() && started.elapsed() >= warm_after(cfg) {
            take_memory(w);
        }
        if let Err(e) = poll_all(recorders, Duration::from_millis(10)) {
            w.set.stop(Duration::from_millis(700));
            return Err(runtime(e));
        }
        let samples: u64 = recorders.iter().map(|r| r.samples).sum();
        if samples != seen {
            seen = samples;
            last_activity = Instant::now();
        }
        let done = |r: &Recorder| r.last_command_k().map_or(0, |k| k + 1);
        let k = recorders.iter().map(done).min().unwrap_or(0);
        progress.update(k, || {
            let st: Vec<_> = recorders.iter().flat_map(|r| r.stats()).collect();
            let lost: u64 = st.iter().map(|s| s.lost + s.lost_by_consumer).sum();
            let misses: u64 = st.iter().map(|s| s.deadline_misses).sum();
            format!(", deadline misses {misses}, samples lost {lost}")
        });
        if recorders.iter().all(|r| r.last_command_k() == Some(last)) {
            break End::Complete;
        }
        if interrupted() {
            break End::Interrupted;
        }
        if let Some((name, status)) = w.set.ended() {
            let at = started.elapsed().as_secs_f64();
            if let Some(end) = ended(w, name, status, at)? {
                break end;
            }
        }
        w.restarts.watch(|finger, s| {
            let i = finger.and_then(|f| hand.fingers.iter().position(|c| c.finger_name == f));
            recorders[i.unwrap_or(0)].last_published(s)
        });
        if let Some(gap) = w
            .port
            .and_then(|_| bridge_watch::silent(hand, recorders, w.bridge_started_ns))
        {
            break End::BridgeHung(gap);
        }
        if last_activity.elapsed().as_secs_f64() > stall_after {
            break End::Stalled(last_activity.elapsed().as_secs_f64());
        }
    };
    progress.finish();
    Ok(end)
}

/// The report of what was recorded, with the run directory completed.
/// What the report holds besides what the recorder saw.
struct Extra {
    metas: Vec<crate::meta::Meta>,
    wall: f64,
    servo: bool,
    memory: Vec<crate::memory::ProcessMemory>,
    restarts: Vec<crate::restart::RestartRecord>,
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
            .then(|| crate::sim_cmd::OutputTimes::of(&recorder.outputs, cfg));
        report.memory = extra.memory.clone();
        report.restarts = extra.restarts.clone();
        write_summary(&dir, &report)?;
        if several {
            println!("— finger {} —", cfg.finger_name);
        }
        report.print();
        reports.push(report);
    }
    let files = format!(
        "trajectory.csv,reference.csv,state.csv,command.csv,{}summary.json",
        if extra.servo { "servo.csv," } else { "" }
    );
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

/// The outcome of a run from how it ended and how its processes exited.
fn conclude(
    end: End,
    reports: Vec<Report>,
    statuses: &[(Member, ExitStatus)],
    last_words: &[String],
    set: &mut ProcessSet,
    max_untracked: f64,
) -> Result<Vec<Report>, Failure> {
    match end {
        End::Complete => {
            // A controller whose steps failed exits 1 for that reason: the run says why.
            let failed: usize = reports.iter().map(|r| r.failed_steps).sum();
            let bad: Vec<String> = statuses
                .iter()
                .filter(|(k, s)| {
                    let explained =
                        failed > 0 && k.kind == ProcessKind::Controller && s.code() == Some(1);
                    !(s.success() || explained)
                })
                .map(|(n, s)| {
                    let words = set.last_words(n);
                    format!(
                        "{n} {}; its last words:\n  {}",
                        describe(s),
                        words.join("\n  ")
                    )
                })
                .collect();
            let mut problems = bridge_watch::untracked(&reports, max_untracked);
            if failed > 0 {
                problems.push(format!("{failed} controller steps failed"));
            }
            if !bad.is_empty() {
                problems.push(format!("the run completed but {}", bad.join("\n")));
            }
            if !problems.is_empty() {
                return Err(runtime(anyhow!(problems.join("; "))));
            }
            Ok(reports)
        }
        End::Interrupted => {
            let st: Vec<String> = statuses
                .iter()
                .map(|(n, s)| format!("{n} {}", describe(s)))
                .collect();
            Err(crate::failure::Failure::Interrupted(anyhow!(
                "interrupted; stopped the process set ({})",
                st.join(", ")
            )))
        }
        End::ChildDied(name, status, why) => {
            let mut msg = format!(
                "{name} {} during the run; stopped the others",
                describe(&status)
            );
            if !why.is_empty() {
                msg += &format!(" (not restarted: {why})");
            }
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
        End::BridgeHung(s) => Err(runtime(anyhow!(
            "the servo bridge wrote no frame for {:.0} ms (servo.watchdog): hand killed it, \
             wrote the safe frame to the board itself and stopped the set",
            s * 1e3
        ))),
    }
}
