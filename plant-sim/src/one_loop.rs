//! plant-sim's single loop for a hand (`supervise.plant_threads = "one"`): every finger's
//! simulation on one thread, each stepped as its command comes; a finger whose controller
//! fails or leaves stops only its own simulation.

use std::sync::atomic::AtomicBool;

use shared::config::{Config, Mode};
use shared::ipc::{self, Bus};
use shared::msg::Source;
use shared::process::plant_side::{Command, PlantSide};
use shared::process::wake::Waker;
use shared::process::{linger, stopped, Absence, LoopGuard, ProcArgs, ProcError, ProcessKind};

use crate::PlantSim;

/// One finger of the loop.
struct Sim<'a> {
    cfg: &'a Config,
    side: PlantSide,
    plant: PlantSim,
    /// The command period it expects.
    next: u64,
    absence: Absence,
    /// Its simulation ended (its last period, or an error).
    done: bool,
    error: Option<ProcError>,
}

/// Every finger's simulation in one loop until each has simulated its last period (then
/// linger) or `stop` is set (`alone`: at SCHED_FIFO alone on its CPUs, polling without
/// yielding); the first finger's error, if any.
pub fn run(
    fingers: &[(Config, Bus)],
    args: &ProcArgs,
    stop: &AtomicBool,
    alone: bool,
) -> Result<(), ProcError> {
    let Some((_, bus)) = fingers.first() else {
        return Ok(());
    };
    let (node, cleaned) = ipc::node(bus, ProcessKind::PlantSim)?;
    let mut sims = Vec::with_capacity(fingers.len());
    for (cfg, bus) in fingers {
        let mut side = PlantSide::open(&node, bus, cfg, Source::SIMULATED, stop)?;
        crate::run::announce(cfg, bus, cleaned);
        let plant = PlantSim::new(cfg);
        side.publish(plant.plant(), 0, None)?;
        sims.push(Sim {
            cfg,
            side,
            plant,
            next: 0,
            absence: Absence::new(cfg),
            done: false,
            error: None,
        });
    }
    // Declared after the services: normal priority again before they are torn down.
    let _rt = shared::rt::LeaveOnDrop;
    shared::process::sd::ready("plant-sim");
    let guard = LoopGuard::enter();
    let finished = run_loop(&mut sims, stop, alone)?;
    drop(guard);
    if !finished {
        return Ok(());
    }
    for s in &sims {
        tracing::info!(
            "{}: done: {} states sent, {} commands received, {} lost, {}",
            s.cfg.finger_name,
            s.side.states.sent(),
            s.side.commands.received,
            s.side.commands.lost,
            s.side.rejected.describe(s.side.commands.out_of_order)
        );
    }
    linger(stop, args.linger);
    match sims.into_iter().find_map(|s| s.error) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The loop; true when every finger's simulation ended, false when stopped.
fn run_loop(sims: &mut [Sim], stop: &AtomicBool, alone: bool) -> Result<bool, ProcError> {
    let Some(first) = sims.first() else {
        return Ok(true);
    };
    let period_ns = (first.cfg.period * 1e9).round() as u64;
    let realtime = first.cfg.mode == Mode::Realtime;
    let mut waker = Waker::new(first.cfg).alone(alone);
    // The newest command period answered, and when the next one's commands are due.
    let (mut newest, mut due_ns) = (0u64, u64::MAX);
    loop {
        if stopped(stop) {
            return Ok(false);
        }
        let mut came = false;
        for s in sims.iter_mut().filter(|s| !s.done) {
            let Some(c) = s.side.next_command()? else {
                // One rejected: more may wait. Every pending command is stepped before the
                // loop waits again (a burst after a stalled period loses none).
                came |= s.side.pending();
                continue;
            };
            came = true;
            s.absence.back();
            // The next commands are due a period after the first of this period's references.
            let origin = c.sample.origin_ns + period_ns;
            match step(s, c)? {
                Some(k) if k > newest => (newest, due_ns) = (k, origin),
                Some(k) if k == newest => due_ns = due_ns.min(origin),
                _ => {}
            }
        }
        if sims.iter().all(|s| s.done) {
            return Ok(true);
        }
        if realtime && came && sims.iter().all(|s| s.done || s.next > newest) {
            // Every finger answered: the next commands answer the next references.
            waker.expect(due_ns);
        }
        if !came {
            absent(sims)?;
            let Some(wait) = sims
                .iter()
                .find(|s| !s.done && s.next <= newest)
                .or_else(|| sims.iter().find(|s| !s.done))
            else {
                return Ok(true);
            };
            waker.wait(&wait.side.commands)?;
        }
    }
}

/// Finger `s`'s answer to command `c`: the next state published; the command's period, or
/// None for an old one. A plant that fails, or the command of the last period (its torque is
/// not applied), ends the finger's simulation.
fn step(s: &mut Sim, c: Command) -> Result<Option<u64>, ProcError> {
    let (cmd, seq, received_ns) = (c.sample, c.seq, c.received_ns);
    if cmd.k < s.next {
        return Ok(None); // an old command (cannot happen in lockstep)
    }
    match s.plant.step(&cmd) {
        Ok(true) => {
            s.next = cmd.k + 1;
            s.side
                .publish(s.plant.plant(), s.next, Some((seq, &cmd, received_ns)))?;
            s.done = s.next > s.cfg.steps() as u64;
        }
        Ok(false) => s.done = true,
        Err(e) => {
            s.done = true;
            s.error = Some(ProcError::Step {
                what: format!(
                    "the plant of {} failed at period {}",
                    s.cfg.finger_name, cmd.k
                ),
                source: Box::new(e),
            });
        }
    }
    Ok(Some(cmd.k))
}

/// While no command comes: a restarted controller is given each finger's last state again,
/// and a finger whose controller has been gone longer than `ipc.peer_timeout` stops.
fn absent(sims: &mut [Sim]) -> Result<(), ProcError> {
    for s in sims.iter_mut().filter(|s| !s.done) {
        s.side.rejoin()?;
        if s.absence.gone(s.side.commands.publishers() > 0) {
            s.done = true;
            s.error = Some(ProcError::Runtime(format!(
                "the controller left `{}` before the run ended (and did not come back within ipc.peer_timeout)",
                s.side.commands.name()
            )));
        }
    }
    Ok(())
}
