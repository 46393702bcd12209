//! plant-sim's loop: [`PlantSim`] coupled to the transport; one state per command.

use std::sync::atomic::AtomicBool;

use shared::config::{Config, Grouping, Mode};
use shared::ipc::{self, Bus};
use shared::msg::Source;
use shared::process::plant_side::PlantSide;
use shared::process::wake::Waker;
use shared::process::{
    linger, setup_hand, stopped, Absence, LoopGuard, ProcArgs, ProcError, ProcessKind,
};

use crate::PlantSim;

/// Run plant-sim for every finger of the hand in two loops (`supervise.plant_threads = "two"`,
/// the default, where the set's real-time request gives the controllers CPUs apart from
/// plant-sim's; one loop otherwise), in one (`"one"`) or each on its own thread
/// (`"per-finger"`); either way a finger whose controller fails or leaves stops only its own
/// simulation. Until each has simulated its last period (then linger) or `stop` is set; the
/// first finger's error, if any.
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    // The CPUs the set may use, read before this process is pinned (the second loop's).
    let pool = shared::rt::allowed_cpus();
    let fingers = setup_hand(ProcessKind::PlantSim, args)?;
    let alone = fingers
        .first()
        .is_some_and(|(c, _)| alone_on_cpus(c, &pool));
    if alone {
        tracing::info!(
            "alone at SCHED_FIFO on its CPUs: its loop polls without yielding (but once in {} polls)",
            shared::process::wake::ALONE_YIELD_EVERY
        );
    }
    if let [(cfg, bus)] = fingers.as_slice() {
        return run_finger(cfg, bus, args, alone, stop);
    }
    match fingers.first().map(|(c, _)| c.supervise.plant_threads) {
        Some(Grouping::One) => return crate::one_loop::run(&fingers, args, stop, alone),
        Some(Grouping::Two) => {
            let Some(cpus) = fingers.first().and_then(|(c, _)| second_cpus(c, &pool)) else {
                tracing::info!("one loop for every finger: a second one runs only on the controllers' CPUs, and the set's real-time request gives them none apart from plant-sim's (realtime.layout = \"split\" at SCHED_FIFO does)");
                return crate::one_loop::run(&fingers, args, stop, alone);
            };
            return two_loops(&fingers, &cpus, args, alone, stop);
        }
        _ => {}
    }
    let results: Vec<Result<(), ProcError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = fingers
            .iter()
            .map(|(cfg, bus)| {
                std::thread::Builder::new()
                    .name(format!("plant-{}", cfg.finger_name))
                    .spawn_scoped(scope, move || run_finger(cfg, bus, args, false, stop))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| match h {
                Ok(h) => h.join().unwrap_or_else(|_| {
                    Err(ProcError::Runtime("a finger's simulation panicked".into()))
                }),
                Err(e) => Err(ProcError::Runtime(format!(
                    "cannot start a finger's thread: {e}"
                ))),
            })
            .collect()
    });
    results.into_iter().find(|r| r.is_err()).unwrap_or(Ok(()))
}

/// Every finger's simulation in two loops (`supervise.plant_threads = "two"`): the last third
/// of the fingers (at least one: the little finger of five) on a second thread, pinned to
/// `cpus` (the controllers'), the others on this one (`alone`: at SCHED_FIFO on its CPUs);
/// the first error, if any.
fn two_loops(
    fingers: &[(Config, Bus)],
    cpus: &[usize],
    args: &ProcArgs,
    alone: bool,
    stop: &AtomicBool,
) -> Result<(), ProcError> {
    let (first, second) = fingers.split_at(fingers.len() - (fingers.len() / 3).max(1));
    // On the controllers' CPU, with commands held to the deadline (`ipc.lead`), a hybrid wait
    // sleeps to half the lead before it: polling longer would only take the CPU from the
    // chain, and the loop runs once the controller sleeps after sending anyway.
    let second: Vec<(Config, Bus)> = second
        .iter()
        .map(|(c, b)| {
            let mut c = c.clone();
            if c.lead_ns > 0 {
                c.spin_margin_ns = c.spin_margin_ns.min(c.lead_ns / 2);
            }
            (c, b.clone())
        })
        .collect();
    let results = std::thread::scope(|scope| {
        let spawned = std::thread::Builder::new()
            .name("plant-second".into())
            .spawn_scoped(scope, || {
                pin_second(&second, cpus);
                crate::one_loop::run(&second, args, stop, false)
            });
        let theirs = match spawned {
            Ok(h) => h,
            Err(e) => {
                return vec![Err(ProcError::Runtime(format!(
                    "cannot start plant-sim's second loop: {e}"
                )))];
            }
        };
        let mine = crate::one_loop::run(first, args, stop, alone);
        let theirs = theirs.join().unwrap_or_else(|_| {
            Err(ProcError::Runtime(
                "plant-sim's second loop panicked".into(),
            ))
        });
        vec![mine, theirs]
    });
    results.into_iter().find(|r| r.is_err()).unwrap_or(Ok(()))
}

