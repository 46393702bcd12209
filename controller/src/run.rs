//! controller's loop: on every reference sample, one [`Controller`] step at the newest state,
//! published as a command with what it answers and the step's diagnostics. One process serves
//! one finger (`--finger`, or a hand of one) or every finger of the hand in one loop
//! (`supervise.controllers = "one"`: no `--finger`), stepping each finger as its reference
//! comes, then computing every finger's next gains ahead (`predicted`) once the period is
//! answered.

use std::sync::atomic::AtomicBool;

use shared::clock::monotonic_ns;
use shared::config::{Config, Mode};
use shared::ipc::{self, Received};
use shared::msg::{CommandFlags, ReferenceSample};
use shared::notice::{self, Arg, Notice};
use shared::process::wake::Waker;
use shared::process::{
    linger, setup, setup_hand, stopped, Absence, LoopGuard, ProcArgs, ProcError, ProcessKind,
};

use crate::ports::{self, note_failure, open_ports, publish, Answer, Known, Ports};
use crate::Controller;

/// One finger of the loop: its controller, its ports and what it knows.
struct Finger {
    cfg: Config,
    controller: Controller,
    ports: Ports,
    tally: Tally,
    known: Option<Known>,
    /// The last period it answered (or passed: no state yet).
    answered: Option<u64>,
    /// It answered its last period.
    done: bool,
    /// Its command of the open period waits for the period's deadline (`ipc.lead`).
    held: bool,
    /// The answered reference, the state and the torques its next period is planned from once
    /// the period is answered ([`close`]).
    pending: Option<Pending>,
}

/// What [`plan`] takes, kept from a finger's answer until its period closes: planning (the
/// window's check, the prediction, the shifted window) once every finger has answered, half a
/// period on in realtime, keeps it off the path of the fingers answered after this one and of
/// the plants answering the commands.
struct Pending {
    sample: Received<ReferenceSample>,
    x: Known,
    tau: [f64; shared::model::MAX_JOINTS],
}

/// What the loop counts besides the ports' own counters.
#[derive(Default)]
struct Tally {
    /// Commands that left after the next period's deadline (realtime).
    misses: u64,
    /// References received before the first state arrived (realtime), so not answered.
    stateless: u64,
}

/// Run the controller until the last period's command is sent (then linger) or `stop` is set:
/// of the finger `--finger` names, or of every finger of the hand without it.
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    let setups = match args.finger {
        Some(_) => vec![setup(ProcessKind::Controller, args)?],
        None => setup_hand(ProcessKind::Controller, args)?,
    };
    let Some((_, bus)) = setups.first() else {
        return Err(ProcError::Runtime("the hand has no finger".into()));
    };
    let (node, cleaned) = ipc::node(bus, ProcessKind::Controller)?;
    let mut fingers = Vec::with_capacity(setups.len());
    // Each finger's ports in turn, its command outlet last (the plant publishes the finger's
    // initial state, and reference-gen starts its periods, only once they see it).
    for (cfg, bus) in setups {
        let controller = Controller::new(&cfg);
        let ports = open_ports(&node, &bus, &cfg, cleaned, stop)?;
        fingers.push(Finger {
            cfg,
            controller,
            ports,
            tally: Tally::default(),
            known: None,
            answered: None,
            done: false,
            held: false,
            pending: None,
        });
    }
    // Declared after the services: normal priority again before they are torn down.
    let _rt = shared::rt::LeaveOnDrop;
    shared::process::sd::ready("controller");
    let guard = LoopGuard::enter();
    let finished = run_loop(&mut fingers, stop);
    // A stop between an answer and its period's close: the window is still checked (counted).
    plan_pending(&mut fingers);
    let finished = finished?;
    drop(guard);
    if !finished {
        return Ok(());
    }
    let several = fingers.len() > 1;
    for f in &fingers {
        report(f, several);
    }
    linger(stop, args.linger);
    let failures: u64 = fingers.iter().map(|f| f.controller.failures).sum();
    if failures > 0 {
        return Err(ProcError::Runtime(format!("{failures} steps failed")));
    }
    Ok(())
}

