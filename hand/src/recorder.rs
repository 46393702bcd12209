//! The recorder: passive subscribers that see every sample of every stream, and the files of a
//! process run (one CSV per stream, the joined trajectory).

use std::path::Path;
use std::time::Duration;

use crate::latency::Stage;
use crate::run_files::{Record, StreamFiles, Written};
use anyhow::Result;
use serde::Serialize;
use shared::clock::monotonic_ns;
use shared::config::Wake;
use shared::ipc::{self, Bus, Inlet, Stream, Svc, RECORD_BUFFER};
use shared::model::MAX_JOINTS;
use shared::msg::{CommandSample, ReferenceSample, ServoSample, Stamp, StateSample};

/// A reference sample as recorded (the preview window is the configured reference sampled
/// ahead and is not written out).
#[derive(Debug, Clone, Copy)]
pub struct RefRow {
    pub stamp: Stamp,
    pub received_ns: u64,
    pub k: u64,
    pub t: f64,
    pub scheduled_ns: u64,
    pub deadline_misses: u64,
    pub z: [f64; MAX_JOINTS],
    pub zd: [f64; MAX_JOINTS],
    pub zdd: [f64; MAX_JOINTS],
}

#[derive(Debug, Clone, Copy)]
pub struct StateRow {
    pub stamp: Stamp,
    pub received_ns: u64,
    pub s: StateSample,
}

#[derive(Debug, Clone, Copy)]
pub struct ServoRow {
    pub stamp: Stamp,
    pub received_ns: u64,
    pub s: ServoSample,
}

#[derive(Debug, Clone, Copy)]
pub struct CmdRow {
    pub stamp: Stamp,
    pub received_ns: u64,
    pub c: CommandSample,
}

/// Per-stream counts for the summary.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StreamStats {
    pub stream: String,
    /// Samples the publisher sent (its last sequence number + 1).
    pub sent: u64,
    /// Samples the recorder received, and sequence gaps it saw.
    pub received: u64,
    pub lost: u64,
    /// Samples the chain's consumer of this stream missed (sequence gaps).
    pub lost_by_consumer: u64,
    /// Samples the chain's consumer rejected (non-finite, out of range, stale, repeated or
    /// out of order).
    pub rejected_by_consumer: u64,
    /// Deadline misses of the producer (realtime mode).
    pub deadline_misses: u64,
}

/// Indices of the latency stages.
pub mod stage {
    pub const REF_TO_CONTROLLER: usize = 0;
    pub const CONTROLLER_STEP: usize = 1;
    pub const CONTROLLER_TOTAL: usize = 2;
    pub const COMMAND_TO_PLANT: usize = 3;
    pub const PLANT: usize = 4;
    pub const END_TO_END: usize = 5;
    pub const JITTER: usize = 6;
    pub const SERIAL_WRITE: usize = 7;
}

fn stages() -> Vec<Stage> {
    vec![
        Stage::new(
            "reference → controller",
            "reference published until the controller received it",
        ),
        Stage::new(
            "controller step",
            "the SDRE step alone (model, Riccati, Lyapunov, exponentials, g)",
        ),
        Stage::new(
            "controller total",
            "reference received until the command was published",
        ),
        Stage::new(
            "command → plant",
            "command published until the plant (or bridge) received it",
        ),
        Stage::new(
            "plant",
            "command received until the plant published the next state",
        ),
        Stage::new(
            "end to end",
            "reference published until the state answering it was published",
        ),
        Stage::new(
            "reference-gen jitter",
            "reference published after its absolute deadline (realtime)",
        ),
        Stage::new(
            "bridge serial write",
            "one servo frame written and flushed to the serial port (servo bridge)",
        ),
    ]
}

/// Commands whose publish stamps are kept for the command → plant stage (by sequence number,
/// modulo this).
const PUBLISHED_RING: usize = 4096;

/// Samples on their way to the writer thread.
const RING: usize = 8192;

