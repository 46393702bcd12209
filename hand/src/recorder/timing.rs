//! The recorder's latency stages from the rows of three streams, which a poll may take in any
//! order within a period: what a row needs of another that has not come yet waits for it in a
//! small ring.
//!
//! With `ipc.lead` the period's references leave before its deadline and the controller holds
//! its commands until it (docs/architecture.md §3): the stages on the period's path (the
//! controller's total and what is not its step, end to end) count from the deadline at the
//! earliest, the time the period spends on the way to the plant, not the lead it was given.
//! Without a lead every reference leaves after its deadline, and they count as their names
//! say; in lockstep there are no deadlines.

use super::rows::stage;
use crate::latency::Stage;
use record::rows::{CmdRow, RefRow, StateRow};

/// Commands whose publish stamps are kept for the command → plant stage, and references whose
/// deadlines are kept (by sequence number or period, modulo this).
const PUBLISHED_RING: usize = 4096;
/// Rows kept until the row they need comes (a poll's worth is a handful).
const EARLY_RING: usize = 64;

/// A state whose reference had not been taken yet: the period it answers, its publication
/// and the chain's origin (the reference's publication).
#[derive(Clone, Copy)]
struct EarlyState {
    k: u64,
    published_ns: u64,
    origin_ns: u64,
}

/// A command whose reference had not been taken yet (with a lead): its period, the
/// controller's receipt of the reference, the step's end and the command's publication.
#[derive(Clone, Copy)]
struct EarlyCmd {
    k: u64,
    received_ns: u64,
    step_end_ns: u64,
    published_ns: u64,
}

const NO_STATE: EarlyState = EarlyState {
    k: u64::MAX,
    published_ns: 0,
    origin_ns: 0,
};
const NO_CMD: EarlyCmd = EarlyCmd {
    k: u64::MAX,
    received_ns: 0,
    step_end_ns: 0,
    published_ns: 0,
};

/// What the stages need to remember between rows.
pub(super) struct Timing {
    /// `ipc.lead` of the set (ns), for reference-gen's jitter; 0 where unknown (`hand record`).
    pub lead_ns: u64,
    /// A reference with a deadline came (realtime): the stages on the period's path wait for
    /// their period's deadline.
    deadlines: bool,
    /// Publish stamps of recent commands (seq, published_ns).
    cmd_published: Box<[(u64, u64); PUBLISHED_RING]>,
    /// Deadlines of recent references (k, scheduled_ns).
    ref_deadlines: Box<[(u64, u64); PUBLISHED_RING]>,
    /// States whose reference had not been taken yet.
    early_states: [EarlyState; EARLY_RING],
    /// States whose command had not been taken yet (the command's seq, its receipt at the
    /// plant): a poll takes the commands, then the states, and a period's command may be
    /// published between the two.
    early_receipts: [(u64, u64); EARLY_RING],
    /// Commands whose reference had not been taken yet (with a lead).
    early_cmds: [EarlyCmd; EARLY_RING],
}

impl Timing {
    pub(super) fn new() -> Self {
        Timing {
            lead_ns: 0,
            deadlines: false,
            cmd_published: Box::new([(u64::MAX, 0); PUBLISHED_RING]),
            ref_deadlines: Box::new([(u64::MAX, 0); PUBLISHED_RING]),
            early_states: [NO_STATE; EARLY_RING],
            early_receipts: [(u64::MAX, 0); EARLY_RING],
            early_cmds: [NO_CMD; EARLY_RING],
        }
    }

    /// The deadline of period `k`, if its reference was taken.
    fn deadline(&self, k: u64) -> Option<u64> {
        let (at, deadline) = self.ref_deadlines[k as usize % PUBLISHED_RING];
        (at == k).then_some(deadline)
    }

