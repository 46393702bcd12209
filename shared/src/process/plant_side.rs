//! The ports of the process in the plant's place (plant-sim or servo-bridge): commands in,
//! states out, started in the order that makes start-up race-free (see the module above).

use std::sync::atomic::AtomicBool;

use crate::check::{self, Limits, Rejections};
use crate::clock::{monotonic_ns, time_of};
use crate::config::Config;
use crate::ipc::{Bus, Inlet, IpcError, Outlet, Probe, Stream, Svc};
use crate::msg::{CommandSample, ReferenceSample, Source, StateSample};
use crate::plant::Plant;

use super::{wait_for_publishers, ProcError};

/// A command a state answers: its sequence number, the sample, when it was received.
pub type Answer<'a> = (u64, &'a CommandSample, u64);

pub struct PlantSide {
    pub commands: Inlet<CommandSample>,
    pub states: Outlet<StateSample>,
    _references: Probe<ReferenceSample>,
    joints: u32,
    period: f64,
    /// Realtime mode (the next state's sample is loaned right after a publish).
    realtime: bool,
    /// What the next state published is.
    pub source: Source,
    limits: Limits,
    /// Commands rejected by the checks (`shared::check`), and the last period used.
    pub rejected: Rejections,
    last_k: Option<u64>,
    /// The last state published, and the command stream's publisher when last looked at (a
    /// new one, a restarted controller, is sent the state again).
    last_state: Option<StateSample>,
    publisher: Option<iceoryx2::identifiers::UniquePublisherId>,
    /// When the publisher is looked at next (iceoryx2 allocates to list publishers, so a loop
    /// waiting for a command looks at most every [`REJOIN_EVERY_NS`], not on every poll).
    next_rejoin_ns: u64,
    /// Whether the last in-order receive took a sample.
    pending: bool,
}

/// How often a plant side waiting for a command looks for a restarted controller.
pub const REJOIN_EVERY_NS: u64 = 20_000_000;

/// A command that passed the checks: the sample, its sequence number, when it came.
#[derive(Debug, Clone, Copy)]
pub struct Command {
    pub sample: CommandSample,
    pub seq: u64,
    pub received_ns: u64,
}

impl PlantSide {
    /// Subscribe to commands (a buffer of [`IN_ORDER_BUFFER`](crate::ipc::IN_ORDER_BUFFER), taken in order with
    /// [`next_command`](Self::next_command)), publish states, and wait for the controller and
    /// reference-gen.
    pub fn open(
        node: &iceoryx2::prelude::Node<Svc>,
        bus: &Bus,
        cfg: &Config,
        source: Source,
        stop: &AtomicBool,
    ) -> Result<Self, ProcError> {
        let commands = Inlet::<CommandSample>::open_for(
            node,
            bus,
            Stream::Command,
            crate::ipc::IN_ORDER_BUFFER,
            cfg.wake,
        )?;
        let references = Probe::<ReferenceSample>::open(node, bus, Stream::Reference)?;
        let mut states = Outlet::<StateSample>::open(node, bus, Stream::State)?;
        let command_name = commands.name().to_string();
        wait_for_publishers(
            &[
                (
                    command_name.as_str(),
                    "is the controller running with the same prefix?",
                    &|| commands.publishers(),
                ),
                (
                    references.name(),
                    "is reference-gen running with the same prefix?",
                    &|| references.publishers(),
                ),
            ],
            cfg,
            stop,
        )?;
        // Connected now, not on the first period (shared memory mapped under mlockall).
        commands.connect()?;
        states.connect()?;
        let publisher = commands.publisher();
        Ok(PlantSide {
            commands,
            states,
            _references: references,
            joints: cfg.joints() as u32,
            period: cfg.period,
            realtime: cfg.mode == crate::config::Mode::Realtime,
            source,
            limits: Limits::of(&cfg.finger),
            rejected: Rejections::default(),
            last_k: None,
            last_state: None,
            publisher,
            next_rejoin_ns: 0,
            pending: false,
        })
    }

