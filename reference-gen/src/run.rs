//! reference-gen's loop: [`RefGen`] coupled to the transport; one reference sample per period,
//! in lockstep with the plant's state or on absolute deadlines.

use std::sync::atomic::AtomicBool;

use shared::clock::monotonic_ns;
use shared::config::{Config, Mode, Wake};
use shared::ipc::{self, Inlet, Outlet, Probe, Stream};
use shared::msg::{CommandSample, ReferenceSample, StateSample};
use shared::process::wake::{pace_until, yield_until, Waker};
use shared::process::{
    linger, setup_hand, stopped, wait_for_publishers, Absence, LoopGuard, ProcArgs, ProcError,
    ProcessKind,
};

use crate::RefGen;

/// One finger's services and generator.
struct FingerPorts<'c> {
    gen: RefGen<'c>,
    plant: PlantWatch,
    states: Inlet<StateSample>,
    commands: Probe<CommandSample>,
    references: Outlet<ReferenceSample>,
}

/// Run reference-gen for every finger of the hand until the last period is published (then
/// linger) or `stop` is set: one clock, every finger's reference of period k stamped with the
/// same deadline.
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    let fingers = setup_hand(ProcessKind::ReferenceGen, args)?;
    let Some((cfg, bus)) = fingers.first() else {
        return Ok(());
    };
    let (node, cleaned) = ipc::node(bus, ProcessKind::ReferenceGen)?;
    let mut ports = Vec::with_capacity(fingers.len());
    for (cfg, bus) in &fingers {
        ports.push(FingerPorts {
            gen: RefGen::new(cfg),
            plant: PlantWatch {
                newest: None,
                waker: Waker::new(cfg),
                absence: Absence::new(cfg),
            },
            states: Inlet::<StateSample>::open_for(&node, bus, Stream::State, 1, cfg.wake)?,
            commands: Probe::<CommandSample>::open(&node, bus, Stream::Command)?,
            references: Outlet::<ReferenceSample>::open(&node, bus, Stream::Reference)?,
        });
    }
    let names: Vec<&str> = fingers
        .iter()
        .map(|(c, _)| c.finger_name.as_str())
        .collect();
    tracing::info!(
        "{} reference, {} mode, period {} s, {} periods, services {}/{{{}}}/…; reclaimed {cleaned} dead node(s)",
        cfg.reference_name,
        cfg.mode.name(),
        cfg.period,
        cfg.steps() + 1,
        bus.prefix,
        names.join(",")
    );
    for f in &mut ports {
        wait_for_peers_of(f, cfg, stop)?;
        // Connected now, not on the first period (shared memory mapped under mlockall).
        f.states.connect()?;
        f.references.connect()?;
    }
    // Wait for every initial state: the chains are connected and the plant has started.
    for f in &mut ports {
        if !f.plant.wait_for(&mut f.states, 0, stop)? {
            return Ok(());
        }
    }
    // Declared after the services: normal priority again before they are torn down.
    let _rt = shared::rt::LeaveOnDrop;
    shared::process::sd::ready("reference-gen");
    // Each finger's first reference, computed before the loop (then each next one ahead).
    let mut next: Vec<Box<ReferenceSample>> = ports
        .iter_mut()
        .map(|f| {
            let mut r = Box::new(shared::msg::blank::<ReferenceSample>());
            f.gen.fill(0, 0, 0, &mut r);
            f.references.stage(&r);
            r
        })
        .collect();
    let guard = LoopGuard::enter();
    let Some(misses) = publish_all(cfg, &mut ports, &mut next, stop)? else {
        return Ok(());
    };
    drop(guard);
    for f in &ports {
        tracing::info!(
            "done: {} references sent to {}, {} deadline misses",
            f.references.sent(),
            f.references.name(),
            misses
        );
    }
    linger(stop, args.linger);
    Ok(())
}

/// Wait until a finger's controller and plant have published (so they have subscribed).
fn wait_for_peers_of(f: &FingerPorts, cfg: &Config, stop: &AtomicBool) -> Result<(), ProcError> {
    let sn = f.states.name().to_string();
    wait_for_publishers(
        &[
            (
                f.commands.name(),
                "is the controller running with the same prefix (and --finger)?",
                &|| f.commands.publishers(),
            ),
            (
                sn.as_str(),
                "is plant-sim (or servo-bridge) running with the same prefix?",
                &|| f.states.publishers(),
            ),
        ],
        cfg,
        stop,
    )
}

