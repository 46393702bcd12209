//! The controller's ports (a finger's reference and state inlets, its command outlet) with the
//! checks of what comes in (`shared::check`), and the command a step publishes.

use std::sync::atomic::AtomicBool;

use shared::check::{self, Limits, Rejections};
use shared::config::Config;
use shared::ipc::{self, Inlet, Outlet, Received, Stream};
use shared::model::MAX_JOINTS;
use shared::msg::{CommandSample, ReferenceSample, Stamp, StateSample};
use shared::notice::{self, Arg, Notice};
use shared::process::{wait_for_publishers, ProcError};

use crate::{Controller, Stepped};

/// The newest state the controller knows.
#[derive(Clone, Copy)]
pub(crate) struct Known {
    pub(crate) k: u64,
    pub(crate) seq: u64,
    pub(crate) q: [f64; MAX_JOINTS],
    pub(crate) qd: [f64; MAX_JOINTS],
}

/// Whether reference `r` (realtime) is too late to answer while a newer one waits: its period
/// ended more than a period ago. A lockstep reference (no deadline) never is.
pub fn overdue(r: &ReferenceSample, period_ns: u64) -> bool {
    r.scheduled_ns != 0 && shared::clock::monotonic_ns() > r.scheduled_ns + 2 * period_ns
}

/// The controller's ports, with the checks of what comes in (`shared::check`).
pub(crate) struct Ports {
    pub(crate) references: Inlet<ReferenceSample>,
    pub(crate) states: Inlet<StateSample>,
    pub(crate) commands: Outlet<CommandSample>,
    pub(crate) limits: Limits,
    pub(crate) references_rejected: Rejections,
    pub(crate) states_rejected: Rejections,
    pub(crate) last_reference_k: Option<u64>,
    /// The period (ns): how late a reference may be answered while a newer one waits.
    pub(crate) period_ns: u64,
}

impl Ports {
    /// The next reference in order, if one came that passes the checks (the others are
    /// counted). Every reference is answered while the controller keeps up; one whose period
    /// ended more than a period ago is passed over (counted lost) when a newer one is pending,
    /// so a controller that fell behind answers at most two periods late.
    pub(crate) fn reference(&mut self) -> Result<Option<Received<ReferenceSample>>, ProcError> {
        let period_ns = self.period_ns;
        let Some(s) = self.references.oldest_fresh(|r| overdue(r, period_ns))? else {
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

    /// Take the states that came, in order, into `known` (each that passes the checks; the
    /// others are counted) up to the first of period `k` or later. In the set's rhythm that
    /// one is the only one pending (one receive); after a burst (a plant catching up) the
    /// older ones are read on the way, none lost, the newest kept.
    pub(crate) fn refresh(&mut self, known: &mut Option<Known>, k: u64) -> Result<(), ProcError> {
        while let Some(s) = self.states.oldest()? {
            let reached = s.payload().k >= k;
            self.take(&s, known);
            if reached {
                break;
            }
        }
        Ok(())
    }

    /// Take state `s` into `known` if it passes the checks (or count it).
    fn take(&mut self, s: &Received<StateSample>, known: &mut Option<Known>) {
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
    }

    /// Rejected references and states so far, with the transport's out-of-order ones.
    pub(crate) fn rejected(&self) -> (u64, u64) {
        (
            self.references_rejected.total() + self.references.out_of_order,
            self.states_rejected.total() + self.states.out_of_order,
        )
    }
}

/// What a command answers.
pub(crate) struct Answer {
    pub(crate) k: u64,
    pub(crate) t: f64,
    pub(crate) joints: u32,
    pub(crate) reference: Stamp,
    pub(crate) state_seq: u64,
    pub(crate) received_ns: u64,
    pub(crate) misses: u64,
}

/// Publish the command `out` answering `a`, or with `hold` write it and keep it for
/// [`release`]: a command answered before its period's deadline leaves at the deadline.
pub(crate) fn publish(
    ports: &mut Ports,
    a: &Answer,
    out: &Stepped,
    hold: bool,
) -> Result<(), ProcError> {
    let (rlost, slost) = (ports.references.lost, ports.states.lost);
    let (rrej, srej) = ports.rejected();
    let diag = &out.diagnostics;
    let fill = |c: &mut shared::msg::CommandSample| {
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
    };
    if hold {
        ports.commands.write_staged(fill)?;
    } else {
        ports.commands.publish(fill)?;
    }
    Ok(())
}

/// Send the command [`publish`] held, if one waits.
pub(crate) fn release(ports: &mut Ports) -> Result<(), ProcError> {
    ports.commands.send_staged()?;
    Ok(())
}

/// The controller's ports, connected: the inlets once their publishers are there, then the
/// command outlet.
pub(crate) fn open_ports(
    node: &ipc::SvcNode,
    bus: &ipc::Bus,
    cfg: &Config,
    cleaned: u64,
    stop: &AtomicBool,
) -> Result<Ports, ProcError> {
    let references = Inlet::open_for(node, bus, Stream::Reference, ipc::IN_ORDER_BUFFER, cfg.wake)?;
    let states = Inlet::open_for(node, bus, Stream::State, ipc::IN_ORDER_BUFFER, cfg.wake)?;
    tracing::info!(
        "{} finger, variant {}, {} mode, services {}/{}/…; reclaimed {cleaned} dead node(s)",
        cfg.finger_name,
        cfg.variant.name(),
        cfg.mode.name(),
        bus.prefix,
        bus.finger
    );
    let (refs, sts) = (&references, &states);
    wait_for_publishers(
        &[
            (
                refs.name(),
                "is reference-gen running with the same prefix?",
                &|| refs.publishers(),
            ),
            (
                sts.name(),
                "is plant-sim (or servo-bridge) running with the same prefix?",
                &|| sts.publishers(),
            ),
        ],
        cfg,
        stop,
    )?;
    references.connect()?;
    states.connect()?;
    // The command publisher comes last, just before the loop (the controller is built
    // already): the plant publishes its initial state, and reference-gen starts its periods,
    // only once they see it, so the first reference finds this process in its loop.
    let mut ports = Ports {
        references,
        states,
        commands: Outlet::open(node, bus, Stream::Command)?,
        limits: Limits::of(&cfg.finger),
        references_rejected: Rejections::default(),
        states_rejected: Rejections::default(),
        last_reference_k: None,
        period_ns: (cfg.period * 1e9).round() as u64,
    };
    ports.commands.connect()?;
    Ok(ports)
}

/// Count a failed step's rejected reference, and say why the first step failed.
pub(crate) fn note_failure(ports: &mut Ports, controller: &Controller, out: &Stepped, t: f64) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_late_reference_is_overdue_two_periods_after_its_deadline() {
        let period_ns = 1_000_000;
        let now = shared::clock::monotonic_ns();
        let at = |scheduled_ns| ReferenceSample {
            scheduled_ns,
            ..shared::msg::blank()
        };
        assert!(!overdue(&at(now), period_ns));
        assert!(!overdue(&at(now - period_ns), period_ns));
        assert!(overdue(&at(now - 3 * period_ns), period_ns));
        // Lockstep has no deadline: never overdue.
        assert!(!overdue(&at(0), period_ns));
    }
}
