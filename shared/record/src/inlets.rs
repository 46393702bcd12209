//! A set's streams as a tool attaching to it subscribes to them: the recorder's and the
//! gateway's inlets, drained into rows stamped on arrival.

use anyhow::Result;
use iceoryx2::prelude::Node;
use shared::clock::monotonic_ns;
use shared::ipc::{Bus, Inlet, Stream, Svc};
use shared::msg::{CommandSample, ReferenceSample, ServoSample, StateSample};

use crate::rows::{CmdRow, Record, RefRow, ServoRow, StateRow};

/// The subscriptions of a recording in shared memory (the gateway's too).
pub struct Inlets {
    pub refs: Inlet<ReferenceSample>,
    pub states: Inlet<StateSample>,
    pub cmds: Inlet<CommandSample>,
    /// The bridge's frames (runs with the servo bridge).
    pub servo: Option<Inlet<ServoSample>>,
}

/// The subscriptions of a tool started before the set, made one by one as the set's
/// services appear: the set creates them at its start and publishes only once its processes
/// have found each other, so a tool that subscribes as each appears has its first samples.
#[derive(Default)]
pub struct Attaching {
    refs: Option<Inlet<ReferenceSample>>,
    states: Option<Inlet<StateSample>>,
    cmds: Option<Inlet<CommandSample>>,
    servo: Option<Inlet<ServoSample>>,
}

/// Subscribe to `stream` into `slot` if it is empty and the service exists.
fn open_into<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
    slot: &mut Option<Inlet<T>>,
    node: &Node<Svc>,
    bus: &Bus,
    stream: Stream,
    buffer: usize,
) {
    if slot.is_none() {
        *slot = Inlet::open_existing_with_history(node, bus, stream, buffer).ok();
    }
}

impl Attaching {
    /// Subscribe to every stream whose service exists now and is not subscribed to yet, each
    /// with room for `buffer` samples.
    pub fn poll(&mut self, node: &Node<Svc>, bus: &Bus, buffer: usize) {
        open_into(&mut self.states, node, bus, Stream::State, buffer);
        open_into(&mut self.refs, node, bus, Stream::Reference, buffer);
        open_into(&mut self.cmds, node, bus, Stream::Command, buffer);
        open_into(&mut self.servo, node, bus, Stream::Servo, buffer);
    }

    /// The state stream's subscription, once made (its service's attributes say the joints).
    pub fn states(&self) -> Option<&Inlet<StateSample>> {
        self.states.as_ref()
    }

    /// The subscriptions once the reference, state and command streams have theirs, and the
    /// servo stream's when the set has one: a servo bridge opens it before its first state, so
    /// without it they are taken once a state has come (the history keeps it).
    pub fn take(&mut self) -> Option<Inlets> {
        if self.refs.is_none() || self.cmds.is_none() {
            return None;
        }
        let stated = self.states.as_ref()?.has_pending().unwrap_or(false);
        if self.servo.is_none() && !stated {
            return None;
        }
        Some(Inlets {
            refs: self.refs.take()?,
            states: self.states.take()?,
            cmds: self.cmds.take()?,
            servo: self.servo.take(),
        })
    }
}

impl Inlets {
    /// Open the services of a running set as they are, imposing nothing (the servo stream
    /// when the set has one), each with room for `buffer` samples.
    pub fn attach(node: &Node<Svc>, bus: &Bus, buffer: usize) -> Result<Self> {
        Ok(Inlets {
            refs: Inlet::open_existing(node, bus, Stream::Reference, buffer)?,
            states: Inlet::open_existing(node, bus, Stream::State, buffer)?,
            cmds: Inlet::open_existing(node, bus, Stream::Command, buffer)?,
            servo: Inlet::open_existing(node, bus, Stream::Servo, buffer).ok(),
        })
    }

    /// Every pending sample as rows, stamped now, in the order the chain publishes them.
    pub fn drain(&mut self, rows: &mut Vec<Record>) -> Result<()> {
        self.refs.drain(|st, r| {
            let p = &r.preview[0];
            rows.push(Record::Ref(RefRow {
                stamp: *st,
                received_ns: monotonic_ns(),
                k: r.k,
                t: r.t,
                scheduled_ns: r.scheduled_ns,
                deadline_misses: r.deadline_misses,
                z: p.q,
                zd: p.qd,
                zdd: p.qdd,
            }))
        })?;
        self.cmds.drain(|stamp, c| {
            rows.push(Record::Cmd(CmdRow {
                stamp: *stamp,
                received_ns: monotonic_ns(),
                c: *c,
            }))
        })?;
        self.states.drain(|stamp, s| {
            rows.push(Record::State(StateRow {
                stamp: *stamp,
                received_ns: monotonic_ns(),
                s: *s,
            }))
        })?;
        if let Some(servo) = self.servo.as_mut() {
            servo.drain(|stamp, s| {
                rows.push(Record::Servo(ServoRow {
                    stamp: *stamp,
                    received_ns: monotonic_ns(),
                    s: *s,
                }))
            })?;
        }
        Ok(())
    }
}