/// The recorder: subscribers in `hand`'s thread that count, time and hand every sample to the
/// writer thread ([`crate::run_files`]) through a bounded ring; nothing grows with the run.
pub struct Recorder {
    _node: iceoryx2::prelude::Node<Svc>,
    refs: Inlet<ReferenceSample>,
    states: Inlet<StateSample>,
    cmds: Inlet<CommandSample>,
    /// The bridge's frames (runs with the servo bridge).
    servo: Option<Inlet<ServoSample>>,
    ring: Ring,
    writer: Option<std::thread::JoinHandle<Result<Written>>>,
    /// Publish stamps of recent commands (seq, published_ns) for the command → plant stage.
    cmd_published: Box<[(u64, u64); PUBLISHED_RING]>,
    last_ref: Option<RefRow>,
    last_state: Option<StateRow>,
    last_cmd: Option<CmdRow>,
    last_servo: Option<ServoRow>,
    /// Commands the controller flagged as failed.
    pub failed_steps: usize,
    /// Samples received on every stream.
    pub samples: u64,
    /// What the servo outputs did, frame by frame.
    pub outputs: OutputCounts,
    /// Per-stage latency histograms, filled as samples arrive.
    pub stages: Vec<Stage>,
}

/// The producer end of the ring to the writer, with the samples it had to drop.
struct Ring {
    tx: rtrb::Producer<Record>,
    /// Samples dropped because the writer stayed behind (the disk stalled).
    dropped: u64,
}

