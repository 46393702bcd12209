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