/// A finger's counts at the end of its run (named when the process serves several).
fn report(f: &Finger, several: bool) {
    let who = if several {
        format!("{}: ", f.cfg.finger_name)
    } else {
        String::new()
    };
    let (ports, controller) = (&f.ports, &f.controller);
    tracing::info!(
        "{who}done: {} commands sent, {} references received ({} lost, {}), {} states lost ({}), {} deadline misses, {} failed steps, {} references before the first state (not answered)",
        ports.commands.sent(),
        ports.references.received,
        ports.references.lost,
        ports.references_rejected.describe(ports.references.out_of_order),
        ports.states.lost,
        ports.states_rejected.describe(ports.states.out_of_order),
        f.tally.misses,
        controller.failures,
        f.tally.stateless
    );
    if controller.computes_ahead() {
        tracing::info!(
            "{who}gains computed ahead: {} steps answered from them, {} solved again (state beyond the prediction's tolerance, or another reference)",
            controller.ahead_used,
            controller.recomputed
        );
    }
}

/// The period the loop is answering: the newest reference period answered, its deadline, and
/// whether it is still open (its fingers' next gains not yet computed).
#[derive(Default)]
struct Period {
    k: Option<u64>,
    scheduled_ns: u64,
    open: bool,
}

impl Period {
    /// A finger answered period `k`: a newer period opens, and the same one again after it was
    /// closed (a finger late past the half period has gains to compute); an older one is none.
    fn note(&mut self, k: u64, scheduled_ns: u64) {
        if self.k.is_none_or(|p| k > p || (k == p && !self.open)) {
            *self = Period {
                k: Some(k),
                scheduled_ns,
                open: true,
            };
        }
    }

    /// Whether a reference of period `k` would leave this period's gains uncomputed: it is
    /// still open and `k` is newer.
    fn overtaken_by(&self, k: u64) -> bool {
        self.open && self.k.is_some_and(|p| k > p)
    }
}

/// The periodic loop; true when every finger ran to its last period, false when stopped.
fn run_loop(fingers: &mut [Finger], stop: &AtomicBool) -> Result<bool, ProcError> {
    let Some(first) = fingers.first() else {
        return Ok(true);
    };
    let period_ns = (first.cfg.period * 1e9) as u64;
    let mut waker = Waker::new(&first.cfg);
    let mut absence = Absence::new(&first.cfg);
    let mut period = Period::default();
    loop {
        if stopped(stop) {
            return Ok(false);
        }
        let mut came = false;
        for i in 0..fingers.len() {
            if fingers[i].done {
                continue;
            }
            let Some(sample) = fingers[i].ports.reference()? else {
                continue;
            };
            came = true;
            // The period before is closed before a finger answers the next one (in lockstep the
            // next references come as soon as the last finger's command is out, even to a
            // finger earlier in this sweep): its gains are computed first.
            if period.overtaken_by(sample.payload().k) {
                close(fingers, &mut period, &mut waker, period_ns)?;
            }
            // Behind commands still held: in finger order at the deadline, not ahead of them.
            let behind = fingers.iter().any(|g| g.held);
            let f = &mut fingers[i];
            let Some((k, scheduled_ns)) = answer(f, sample, &mut waker, behind, period_ns, stop)?
            else {
                return Ok(false);
            };
            period.note(k, scheduled_ns);
            // Past the deadline: what is held leaves now, before the next finger's step.
            release_if_due(fingers, &period)?;
            // All answered: closed now; half a period gone (a stall), after the sweep, so no
            // finger's gains computed ahead delay the others' answers (`Ports::reference`).
            if all_answered(fingers, &period) {
                close(fingers, &mut period, &mut waker, period_ns)?;
            }
        }
        if fingers.iter().all(|f| f.done) {
            return Ok(true);
        }
        if came {
            absence.back();
        }
        if answered(fingers, &period, period_ns) {
            close(fingers, &mut period, &mut waker, period_ns)?;
        }
        if !came {
            // A finger still to answer does not hold back the others' commands past the
            // deadline.
            release_if_due(fingers, &period)?;
            // Wait on a finger whose reference is still to come this period.
            let Some(next) = fingers
                .iter()
                .filter(|f| !f.done)
                .find(|f| !period.open || f.answered != period.k)
                .or_else(|| fingers.iter().find(|f| !f.done))
            else {
                return Ok(true);
            };
            let present = fingers.iter().any(|f| f.ports.references.publishers() > 0);
            if absence.gone(present) {
                return Err(ProcError::Runtime(format!(
                    "reference-gen left `{}` before the run ended (and did not come back within ipc.peer_timeout)",
                    next.ports.references.name()
                )));
            }
            waker.wait(&next.ports.references)?;
        }
    }
}