/// Whether plant-sim's (first) loop is the set's only process at SCHED_FIFO on its CPUs: it
/// runs at SCHED_FIFO, and reference-gen and the controllers are pinned to other CPUs (the
/// split layout; out of `pool`, the CPUs the set may use).
fn alone_on_cpus(cfg: &Config, pool: &[usize]) -> bool {
    let rt = &cfg.source.realtime;
    let mine = shared::rt::allowed_cpus();
    let apart = |k: ProcessKind| {
        rt.request_from(k, Some(pool))
            .cpus
            .is_some_and(|c| c.iter().all(|x| !mine.contains(x)))
    };
    shared::rt::is_fifo() && apart(ProcessKind::Controller) && apart(ProcessKind::ReferenceGen)
}

/// The CPUs of the second loop: the controllers', when the set's real-time request pins them
/// to CPUs other than plant-sim's (out of `pool`, the CPUs the set may use).
fn second_cpus(cfg: &Config, pool: &[usize]) -> Option<Vec<usize>> {
    let rt = &cfg.source.realtime;
    let chain = rt.request_from(ProcessKind::Controller, Some(pool)).cpus?;
    let plant = rt.request_from(ProcessKind::PlantSim, Some(pool)).cpus;
    (plant.as_ref() != Some(&chain)).then_some(chain)
}

/// Pin the second loop's thread to `cpus` and say where it runs.
fn pin_second(fingers: &[(Config, Bus)], cpus: &[usize]) {
    let names: Vec<&str> = fingers
        .iter()
        .map(|(c, _)| c.finger_name.as_str())
        .collect();
    let names = names.join(", ");
    match shared::rt::pin_thread(cpus) {
        Err(w) => tracing::warn!("the second loop ({names}): {w}"),
        Ok(()) => tracing::info!(
            "the second loop ({names}) on CPUs {:?}, the controllers'",
            shared::rt::allowed_cpus()
        ),
    }
}

/// Say what a finger's simulation serves.
pub(crate) fn announce(cfg: &Config, bus: &Bus, cleaned: u64) {
    tracing::info!(
        "{} finger, {} mode, services {}/{}/…; reclaimed {cleaned} dead node(s)",
        cfg.finger_name,
        cfg.mode.name(),
        bus.prefix,
        bus.finger
    );
}

/// One finger's simulation: one state per command.
fn run_finger(
    cfg: &Config,
    bus: &Bus,
    args: &ProcArgs,
    alone: bool,
    stop: &AtomicBool,
) -> Result<(), ProcError> {
    let (node, cleaned) = ipc::node(bus, ProcessKind::PlantSim)?;
    let mut side = PlantSide::open(&node, bus, cfg, Source::SIMULATED, stop)?;
    announce(cfg, bus, cleaned);
    let command_name = side.commands.name().to_string();
    let last = cfg.steps() as u64;
    let mut plant = PlantSim::new(cfg);
    side.publish(plant.plant(), 0, None)?;
    let mut next = 0u64; // the command period we expect
    let period_ns = (cfg.period * 1e9).round() as u64;
    let mut waker = Waker::new(cfg).alone(alone);
    let mut absence = Absence::new(cfg);
    // Declared after the services: normal priority again before they are torn down.
    let _rt = shared::rt::LeaveOnDrop;
    shared::process::sd::ready("plant-sim");
    let guard = LoopGuard::enter();
    // A command was just taken: every pending one is stepped before the loop waits again (a
    // burst after a stalled period loses none).
    let mut more = false;
    while next <= last {
        if stopped(stop) {
            return Ok(());
        }
        if !more {
            waker.wait(&side.commands)?;
        }
        let Some(c) = side.next_command()? else {
            more = side.pending(); // one was rejected; more may wait
            if more {
                continue;
            }
            if stopped(stop) {
                return Ok(());
            }
            side.rejoin()?;
            if absence.gone(side.commands.publishers() > 0) {
                return Err(ProcError::Runtime(format!(
                    "the controller left `{command_name}` before the run ended (and did not come back within ipc.peer_timeout)"
                )));
            }
            continue;
        };
        absence.back();
        more = true;
        let (cmd, seq, received_ns) = (c.sample, c.seq, c.received_ns);
        if cmd.k < next {
            continue; // an old command (cannot happen in lockstep)
        }
        let stepped = plant.step(&cmd).map_err(|e| ProcError::Step {
            what: format!("the plant failed at period {}", cmd.k),
            source: Box::new(e),
        })?;
        if !stepped {
            break; // the torque at tf is not applied
        }
        next = cmd.k + 1;
        if cfg.mode == Mode::Realtime {
            // The next command answers the next reference, published one period after this
            // command's.
            waker.expect(cmd.origin_ns + period_ns);
        }
        side.publish(plant.plant(), next, Some((seq, &cmd, received_ns)))?;
    }
    drop(guard);
    tracing::info!(
        "done: {} states sent, {} commands received, {} lost, {}",
        side.states.sent(),
        side.commands.received,
        side.commands.lost,
        side.rejected.describe(side.commands.out_of_order)
    );
    linger(stop, args.linger);
    Ok(())
}
