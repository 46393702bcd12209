//! controller's loop: on every reference sample, one [`Controller`] step at the newest state,
//! published as a command with what it answers and the step's diagnostics.

use shared::notice::{self, Arg, Notice};
use std::sync::atomic::AtomicBool;

use shared::check::{self, Limits, Rejections};
use shared::clock::monotonic_ns;
use shared::config::{Config, Mode};
use shared::ipc::{self, Inlet, Outlet, Received, Stream};
use shared::model::MAX_JOINTS;
use shared::msg::{CommandFlags, CommandSample, ReferenceSample, Stamp, StateSample};
use shared::process::wake::Waker;
use shared::process::{
    linger, setup, stopped, wait_for_publishers, Absence, LoopGuard, ProcArgs, ProcError,
    ProcessKind,
};

use crate::{Controller, Stepped};

/// The newest state the controller knows.
#[derive(Clone, Copy)]
struct Known {
    k: u64,
    seq: u64,
    q: [f64; MAX_JOINTS],
    qd: [f64; MAX_JOINTS],
}

/// The controller's ports, with the checks of what comes in (`shared::check`).
struct Ports {
    references: Inlet<ReferenceSample>,
    states: Inlet<StateSample>,
    commands: Outlet<CommandSample>,
    limits: Limits,
    references_rejected: Rejections,
    states_rejected: Rejections,
    last_reference_k: Option<u64>,
}

impl Ports {
    /// The newest reference, if one came that passes the checks (the others are counted).
    fn reference(&mut self) -> Result<Option<Received<ReferenceSample>>, ProcError> {
        let Some(s) = self.references.newest()? else {
            return Ok(None);
        };
        let r = s.payload();
        // What the reference holds is checked by the step (a bad one is answered with the
        // held torques, flagged); a stale one is not answered.
        match check::fresh(r.k, self.last_reference_k) {
            Ok(()) => {
                self.last_reference_k = Some(r.k);
                Ok(Some(s))
            }
            Err(f) => {
                if self.references_rejected.add(f) {
                    notice::post(Notice::warn(
                        "a reference sample was rejected: {} (first of its kind; it is not answered)",
                        &[Arg::Fault(f)],
                    ));
                }
                Ok(None)
            }
        }
    }

    /// Take the newest state into `known` if it passes the checks (the others are counted).
    fn refresh(&mut self, known: &mut Option<Known>) -> Result<(), ProcError> {
        let Some(s) = self.states.newest()? else {
            return Ok(());
        };
        let p = s.payload();
        match check::state(p, &self.limits).and_then(|_| check::fresh(p.k, known.map(|x| x.k))) {
            Ok(()) => {
                *known = Some(Known {
                    k: p.k,
                    seq: s.user_header().seq,
                    q: p.q,
                    qd: p.qd,
                });
            }
            Err(f) => {
                if self.states_rejected.add(f) {
                    notice::post(Notice::warn(
                        "a state sample was rejected: {} (first of its kind; the last good state stays in use)",
                        &[Arg::Fault(f)],
                    ));
                }
            }
        }
        Ok(())
    }

    /// Rejected references and states so far, with the transport's out-of-order ones.
    fn rejected(&self) -> (u64, u64) {
        (
            self.references_rejected.total() + self.references.out_of_order,
            self.states_rejected.total() + self.states.out_of_order,
        )
    }
}