impl Ring {
    /// Hand a sample to the writer; wait up to 100 ms for room, then drop it and count it.
    fn send(&mut self, rec: Record) {
        let mut rec = rec;
        for _ in 0..100 {
            match self.tx.push(rec) {
                Ok(()) => return,
                Err(rtrb::PushError::Full(back)) => {
                    rec = back;
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        }
        self.dropped += 1;
    }
}

/// Frames of each output state, and frames that never reached the board.
#[derive(Debug, Clone, Copy, Default)]
pub struct OutputCounts {
    pub track: u64,
    pub hold: u64,
    pub safe: u64,
    pub frames: u64,
    pub not_written: u64,
}

impl OutputCounts {
    fn add(&mut self, s: &ServoSample) {
        use shared::msg::OutputState;
        match s.output {
            OutputState::TRACK => self.track += 1,
            OutputState::HOLD => self.hold += 1,
            _ => self.safe += 1,
        }
        self.frames += 1;
        self.not_written += (s.write_done_ns == 0) as u64;
    }
}

/// What the recorder leaves when the run is over.
pub struct Recorded {
    pub written: Written,
    /// Samples the writer could not keep up with (0 unless the disk stalled).
    pub dropped: u64,
}

impl Recorder {
    /// Subscribe before the process set starts, so nothing is missed, and start writing the
    /// stream files into `dir`; with `servo` (runs with the servo bridge) the bridge's frames
    /// too. The recorder of a set that wakes by `event` waits on the command stream's events;
    /// of one that spins it polls (it adds no listener its publishers would signal).
    pub fn open(bus: &Bus, dir: &Path, joints: usize, servo: bool, wake: Wake) -> Result<Self> {
        let (node, _) = ipc::named_node(&format!("{}/hand-recorder", bus.prefix))?;
        let poll = Wake::Spin;
        let refs = Inlet::open_for(&node, bus, Stream::Reference, RECORD_BUFFER, poll)?;
        let states = Inlet::open_for(&node, bus, Stream::State, RECORD_BUFFER, poll)?;
        let cmds = Inlet::open_for(&node, bus, Stream::Command, RECORD_BUFFER, wake)?;
        let servo_inlet = match servo {
            true => Some(Inlet::open_for(
                &node,
                bus,
                Stream::Servo,
                RECORD_BUFFER,
                poll,
            )?),
            false => None,
        };
        Self::assemble(node, (refs, states, cmds), servo_inlet, dir, joints)
    }

    /// Attach passively to the streams of a running set (`hand record`): open the services
    /// it created, imposing nothing; the servo stream when the set has one.
    pub fn attach(bus: &Bus, dir: &Path, joints: usize) -> Result<Self> {
        let (node, _) = ipc::named_node(&format!("{}/hand-record", bus.prefix))?;
        let refs = Inlet::open_existing(&node, bus, Stream::Reference, RECORD_BUFFER)?;
        let states = Inlet::open_existing(&node, bus, Stream::State, RECORD_BUFFER)?;
        let cmds = Inlet::open_existing(&node, bus, Stream::Command, RECORD_BUFFER)?;
        let servo = Inlet::open_existing(&node, bus, Stream::Servo, RECORD_BUFFER).ok();
        Self::assemble(node, (refs, states, cmds), servo, dir, joints)
    }

    /// Whether the set still publishes (any stream has a publisher).
    pub fn set_alive(&self) -> bool {
        self.refs.publishers() + self.states.publishers() + self.cmds.publishers() > 0
    }

    /// Whether the bridge's frames are recorded.
    pub fn has_servo(&self) -> bool {
        self.servo.is_some()
    }

    fn assemble(
        node: iceoryx2::prelude::Node<Svc>,
        streams: (
            Inlet<ReferenceSample>,
            Inlet<StateSample>,
            Inlet<CommandSample>,
        ),
        servo_inlet: Option<Inlet<ServoSample>>,
        dir: &Path,
        joints: usize,
    ) -> Result<Self> {
        let servo = servo_inlet.is_some();
        let (refs, states, cmds) = streams;
        let files = StreamFiles::create(dir, joints, servo)?;
        let (tx, rx) = rtrb::RingBuffer::new(RING);
        let writer = crate::run_files::spawn_writer(files, rx)?;
        Ok(Recorder {
            _node: node,
            refs,
            states,
            cmds,
            servo: servo_inlet,
            ring: Ring { tx, dropped: 0 },
            writer: Some(writer),
            cmd_published: Box::new([(u64::MAX, 0); PUBLISHED_RING]),
            last_ref: None,
            last_state: None,
            last_cmd: None,
            last_servo: None,
            failed_steps: 0,
            samples: 0,
            outputs: OutputCounts::default(),
            stages: stages(),
        })
    }

    /// Wait for the next command (or `timeout`), then take everything pending. Fails when the
    /// writer thread has stopped on an error.
    pub fn poll(&mut self, timeout: Duration) -> Result<()> {
        if self.writer.as_ref().is_some_and(|w| w.is_finished()) {
            return self.finish().map(|_| ());
        }
        self.cmds.wait(timeout)?;
        self.poll_refs()?;
        self.poll_cmds()?;
        self.poll_states()?;
        self.poll_servo()
    }

    fn poll_refs(&mut self) -> Result<()> {
        let (ring, last, stg, n) = (
            &mut self.ring,
            &mut self.last_ref,
            &mut self.stages,
            &mut self.samples,
        );
        self.refs.drain(|st, r| {
            let p = &r.preview[0];
            if r.scheduled_ns != 0 {
                stg[stage::JITTER].record(r.scheduled_ns, st.published_ns);
            }
            let row = RefRow {
                stamp: *st,
                received_ns: monotonic_ns(),
                k: r.k,
                t: r.t,
                scheduled_ns: r.scheduled_ns,
                deadline_misses: r.deadline_misses,
                z: p.q,
                zd: p.qd,
                zdd: p.qdd,
            };
            *last = Some(row);
            *n += 1;
            ring.send(Record::Ref(row));
        })?;
        Ok(())
    }

    fn poll_cmds(&mut self) -> Result<()> {
        let (ring, last, published, st) = (
            &mut self.ring,
            &mut self.last_cmd,
            &mut self.cmd_published,
            &mut self.stages,
        );
        let (failed, n) = (&mut self.failed_steps, &mut self.samples);
        self.cmds.drain(|stamp, c| {
            let row = CmdRow {
                stamp: *stamp,
                received_ns: monotonic_ns(),
                c: *c,
            };
            published[stamp.seq as usize % PUBLISHED_RING] = (stamp.seq, stamp.published_ns);
            st[stage::REF_TO_CONTROLLER].record(c.origin_ns, c.received_ns);
            st[stage::CONTROLLER_STEP].record_ns(c.solve_ns);
            st[stage::CONTROLLER_TOTAL].record(c.received_ns, stamp.published_ns);
            if c.flags.contains(shared::msg::CommandFlags::STEP_FAILED) {
                *failed += 1;
            }
            *last = Some(row);
            *n += 1;
            ring.send(Record::Cmd(row));
        })?;
        Ok(())
    }

    fn poll_states(&mut self) -> Result<()> {
        let (ring, last, published, st) = (
            &mut self.ring,
            &mut self.last_state,
            &self.cmd_published,
            &mut self.stages,
        );
        let n = &mut self.samples;
        self.states.drain(|stamp, s| {
            let row = StateRow {
                stamp: *stamp,
                received_ns: monotonic_ns(),
                s: *s,
            };
            if s.command_seq != u64::MAX {
                let (seq, p) = published[s.command_seq as usize % PUBLISHED_RING];
                if seq == s.command_seq {
                    st[stage::COMMAND_TO_PLANT].record(p, s.command_received_ns);
                }
                st[stage::PLANT].record(s.command_received_ns, stamp.published_ns);
                st[stage::END_TO_END].record(s.origin_ns, stamp.published_ns);
            }
            *last = Some(row);
            *n += 1;
            ring.send(Record::State(row));
        })?;
        Ok(())
    }

    fn poll_servo(&mut self) -> Result<()> {
        let Some(servo) = self.servo.as_mut() else {
            return Ok(());
        };
        let (ring, last, st, out) = (
            &mut self.ring,
            &mut self.last_servo,
            &mut self.stages,
            &mut self.outputs,
        );
        let n = &mut self.samples;
        servo.drain(|stamp, s| {
            let row = ServoRow {
                stamp: *stamp,
                received_ns: monotonic_ns(),
                s: *s,
            };
            if s.write_done_ns != 0 {
                st[stage::SERIAL_WRITE].record(s.write_started_ns, s.write_done_ns);
            }
            out.add(s);
            *last = Some(row);
            *n += 1;
            ring.send(Record::Servo(row));
        })?;
        Ok(())
    }

    /// The publish stamp of the newest sample of `stream` (CLOCK_MONOTONIC ns).
    pub fn last_published(&self, stream: Stream) -> Option<u64> {
        match stream {
            Stream::Reference => self.last_ref.map(|r| r.stamp.published_ns),
            Stream::State => self.last_state.map(|r| r.stamp.published_ns),
            Stream::Command => self.last_cmd.map(|r| r.stamp.published_ns),
            Stream::Servo => self.last_servo.map(|r| r.stamp.published_ns),
        }
    }

    /// The newest period with a command.
    pub fn last_command_k(&self) -> Option<u64> {
        self.last_cmd.map(|r| r.c.k)
    }

    /// Per-stream counts.
    pub fn stats(&self) -> Vec<StreamStats> {
        let sent = |last: Option<u64>| last.map_or(0, |s| s + 1);
        let last_cmd = self.last_cmd.map(|r| r.c);
        let last_state = self.last_state.map(|r| r.s);
        let mut v = vec![
            StreamStats {
                stream: self.refs.name().to_string(),
                sent: sent(self.last_ref.map(|r| r.stamp.seq)),
                received: self.refs.received,
                lost: self.refs.lost,
                lost_by_consumer: last_cmd.map_or(0, |c| c.references_lost),
                rejected_by_consumer: last_cmd.map_or(0, |c| c.references_rejected),
                deadline_misses: self.last_ref.map_or(0, |r| r.deadline_misses),
            },
            StreamStats {
                stream: self.states.name().to_string(),
                sent: sent(self.last_state.map(|r| r.stamp.seq)),
                received: self.states.received,
                lost: self.states.lost,
                lost_by_consumer: last_cmd.map_or(0, |c| c.states_lost),
                rejected_by_consumer: last_cmd.map_or(0, |c| c.states_rejected),
                deadline_misses: 0,
            },
            StreamStats {
                stream: self.cmds.name().to_string(),
                sent: sent(self.last_cmd.map(|r| r.stamp.seq)),
                received: self.cmds.received,
                lost: self.cmds.lost,
                lost_by_consumer: last_state.map_or(0, |s| s.commands_lost),
                rejected_by_consumer: last_state.map_or(0, |s| s.commands_rejected),
                deadline_misses: last_cmd.map_or(0, |c| c.deadline_misses),
            },
        ];
        if let Some(servo) = &self.servo {
            v.push(StreamStats {
                stream: servo.name().to_string(),
                sent: sent(self.last_servo.map(|r| r.stamp.seq)),
                received: servo.received,
                lost: servo.lost,
                lost_by_consumer: 0,
                rejected_by_consumer: 0,
                deadline_misses: 0,
            });
        }
        v
    }

    /// Stop writing: the writer drains the ring, joins the last periods, flushes the files
    /// and returns what it wrote. Later calls fail.
    pub fn finish(&mut self) -> Result<Recorded> {
        let writer = self
            .writer
            .take()
            .ok_or_else(|| anyhow::anyhow!("the recorder has already stopped"))?;
        // Dropping our end of the ring tells the writer the run is over.
        let (tx, _) = rtrb::RingBuffer::new(1);
        drop(std::mem::replace(&mut self.ring.tx, tx));
        let written = writer
            .join()
            .map_err(|_| anyhow::anyhow!("the recorder's writer thread panicked"))??;
        Ok(Recorded {
            written,
            dropped: self.ring.dropped,
        })
    }
}