    /// Call while no command comes: when the command stream has a new publisher (a restarted
    /// controller), publish the last state once more, so that the new controller,
    /// which has none, can answer. True when it did.
    pub fn rejoin(&mut self) -> Result<bool, IpcError> {
        let t = monotonic_ns();
        if t < self.next_rejoin_ns {
            return Ok(false);
        }
        self.next_rejoin_ns = t + REJOIN_EVERY_NS;
        let now = self.commands.publisher();
        let back = now.is_some() && now != self.publisher;
        if now.is_some() {
            self.publisher = now;
        }
        if let (true, Some(mut last)) = (back, self.last_state) {
            // The same state, answering no command (no latency is measured through it).
            last.command_seq = u64::MAX;
            last.origin_ns = 0;
            last.command_received_ns = 0;
            self.states.publish(|s| *s = last)?;
            return Ok(true);
        }
        Ok(false)
    }

    /// The oldest pending command, if it passes the checks: finite torques for the finger's
    /// joints, a period after the last one used; the others are counted (the first logged).
    /// Every command in order, none skipped while the buffer holds them (`Ok(None)` also for
    /// one rejected: call again while [`pending`](Self::pending)).
    pub fn next_command(&mut self) -> Result<Option<Command>, IpcError> {
        let s = self.commands.oldest()?;
        self.pending = s.is_some();
        self.checked(s)
    }

    /// Whether the last [`next_command`](Self::next_command) took a sample (more may wait).
    pub fn pending(&self) -> bool {
        self.pending
    }

    fn checked(
        &mut self,
        s: Option<iceoryx2::sample::Sample<Svc, CommandSample, crate::msg::Stamp>>,
    ) -> Result<Option<Command>, IpcError> {
        let Some(s) = s else {
            return Ok(None);
        };
        let c = Command {
            sample: *s.payload(),
            seq: s.user_header().seq,
            received_ns: monotonic_ns(),
        };
        drop(s);
        let k = c.sample.k;
        match check::command(&c.sample, &self.limits).and_then(|_| check::fresh(k, self.last_k)) {
            Ok(()) => {
                self.last_k = Some(k);
                Ok(Some(c))
            }
            Err(f) => {
                if self.rejected.add(f) {
                    crate::notice::post(crate::notice::Notice::warn(
                        "a command sample was rejected: {} (first of its kind; the outputs hold)",
                        &[crate::notice::Arg::Fault(f)],
                    ));
                }
                Ok(None)
            }
        }
    }

    /// Commands rejected so far, with the transport's repeated and out-of-order ones.
    pub fn commands_rejected(&self) -> u64 {
        self.rejected.total() + self.commands.out_of_order
    }

    /// Publish the state of period `k` of `plant`, answering `cmd` (none for the initial state).
    pub fn publish(&mut self, plant: &Plant, k: u64, cmd: Option<Answer>) -> Result<u64, IpcError> {
        let mut s: StateSample = crate::msg::blank();
        s.k = k;
        s.t = time_of(k as usize, self.period);
        s.joints = self.joints;
        s.source = self.source;
        s.q = plant.q;
        s.qd = plant.qd;
        s.command_seq = cmd.map_or(u64::MAX, |c| c.0);
        s.origin_ns = cmd.map_or(0, |c| c.1.origin_ns);
        s.commands_lost = self.commands.lost;
        s.command_received_ns = cmd.map_or(0, |c| c.2);
        s.commands_rejected = self.commands_rejected();
        self.last_state = Some(s);
        let seq = self.states.publish(|out| *out = s)?;
        if self.realtime {
            // The controller reads this state at the next period: the next sample's loan is
            // no one's wait now (in lockstep reference-gen is reading it at once).
            self.states.loan_ahead();
        }
        Ok(seq)
    }
}
