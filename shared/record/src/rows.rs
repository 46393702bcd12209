//! A sample as recorded, the bottom of the recording layer: the row of each stream and the
//! record of any stream, as the recorder, the CSV writer and the gateway's wire all take them.

use shared::ipc::Stream;
use shared::model::MAX_JOINTS;
use shared::msg::{CommandSample, ServoSample, Stamp, StateSample};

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

/// One sample on its way to disk.
// By value, not boxed: records travel through a preallocated ring and must not allocate; the
// servo frame is the largest (24 channels of pulses and excesses).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
pub enum Record {
    Ref(RefRow),
    State(StateRow),
    Cmd(CmdRow),
    Servo(ServoRow),
}

impl Record {
    /// The stream the record belongs to.
    pub fn stream(&self) -> Stream {
        match self {
            Record::Ref(_) => Stream::Reference,
            Record::State(_) => Stream::State,
            Record::Cmd(_) => Stream::Command,
            Record::Servo(_) => Stream::Servo,
        }
    }
}

/// A stream's index in per-stream arrays (reference, state, command, servo).
pub fn stream_index(s: Stream) -> usize {
    match s {
        Stream::Reference => 0,
        Stream::State => 1,
        Stream::Command => 2,
        Stream::Servo => 3,
    }
}