/// Whether the open period is answered: every finger still running answered it, or (realtime)
/// half of it is gone (a finger whose reference was lost does not hold the others' gains).
fn answered(fingers: &[Finger], period: &Period, period_ns: u64) -> bool {
    all_answered(fingers, period)
        || (period.open
            && period.scheduled_ns != 0
            && monotonic_ns() >= period.scheduled_ns + period_ns / 2)
}

/// Whether every finger still running answered the open period.
fn all_answered(fingers: &[Finger], period: &Period) -> bool {
    period.open && fingers.iter().all(|f| f.done || f.answered == period.k)
}

/// The period is answered: the next reference is due one period after this one's deadline
/// (realtime), and every finger's next period is planned and its gains computed (`predicted`;
/// nothing otherwise) half a period on in realtime, when the stages after this one (the plant
/// or bridge answering the commands) are done with the machine. On a box with fewer cores than
/// processes, planning or solving right after the commands would delay them. The next
/// commands' samples are loaned then too, when the plant is done reading this one's.
fn close(
    fingers: &mut [Finger],
    period: &mut Period,
    waker: &mut Waker,
    period_ns: u64,
) -> Result<(), ProcError> {
    release(fingers, period.scheduled_ns)?;
    period.open = false;
    if period.scheduled_ns != 0 {
        let lead = fingers.first().map_or(0, |f| f.cfg.lead_ns);
        waker.expect((period.scheduled_ns + period_ns).saturating_sub(lead));
    }
    if !fingers.iter().any(|f| f.pending.is_some()) {
        return Ok(());
    }
    if period.scheduled_ns != 0 {
        shared::clock::sleep_until(period.scheduled_ns + period_ns / 2);
    }
    plan_pending(fingers);
    for f in fingers.iter_mut() {
        f.controller.solve_ahead();
        f.ports.commands.loan_ahead();
    }
    Ok(())
}

/// Send the commands held for the period's deadline (`ipc.lead`) at it: polled to, without
/// giving up the core, at most the lead (a quarter period) from when the last was answered.
fn release(fingers: &mut [Finger], deadline_ns: u64) -> Result<(), ProcError> {
    if !fingers.iter().any(|f| f.held) {
        return Ok(());
    }
    while monotonic_ns() < deadline_ns {
        std::hint::spin_loop();
    }
    for f in fingers.iter_mut().filter(|f| f.held) {
        f.held = false;
        ports::release(&mut f.ports)?;
    }
    Ok(())
}

/// Send what is held for the open period once its deadline has passed.
fn release_if_due(fingers: &mut [Finger], period: &Period) -> Result<(), ProcError> {
    if period.open && monotonic_ns() >= period.scheduled_ns {
        release(fingers, period.scheduled_ns)?;
    }
    Ok(())
}