/// What reference-gen knows of the plant: the newest state's period.
struct PlantWatch {
    newest: Option<u64>,
    /// In lockstep nothing is scheduled: a hybrid wait polls.
    waker: Waker,
    /// The plant may restart within ipc.peer_timeout.
    absence: Absence,
}

impl PlantWatch {
    /// Wait until the state of period `k` has arrived; false when stopped first.
    fn wait_for(
        &mut self,
        states: &mut Inlet<StateSample>,
        k: u64,
        stop: &AtomicBool,
    ) -> Result<bool, ProcError> {
        while self.newest.is_none_or(|n| n < k) {
            if stopped(stop) {
                return Ok(false);
            }
            self.waker.wait(states)?;
            if let Some(s) = states.newest()? {
                self.newest = Some(s.payload().k);
                self.absence.back();
            } else if stopped(stop) {
                return Ok(false);
            } else if self.absence.gone(states.publishers() > 0) {
                return Err(ProcError::Runtime(format!(
                    "the plant left `{}` before the run ended (and did not come back within ipc.peer_timeout)",
                    states.name()
                )));
            }
        }
        Ok(true)
    }
}

/// Publish every period's reference of every finger, in lockstep with the plant or on
/// absolute deadlines; the deadline misses, or None when stopped first. Each finger's next
/// reference (its preview window: microseconds per finger) is computed ahead, half a period
/// after the deadline in realtime when the stages of the period are done with the machine, and
/// written into its sample then too (`Outlet::stage`), so at the deadline every finger's is
/// only stamped and sent.
fn publish_all(
    cfg: &Config,
    fingers: &mut [FingerPorts],
    next: &mut [Box<ReferenceSample>],
    stop: &AtomicBool,
) -> Result<Option<u64>, ProcError> {
    let period_ns = (cfg.period * 1e9).round() as u64;
    // Placed against the kernel's tick, which then falls while the period's chain sleeps.
    let start_ns = shared::clock::first_deadline(monotonic_ns(), period_ns);
    let mut misses = 0u64;
    let last_k = fingers.first().map_or(0, |f| f.gen.last_k());
    for k in 0..=last_k {
        if stopped(stop) {
            return Ok(None);
        }
        let scheduled = match cfg.mode {
            Mode::Lockstep => {
                for f in fingers.iter_mut() {
                    if !f.plant.wait_for(&mut f.states, k, stop)? {
                        return Ok(None);
                    }
                }
                0
            }
            Mode::Realtime => {
                let deadline = start_ns + k * period_ns;
                // Sent `ipc.lead` ahead: the controller holds its commands to the deadline.
                pace_until(
                    deadline.saturating_sub(cfg.lead_ns),
                    cfg.wake,
                    cfg.spin_margin_ns,
                );
                // Woken after the next deadline: this period was missed.
                if monotonic_ns() > deadline + period_ns {
                    misses += 1;
                }
                deadline
            }
        };
        for (f, r) in fingers.iter_mut().zip(next.iter()) {
            f.references.publish_staged(r, |r| {
                r.scheduled_ns = scheduled;
                r.deadline_misses = misses;
            })?;
        }
        if scheduled != 0 && cfg.wake != Wake::Event {
            let bound = cfg.spin_margin_ns.min(period_ns / 4);
            hand_over(fingers, k, scheduled + bound)?;
        }
        if k < last_k {
            if scheduled != 0 {
                shared::clock::sleep_until(scheduled + period_ns / 2);
            }
            for (f, r) in fingers.iter_mut().zip(next.iter_mut()) {
                f.gen.fill(k + 1, 0, 0, r);
                f.references.stage(r);
            }
        }
    }
    Ok(Some(misses))
}

/// Realtime with a polling wake-up: once the period's references are out, keep the core (in
/// yields) until every finger's next state is in, the period's chain done, or `until_ns`, and
/// only then sleep: on a machine with fewer cores than processes the controller or the plant
/// may be waiting for this core. It yields first: the period's states cannot be in yet when its
/// references have just left, and a poll of every finger's states before the first yield would
/// only delay the controller that may be waiting for this core.
fn hand_over(fingers: &mut [FingerPorts], k: u64, until_ns: u64) -> Result<(), ProcError> {
    std::thread::yield_now();
    yield_until(
        || {
            let mut done = true;
            for f in fingers.iter_mut() {
                if f.plant.newest.is_none_or(|n| n <= k) {
                    if let Some(s) = f.states.newest()? {
                        f.plant.newest = Some(s.payload().k);
                    }
                    done &= f.plant.newest.is_some_and(|n| n > k);
                }
            }
            Ok(done)
        },
        until_ns,
    )
}