/// Run the controller until the last period's command is sent (then linger) or `stop` is set.
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    let (cfg, bus) = setup(ProcessKind::Controller, args)?;
    let (node, cleaned) = ipc::node(&bus, ProcessKind::Controller)?;
    let mut ports = Ports {
        references: Inlet::open_for(&node, &bus, Stream::Reference, 1, cfg.wake)?,
        states: Inlet::open_for(&node, &bus, Stream::State, 1, cfg.wake)?,
        commands: Outlet::open(&node, &bus, Stream::Command)?,
        limits: Limits::of(&cfg.finger),
        references_rejected: Rejections::default(),
        states_rejected: Rejections::default(),
        last_reference_k: None,
    };
    tracing::info!(
        "{} finger, variant {}, {} mode, services {}/{}/…; reclaimed {cleaned} dead node(s)",
        cfg.finger_name,
        cfg.variant.name(),
        cfg.mode.name(),
        bus.prefix,
        bus.finger
    );
    let (refs, states) = (&ports.references, &ports.states);
    wait_for_publishers(
        &[
            (
                refs.name(),
                "is reference-gen running with the same prefix?",
                &|| refs.publishers(),
            ),
            (
                states.name(),
                "is plant-sim (or servo-bridge) running with the same prefix?",
                &|| states.publishers(),
            ),
        ],
        &cfg,
        stop,
    )?;
    let mut controller = Controller::new(&cfg);
    let mut tally = Tally::default();
    // Declared after the services: normal priority again before they are torn down.
    let _rt = shared::rt::LeaveOnDrop;
    shared::process::sd::ready("controller");
    let guard = LoopGuard::enter();
    let finished = run_loop(&cfg, &mut controller, &mut ports, &mut tally, stop)?;
    drop(guard);
    if !finished {
        return Ok(());
    }
    tracing::info!(
        "done: {} commands sent, {} references received ({} lost, {}), {} states lost ({}), {} deadline misses, {} failed steps, {} references before the first state (not answered)",
        ports.commands.sent(),
        ports.references.received,
        ports.references.lost,
        ports.references_rejected.describe(ports.references.out_of_order),
        ports.states.lost,
        ports.states_rejected.describe(ports.states.out_of_order),
        tally.misses,
        controller.failures,
        tally.stateless
    );
    if controller.computes_ahead() {
        tracing::info!(
            "gains computed ahead: {} steps answered from them, {} solved again (state beyond the prediction's tolerance, or another reference)",
            controller.ahead_used,
            controller.recomputed
        );
    }
    linger(stop, args.linger);
    if controller.failures > 0 {
        return Err(ProcError::Runtime(format!(
            "{} steps failed",
            controller.failures
        )));
    }
    Ok(())
}

/// What the loop counts besides the ports' own counters.
#[derive(Default)]
struct Tally {
    /// Commands that left after the next period's deadline (realtime).
    misses: u64,
    /// References received before the first state arrived (realtime), so not answered.
    stateless: u64,
}

/// The periodic loop; true when it ran to the last period, false when stopped.
fn run_loop(
    cfg: &Config,
    controller: &mut Controller,
    ports: &mut Ports,
    tally: &mut Tally,
    stop: &AtomicBool,
) -> Result<bool, ProcError> {
    let period_ns = (cfg.period * 1e9) as u64;
    let mut known: Option<Known> = None;
    let mut waker = Waker::new(cfg);
    let mut absence = Absence::new(cfg);
    loop {
        if stopped(stop) {
            return Ok(false);
        }
        waker.wait(&ports.references)?;
        let Some(sample) = ports.reference()? else {
            if stopped(stop) {
                return Ok(false);
            }
            if absence.gone(ports.references.publishers() > 0) {
                return Err(ProcError::Runtime(format!(
                    "reference-gen left `{}` before the run ended (and did not come back within ipc.peer_timeout)",
                    ports.references.name()
                )));
            }
            continue;
        };
        absence.back();
        let received_ns = monotonic_ns();
        let rstamp = *sample.user_header();
        let r: &ReferenceSample = sample.payload();
        ports.refresh(&mut known)?;
        if cfg.mode == Mode::Lockstep {
            // The state of this period was published before its reference; wait if it is not
            // here yet.
            while known.is_none_or(|s| s.k < r.k) {
                if stopped(stop) {
                    return Ok(false);
                }
                waker.wait(&ports.states)?;
                ports.refresh(&mut known)?;
            }
        }
        let Some(x) = known else {
            tally.stateless += 1; // realtime: no state yet, skip this reference
            continue;
        };
        let mut out = controller.step(r, &x.q, &x.qd);
        note_failure(ports, controller, &out, r.t);
        // Realtime: the command is late when it leaves after the next period's deadline.
        if cfg.mode == Mode::Realtime && monotonic_ns() > r.scheduled_ns + period_ns {
            tally.misses += 1;
            out.flags |= CommandFlags::LATE;
        }
        if r.scheduled_ns != 0 {
            // Realtime: the next reference is due one period after this one's deadline.
            waker.expect(r.scheduled_ns + period_ns);
        }
        let (k, last_k) = (r.k, r.last_k);
        let answer = Answer {
            k,
            t: r.t,
            joints: cfg.joints() as u32,
            reference: rstamp,
            state_seq: x.seq,
            received_ns,
            misses: tally.misses,
        };
        publish(ports, &answer, &out)?;
        ahead(controller, sample, &x, &out.tau, period_ns);
        if k >= last_k {
            return Ok(true);
        }
    }
}

