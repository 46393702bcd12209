//! The recorder: passive subscribers that see every sample of every stream, and the files of a
//! process run (one CSV per stream, the joined trajectory).

use std::path::Path;
use std::time::Duration;

use crate::latency::Stage;
use crate::run_files::{StreamFiles, Written};
use anyhow::Result;
use record::inlets::Inlets;
use record::rows::stream_index;
use record::rows::{CmdRow, Record, RefRow, ServoRow, StateRow};
use shared::config::Wake;
use shared::ipc::{self, Bus, Inlet, Stream, Svc, RECORD_BUFFER};

mod rows;
#[cfg(test)]
mod tests;
mod timing;
mod trust;
pub use rows::*;

/// Samples on their way to the writer thread.
const RING: usize = 8192;

/// The recorder: subscribers in `hand`'s thread (or a Zenoh subscriber's rows, see
/// [`Recorder::remote`]) that count, time and hand every sample to the writer thread
/// ([`crate::run_files`]) through a bounded ring; nothing grows with the run.
pub struct Recorder {
    _node: Option<iceoryx2::prelude::Node<Svc>>,
    /// The set's streams (none for a recording from Zenoh).
    inlets: Option<Inlets>,
    /// Per-stream counts of a recording from Zenoh, by [`stream_index`].
    remote: Option<RemoteCounts>,
    /// Rows taken from the inlets, on their way through [`Recorder::take`].
    scratch: Vec<Record>,
    ring: Ring,
    writer: Option<std::thread::JoinHandle<Result<Written>>>,
    /// What the stages remember between rows.
    timing: timing::Timing,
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

/// What a recording from Zenoh counts per stream: its service name, the messages received and
/// the gaps in the gateway's count (messages lost on the way).
#[derive(Debug, Clone, Default)]
pub struct RemoteCounts {
    pub names: [String; 4],
    pub received: [u64; 4],
    pub lost: [u64; 4],
    /// Whether the set has a servo stream (a frame came).
    pub servo: bool,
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
        let inlets = Inlets {
            refs: Inlet::open_for(&node, bus, Stream::Reference, RECORD_BUFFER, poll)?,
            states: Inlet::open_for(&node, bus, Stream::State, RECORD_BUFFER, poll)?,
            cmds: Inlet::open_for(&node, bus, Stream::Command, RECORD_BUFFER, wake)?,
            servo: match servo {
                true => Some(Inlet::open_for(
                    &node,
                    bus,
                    Stream::Servo,
                    RECORD_BUFFER,
                    poll,
                )?),
                false => None,
            },
        };
        Self::assemble(Some(node), Some(inlets), dir, joints, servo, false)
    }

    /// Record what `inlets` (subscribed passively to the streams of a set, `hand record`) on
    /// `node` receive; the servo stream when they have it.
    pub fn attached(
        node: iceoryx2::prelude::Node<Svc>,
        inlets: Inlets,
        dir: &Path,
        joints: usize,
    ) -> Result<Self> {
        let servo = inlets.servo.is_some();
        Self::assemble(Some(node), Some(inlets), dir, joints, servo, false)
    }

    /// A recorder of rows that come from elsewhere (`hand record --zenoh`), fed through
    /// [`Recorder::take_remote`]; `servo.csv` is written when frames come. The rows are a
    /// decimated selection: periods with no sample at all are not counted missing.
    pub fn remote(bus: &Bus, dir: &Path, joints: usize) -> Result<Self> {
        let mut r = Self::assemble(None, None, dir, joints, true, true)?;
        let mut remote = RemoteCounts::default();
        for s in [
            Stream::Reference,
            Stream::State,
            Stream::Command,
            Stream::Servo,
        ] {
            remote.names[stream_index(s)] = bus.service_name(s);
        }
        r.remote = Some(remote);
        Ok(r)
    }

    /// Whether the set still publishes (any stream has a publisher; a remote recording
    /// learns it elsewhere and answers true).
    pub fn set_alive(&self) -> bool {
        self.inlets
            .as_ref()
            .is_none_or(|i| i.refs.publishers() + i.states.publishers() + i.cmds.publishers() > 0)
    }

    /// The set's `ipc.lead` (ns; realtime): its references leave this long before their
    /// deadlines, and the stages on the period's path count from the deadline.
    pub fn set_lead(&mut self, lead_ns: u64) {
        self.timing.lead_ns = lead_ns;
    }

    /// Whether the bridge's frames are recorded.
    pub fn has_servo(&self) -> bool {
        match (&self.inlets, &self.remote) {
            (Some(i), _) => i.servo.is_some(),
            (None, Some(r)) => r.servo,
            _ => false,
        }
    }

