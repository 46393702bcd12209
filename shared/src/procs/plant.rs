//! plant-sim: integrates the finger under each command for one period and publishes the state.

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use crate::clock::monotonic_ns;
use crate::ipc::{self, Inlet, Outlet, Probe, Stream};
use crate::msg::{source, CommandSample, ReferenceSample, Stamp, StateSample};
use crate::plant::Plant;
use crate::sim::time_of;

use super::{linger, setup, stopped, wait_next, LoopGuard, ProcArgs, ProcError};

/// Run plant-sim until the last period has been simulated (then linger) or `stop` is set.
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    let (cfg, bus) = setup("plant-sim", args)?;
    let (node, cleaned) = ipc::node("plant-sim")?;
    let mut commands = Inlet::<CommandSample>::open(&node, &bus, Stream::Command, 1)?;
    let references = Probe::<ReferenceSample>::open(&node, &bus, Stream::Reference)?;
    let mut states = Outlet::<StateSample>::open(&node, &bus, Stream::State)?;
    eprintln!(
        "plant-sim: {} finger, {} mode, services {}/{}/…; reclaimed {cleaned} dead node(s)",
        cfg.finger_name,
        cfg.mode.name(),
        bus.prefix,
        bus.finger
    );
    let command_name = commands.name().to_string();
    {
        let (c, r) = (&commands, &references);
        ipc::wait_for_peers(
            &mut [
                (
                    &command_name,
                    "a publisher",
                    "is the controller running with the same prefix?",
                    &mut || c.publishers() >= 1,
                ),
                (
                    r.name(),
                    "a publisher",
                    "is reference-gen running with the same prefix?",
                    &mut || r.publishers() >= 1,
                ),
            ],
            Duration::from_secs_f64(cfg.peer_timeout),
            &|| stopped(stop),
        )?;
    }
    let n = cfg.joints();
    let last = cfg.steps() as u64;
    let mut plant = Plant::new(
        &cfg.finger,
        &cfg.initial_angles,
        &cfg.initial_rates,
        cfg.plant_substeps,
    );
    let publish = |states: &mut Outlet<StateSample>,
                   plant: &Plant,
                   k: u64,
                   cmd: Option<(&Stamp, &CommandSample, u64)>,
                   lost: u64| {
        states.publish(|s| {
            s.k = k;
            s.t = time_of(k as usize, cfg.period);
            s.joints = n as u32;
            s.source = source::SIMULATED;
            s.q = plant.q;
            s.qd = plant.qd;
            s.command_seq = cmd.map_or(u64::MAX, |(st, _, _)| st.seq);
            s.origin_ns = cmd.map_or(0, |(_, c, _)| c.origin_ns);
            s.commands_lost = lost;
            s.command_received_ns = cmd.map_or(0, |(_, _, r)| r);
        })
    };
    publish(&mut states, &plant, 0, None, 0)?;
    let mut next = 0u64; // the command period we expect
    let guard = LoopGuard::enter();
    while next <= last {
        if stopped(stop) {
            return Ok(());
        }
        wait_next(&commands, cfg.wake)?;
        let Some(sample) = commands.newest()? else {
            if stopped(stop) {
                return Ok(());
            }
            if commands.publishers() == 0 {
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
        publish(
            &mut states,
            &plant,
            next,
            Some((&stamp, &cmd, received_ns)),
            commands.lost,
        )?;
    }
    drop(guard);
    eprintln!(
        "plant-sim: done: {} states sent, {} commands received, {} lost",
        states.sent(),
        commands.received,
        commands.lost
    );
    linger(stop, args.linger);
    Ok(())
}