/// Finger `f`'s answer to `sample`: one step at its newest state (in lockstep, the state of
/// the same period, waited for), published, and what the next period is planned from kept for
/// the period's close (`predicted`); held for the deadline when answered before it or
/// `behind` held commands. The period and its deadline, or None when stopped while waiting.
fn answer(
    f: &mut Finger,
    sample: Received<ReferenceSample>,
    waker: &mut Waker,
    behind: bool,
    period_ns: u64,
    stop: &AtomicBool,
) -> Result<Option<(u64, u64)>, ProcError> {
    let received_ns = monotonic_ns();
    let rstamp = *sample.user_header();
    let r: &ReferenceSample = sample.payload();
    f.ports.refresh(&mut f.known, r.k)?;
    if f.cfg.mode == Mode::Lockstep {
        // The state of this period was published before its reference; wait if it is not
        // here yet.
        while f.known.is_none_or(|s| s.k < r.k) {
            if stopped(stop) {
                return Ok(None);
            }
            waker.wait(&f.ports.states)?;
            f.ports.refresh(&mut f.known, r.k)?;
        }
    }
    let (k, scheduled_ns) = (r.k, r.scheduled_ns);
    f.answered = Some(k);
    f.done = k >= r.last_k;
    let Some(x) = f.known else {
        f.tally.stateless += 1; // realtime: no state yet, this reference is not answered
        return Ok(Some((k, scheduled_ns)));
    };
    let mut out = f.controller.step(r, &x.q, &x.qd);
    note_failure(&mut f.ports, &f.controller, &out, r.t);
    // Realtime: the command is late when it leaves after the next period's deadline.
    if f.cfg.mode == Mode::Realtime && monotonic_ns() > scheduled_ns + period_ns {
        f.tally.misses += 1;
        out.flags |= CommandFlags::LATE;
    }
    let a = Answer {
        k,
        t: r.t,
        joints: f.cfg.joints() as u32,
        reference: rstamp,
        state_seq: x.seq,
        received_ns,
        misses: f.tally.misses,
    };
    // Answered before the deadline (the reference came `ipc.lead` ahead), or behind commands
    // that are: held until it.
    f.held = f.cfg.mode == Mode::Realtime && (behind || monotonic_ns() < scheduled_ns);
    publish(&mut f.ports, &a, &out, f.held)?;
    if !f.controller.computes_ahead() {
        return Ok(Some((k, scheduled_ns)));
    }
    // Planned when the period closes; one still pending (answered twice before a close) first.
    plan_pending(std::slice::from_mut(f));
    f.pending = Some(Pending {
        sample,
        x,
        tau: out.tau,
    });
    Ok(Some((k, scheduled_ns)))
}

/// Plan every finger's pending answer.
fn plan_pending(fingers: &mut [Finger]) {
    for f in fingers.iter_mut() {
        if let Some(p) = f.pending.take() {
            plan(f, p);
        }
    }
}

/// Set up the finger's next period from its pending answer (`predicted` only: nothing else is
/// kept pending), solved when the period is answered ([`close`]); the sample is released here.
fn plan(f: &mut Finger, p: Pending) {
    let Pending { sample, x, tau } = p;
    if let Some(fault) = f.controller.plan(sample.payload(), &x.q, &x.qd, &tau) {
        // Answered from the gains of the period before; its window is not used.
        if f.ports.references_rejected.add(fault) {
            notice::post(Notice::warn(
                "a reference sample was rejected after its command: {} (answered from the gains computed ahead, which do not read it; the next period solves in full)",
                &[Arg::Fault(fault)],
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Period;

    #[test]
    fn a_period_opens_on_a_newer_answer_and_is_overtaken_only_while_open() {
        let mut p = Period::default();
        assert!(!p.overtaken_by(0), "nothing open yet");
        p.note(7, 100);
        assert!(p.open && p.k == Some(7));
        assert!(p.overtaken_by(8), "open, and a newer reference came");
        assert!(!p.overtaken_by(7) && !p.overtaken_by(6));
        // Another finger answering the same period, or an older one, changes nothing.
        p.note(7, 100);
        p.note(6, 90);
        assert!(p.open && p.k == Some(7) && p.scheduled_ns == 100);
        // Closed: a late finger's answer of the same period opens it again (its gains are
        // still to compute); a newer reference no longer overtakes a closed period.
        p.open = false;
        assert!(!p.overtaken_by(8));
        p.note(7, 100);
        assert!(p.open && p.k == Some(7));
        p.open = false;
        p.note(8, 200);
        assert!(p.open && p.k == Some(8) && p.scheduled_ns == 200);
    }
}