    pub(super) fn on_ref(&mut self, st: &mut [Stage], r: &RefRow) {
        if r.scheduled_ns == 0 {
            return;
        }
        self.deadlines = true;
        let sent_due = r.scheduled_ns.saturating_sub(self.lead_ns);
        st[stage::JITTER].record(sent_due, r.stamp.published_ns);
        self.ref_deadlines[r.k as usize % PUBLISHED_RING] = (r.k, r.scheduled_ns);
        let early = &mut self.early_states[r.k as usize % EARLY_RING];
        if early.k == r.k {
            let e = std::mem::replace(early, NO_STATE);
            st[stage::DEADLINE_TO_PLANT].record(r.scheduled_ns, e.published_ns);
            st[stage::END_TO_END].record(e.origin_ns.max(r.scheduled_ns), e.published_ns);
        }
        let early = &mut self.early_cmds[r.k as usize % EARLY_RING];
        if early.k == r.k {
            let e = std::mem::replace(early, NO_CMD);
            controller_stages(st, &e, r.scheduled_ns);
        }
    }

    pub(super) fn on_cmd(&mut self, st: &mut [Stage], row: &CmdRow) {
        let (c, stamp) = (&row.c, &row.stamp);
        self.cmd_published[stamp.seq as usize % PUBLISHED_RING] = (stamp.seq, stamp.published_ns);
        let early = &mut self.early_receipts[stamp.seq as usize % EARLY_RING];
        if early.0 == stamp.seq {
            st[stage::COMMAND_TO_PLANT].record(stamp.published_ns, early.1);
            *early = (u64::MAX, 0);
        }
        st[stage::REF_TO_CONTROLLER].record(c.origin_ns, c.received_ns);
        st[stage::CONTROLLER_STEP].record_ns(c.solve_ns);
        // No receipt stamp: nothing to subtract the step from (counted as rejected).
        let step_end_ns = if c.received_ns == 0 {
            0
        } else {
            c.received_ns.saturating_add(c.solve_ns)
        };
        let e = EarlyCmd {
            k: c.k,
            received_ns: c.received_ns,
            step_end_ns,
            published_ns: stamp.published_ns,
        };
        match self.deadline(c.k) {
            _ if !self.deadlines => controller_stages(st, &e, 0),
            Some(deadline) => controller_stages(st, &e, deadline),
            None => self.early_cmds[c.k as usize % EARLY_RING] = e,
        }
    }

    pub(super) fn on_state(&mut self, st: &mut [Stage], row: &StateRow) {
        let (s, stamp) = (&row.s, &row.stamp);
        if s.command_seq == u64::MAX {
            return;
        }
        let (seq, p) = self.cmd_published[s.command_seq as usize % PUBLISHED_RING];
        if seq == s.command_seq {
            st[stage::COMMAND_TO_PLANT].record(p, s.command_received_ns);
        } else {
            self.early_receipts[s.command_seq as usize % EARLY_RING] =
                (s.command_seq, s.command_received_ns);
        }
        st[stage::PLANT].record(s.command_received_ns, stamp.published_ns);
        // The state of period k answers the command, and the reference, of k - 1.
        let answered = match s.k.checked_sub(1) {
            Some(k) if self.deadlines => k,
            _ => {
                st[stage::END_TO_END].record(s.origin_ns, stamp.published_ns);
                return;
            }
        };
        match self.deadline(answered) {
            Some(deadline) => {
                st[stage::DEADLINE_TO_PLANT].record(deadline, stamp.published_ns);
                let from = s.origin_ns.max(deadline);
                st[stage::END_TO_END].record(from, stamp.published_ns);
            }
            None => {
                self.early_states[answered as usize % EARLY_RING] = EarlyState {
                    k: answered,
                    published_ns: stamp.published_ns,
                    origin_ns: s.origin_ns,
                }
            }
        }
    }
}

/// The controller's total and what is not its step, from the deadline at the earliest (0: no
/// deadline, from the reference's receipt and the step's end as they are).
fn controller_stages(st: &mut [Stage], e: &EarlyCmd, deadline_ns: u64) {
    let from = |t: u64| if t == 0 { 0 } else { t.max(deadline_ns) };
    st[stage::CONTROLLER_TOTAL].record(from(e.received_ns), e.published_ns);
    st[stage::CONTROLLER_BESIDES].record(from(e.step_end_ns), e.published_ns);
}