    fn assemble(
        node: Option<iceoryx2::prelude::Node<Svc>>,
        inlets: Option<Inlets>,
        dir: &Path,
        joints: usize,
        servo: bool,
        sparse: bool,
    ) -> Result<Self> {
        let mut files = StreamFiles::create(dir, joints, servo)?;
        files.joiner.sparse = sparse;
        let (tx, rx) = rtrb::RingBuffer::new(RING);
        let writer = crate::run_files::spawn_writer(files, rx)?;
        Ok(Recorder {
            _node: node,
            inlets,
            remote: None,
            scratch: Vec::with_capacity(RECORD_BUFFER),
            ring: Ring { tx, dropped: 0 },
            writer: Some(writer),
            timing: timing::Timing::new(),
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
        let Some(i) = self.inlets.as_mut() else {
            std::thread::sleep(timeout);
            return Ok(());
        };
        i.cmds.wait(timeout)?;
        // Streams in the order the chain publishes them, so a period's parts come together.
        let mut rows = std::mem::take(&mut self.scratch);
        i.drain(&mut rows)?;
        for row in rows.drain(..) {
            self.take(row);
        }
        self.scratch = rows;
        Ok(())
    }

    /// Take a row that came over the network: count it (and the gateway's messages that never
    /// came, from the gap in `sent_before`), then record it as one from shared memory.
    pub fn take_remote(&mut self, row: Record, sent_before: u64, next: &mut [u64; 4]) {
        let stream = row.stream();
        let i = stream_index(stream);
        if let Some(r) = self.remote.as_mut() {
            r.received[i] += 1;
            r.lost[i] += sent_before.saturating_sub(next[i]);
            r.servo |= stream == Stream::Servo;
        }
        next[i] = sent_before + 1;
        self.take(row);
    }

    /// Record one row: its latency stages, its counts, and the writer's copy.
    pub fn take(&mut self, row: Record) {
        self.samples += 1;
        match row {
            Record::Ref(r) => self.on_ref(r),
            Record::Cmd(c) => self.on_cmd(c),
            Record::State(s) => self.on_state(s),
            Record::Servo(s) => self.on_servo(s),
        }
        self.ring.send(row);
    }

    fn on_ref(&mut self, r: RefRow) {
        self.timing.on_ref(&mut self.stages, &r);
        self.last_ref = Some(r);
    }

    fn on_cmd(&mut self, row: CmdRow) {
        self.timing.on_cmd(&mut self.stages, &row);
        if row.c.flags.contains(shared::msg::CommandFlags::STEP_FAILED) {
            self.failed_steps += 1;
        }
        self.last_cmd = Some(row);
    }

    fn on_state(&mut self, row: StateRow) {
        self.timing.on_state(&mut self.stages, &row);
        self.last_state = Some(row);
    }

    fn on_servo(&mut self, row: ServoRow) {
        let s = &row.s;
        if s.write_done_ns != 0 {
            self.stages[stage::SERIAL_WRITE].record(s.write_started_ns, s.write_done_ns);
        }
        self.outputs.add(s, row.stamp.published_ns);
        self.last_servo = Some(row);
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

    /// The newest state recorded.
    pub fn last_state(&self) -> Option<&shared::msg::StateSample> {
        self.last_state.as_ref().map(|r| &r.s)
    }

    /// The newest period with a command.
    pub fn last_command_k(&self) -> Option<u64> {
        self.last_cmd.map(|r| r.c.k)
    }

    /// A stream's name, samples received and samples lost on the way to the recorder (None
    /// for a stream the recording does not have).
    fn counts(&self, stream: Stream) -> Option<(String, u64, u64)> {
        if let Some(r) = &self.remote {
            let i = stream_index(stream);
            let absent = stream == Stream::Servo && !r.servo;
            return (!absent).then(|| (r.names[i].clone(), r.received[i], r.lost[i]));
        }
        let i = self.inlets.as_ref()?;
        let c = |n: &str, received, lost| Some((n.to_string(), received, lost));
        match stream {
            Stream::Reference => c(i.refs.name(), i.refs.received, i.refs.lost),
            Stream::State => c(i.states.name(), i.states.received, i.states.lost),
            Stream::Command => c(i.cmds.name(), i.cmds.received, i.cmds.lost),
            Stream::Servo => i
                .servo
                .as_ref()
                .and_then(|s| c(s.name(), s.received, s.lost)),
        }
    }

    /// Per-stream counts.
    pub fn stats(&self) -> Vec<StreamStats> {
        let sent = |last: Option<u64>| last.map_or(0, |s| s + 1);
        let last_cmd = self.last_cmd.map(|r| r.c);
        let last_state = self.last_state.map(|r| r.s);
        let of = |stream, sent, consumer: (u64, u64), deadline_misses| {
            let (name, received, lost) = self.counts(stream)?;
            Some(StreamStats {
                stream: name,
                sent,
                received,
                lost,
                lost_by_consumer: consumer.0,
                rejected_by_consumer: consumer.1,
                deadline_misses,
            })
        };
        [
            of(
                Stream::Reference,
                sent(self.last_ref.map(|r| r.stamp.seq)),
                last_cmd.map_or((0, 0), |c| (c.references_lost, c.references_rejected)),
                self.last_ref.map_or(0, |r| r.deadline_misses),
            ),
            of(
                Stream::State,
                sent(self.last_state.map(|r| r.stamp.seq)),
                last_cmd.map_or((0, 0), |c| (c.states_lost, c.states_rejected)),
                0,
            ),
            of(
                Stream::Command,
                sent(self.last_cmd.map(|r| r.stamp.seq)),
                last_state.map_or((0, 0), |s| (s.commands_lost, s.commands_rejected)),
                last_cmd.map_or(0, |c| c.deadline_misses),
            ),
            of(
                Stream::Servo,
                sent(self.last_servo.map(|r| r.stamp.seq)),
                (0, 0),
                0,
            ),
        ]
        .into_iter()
        .flatten()
        .collect()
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