/// The next period's gains while waiting for it (`predicted`; nothing otherwise): set up now,
/// solved half a period on in realtime, when the stages after this one (the plant or bridge
/// answering the command) are done with the machine. On a box with fewer cores than processes
/// a solve right after the command would delay them. The sample is released before the wait.
fn ahead(
    controller: &mut Controller,
    sample: Received<ReferenceSample>,
    x: &Known,
    tau: &[f64],
    period_ns: u64,
) {
    if !controller.computes_ahead() {
        return;
    }
    let r = sample.payload();
    controller.plan(r, &x.q, &x.qd, tau);
    let scheduled_ns = r.scheduled_ns;
    drop(sample);
    if scheduled_ns != 0 {
        shared::clock::sleep_until(scheduled_ns + period_ns / 2);
    }
    controller.solve_ahead();
}

/// Count a failed step's rejected reference, and say why the first step failed.
fn note_failure(ports: &mut Ports, controller: &Controller, out: &Stepped, t: f64) {
    if let Some(e) = &out.error {
        if let crate::StepError::Input {
            what: "reference",
            fault,
        } = e
        {
            ports.references_rejected.add(*fault);
        }
        if controller.failures == 1 {
            notice::post(match e {
                crate::StepError::Input { what, fault } => Notice::warn(
                    "step failed at t = {} s: the {} has {} (holding the last torques)",
                    &[Arg::Num(t), Arg::Str(what), Arg::Fault(*fault)],
                ),
                crate::StepError::Sdre(s) => Notice::warn(
                    "step failed at t = {} s: {} (holding the last torques)",
                    &[Arg::Num(t), Arg::Sdre(*s)],
                ),
            });
        }
    }
}

/// What a command answers.
struct Answer {
    k: u64,
    t: f64,
    joints: u32,
    reference: Stamp,
    state_seq: u64,
    received_ns: u64,
    misses: u64,
}

fn publish(ports: &mut Ports, a: &Answer, out: &Stepped) -> Result<(), ProcError> {
    let (rlost, slost) = (ports.references.lost, ports.states.lost);
    let (rrej, srej) = ports.rejected();
    let diag = &out.diagnostics;
    ports.commands.publish(|c| {
        c.k = a.k;
        c.t = a.t;
        c.joints = a.joints;
        c.flags = out.flags;
        c.tau = out.tau;
        c.reference_seq = a.reference.seq;
        c.state_seq = a.state_seq;
        c.origin_ns = a.reference.published_ns;
        c.received_ns = a.received_ns;
        c.abscissa = diag.abscissa;
        c.residual = diag.residual;
        c.solve_ns = diag.solve_ns;
        c.cold_start = diag.cold_start as u32;
        c.newton_iterations = diag.newton_iterations;
        c.deadline_misses = a.misses;
        c.references_lost = rlost;
        c.states_lost = slost;
        c.references_rejected = rrej;
        c.states_rejected = srej;
    })?;
    Ok(())
}
