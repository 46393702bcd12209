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

/// Run plant-sim for every finger of the hand, each on its own thread (or all in one loop:
/// `supervise.plant_threads = "one"`; either way a finger whose controller fails or leaves
/// stops only its own simulation), until each has simulated its last period (then linger) or
/// `stop` is set; the first finger's error, if any.
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    let fingers = setup_hand(ProcessKind::PlantSim, args)?;
    if let [(cfg, bus)] = fingers.as_slice() {
        return run_finger(cfg, bus, args, stop);
    }
    if fingers
        .first()
        .is_some_and(|(c, _)| c.supervise.plant_threads == Grouping::One)
    {
        return crate::one_loop::run(&fingers, args, stop);
    }
    let results: Vec<Result<(), ProcError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = fingers
            .iter()
            .map(|(cfg, bus)| {
                std::thread::Builder::new()
                    .name(format!("plant-{}", cfg.finger_name))
                    .spawn_scoped(scope, move || run_finger(cfg, bus, args, stop))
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
    let mut waker = Waker::new(cfg);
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
