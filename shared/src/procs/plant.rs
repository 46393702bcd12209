//! plant-sim: integrates the finger under each command for one period and publishes the state.

use std::sync::atomic::AtomicBool;

use crate::clock::monotonic_ns;
use crate::ipc;
use crate::msg::source;
use crate::plant::Plant;

use super::plant_side::PlantSide;
use super::wake::Waker;
use super::{linger, setup, stopped, LoopGuard, ProcArgs, ProcError};

/// Run plant-sim until the last period has been simulated (then linger) or `stop` is set.
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    let (cfg, bus) = setup("plant-sim", args)?;
    let (node, cleaned) = ipc::node("plant-sim")?;
    let mut side = PlantSide::open(&node, &bus, &cfg, source::SIMULATED, stop)?;
    eprintln!(
        "plant-sim: {} finger, {} mode, services {}/{}/…; reclaimed {cleaned} dead node(s)",
        cfg.finger_name,
        cfg.mode.name(),
        bus.prefix,
        bus.finger
    );
    let command_name = side.commands.name().to_string();
    let last = cfg.steps() as u64;
    let mut plant = Plant::new(
        &cfg.finger,
        &cfg.initial_angles,
        &cfg.initial_rates,
        cfg.plant_substeps,
    );
    side.publish(&plant, 0, None)?;
    let mut next = 0u64; // the command period we expect
    let period_ns = (cfg.period * 1e9).round() as u64;
    let mut waker = Waker::new(&cfg);
    let guard = LoopGuard::enter();
    while next <= last {
        if stopped(stop) {
            return Ok(());
        }
        waker.wait(&side.commands)?;
        let Some(sample) = side.commands.newest()? else {
            if stopped(stop) {
                return Ok(());
            }
            if side.commands.publishers() == 0 {
                return Err(ProcError::Runtime(format!(
                    "plant-sim: the controller left `{command_name}` before the run ended"
                )));
            }
            continue;
        };
        let received_ns = monotonic_ns();
        let cmd = *sample.payload();
        let stamp = *sample.user_header();
        drop(sample);
        if cmd.k < next {
            continue; // an old command (cannot happen in lockstep)
        }
        if cmd.k >= last {
            break; // the torque at tf is not applied
        }
        plant
            .step(&cmd.tau, cfg.period)
            .map_err(|e| ProcError::Runtime(format!("plant-sim: {e}")))?;
        next = cmd.k + 1;
        if cfg.mode == crate::config::Mode::Realtime {
            // The next command answers the next reference, published one period after this
            // command's.
            waker.expect(cmd.origin_ns + period_ns);
        }
        side.publish(&plant, next, Some((stamp.seq, &cmd, received_ns)))?;
    }
    drop(guard);
    eprintln!(
        "plant-sim: done: {} states sent, {} commands received, {} lost",
        side.states.sent(),
        side.commands.received,
        side.commands.lost
    );
    linger(stop, args.linger);
    Ok(())
}
