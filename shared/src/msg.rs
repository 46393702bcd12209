//! The samples exchanged between the processes (docs/architecture.md §2): `repr(C)`, fixed-size,
//! pointer-free payloads written in place into loaned iceoryx2 samples, each with a [`Stamp`]
//! user header. Processes connect only when type name, size and alignment match, so these types
//! live here alone.

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

use crate::model::MAX_JOINTS;
use crate::reference::{RefPoint, MAX_PREVIEW};

/// A sample with every field zero (what a loaned sample starts as), for building samples
/// outside shared memory: the in-process chain, tests, a recorder's blank rows.
pub fn blank<T: PlacementDefault>() -> T {
    let mut v = std::mem::MaybeUninit::<T>::uninit();
    // SAFETY: `placement_default` initialises every field of the value in place (the payload
    // types are plain data), so the value is initialised when it returns.
    unsafe {
        T::placement_default(v.as_mut_ptr());
        v.assume_init()
    }
}

/// Version of the sample layouts, part of every type name (`hand::v3::StateSample`): a
/// process built with another layout is refused by iceoryx2 (the type names differ) instead of
/// misreading. Bump it with any change of a sample type (and `docs/messages.md`).
pub const LAYOUT_VERSION: u32 = 3;

/// User header of every sample: who sent it, its sequence number and when it was published.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("hand::v3::Stamp")]
pub struct Stamp {
    /// Per-publisher sequence number, from 0.
    pub seq: u64,
    /// CLOCK_MONOTONIC nanoseconds when the sample was published.
    pub published_ns: u64,
}

/// The desired trajectory at period k, with its preview window and z(tf).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, PlacementDefault)]
#[type_name("hand::v3::ReferenceSample")]
pub struct ReferenceSample {
    /// Period index and its time t_k = k · period (s).
    pub k: u64,
    pub t: f64,
    /// Joints in use and preview points in use.
    pub joints: u32,
    pub points: u32,
    /// The absolute deadline this sample was scheduled for (CLOCK_MONOTONIC ns; realtime mode,
    /// 0 in lockstep).
    pub scheduled_ns: u64,
    /// Deadline misses of the reference generator so far (realtime mode).
    pub deadline_misses: u64,
    /// Index of the last period of the run (the run ends after it).
    pub last_k: u64,
    /// Spacing of the preview points (s).
    pub spacing: f64,
    /// Final time tf (s) and the reference there.
    pub tf: f64,
    pub z_final: RefPoint,
    /// Preview window: points at t, t + spacing, …; `preview[0]` is z(t).
    pub preview: [RefPoint; MAX_PREVIEW],
}

/// Where a state comes from (a `u32` on the wire).
// repr(C) with one u32 field: the layout of a u32 (iceoryx2's derive requires repr(C)).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, ZeroCopySend, PlacementDefault)]
#[type_name("hand::v3::Source")]
pub struct Source(pub u32);

impl Source {
    /// Integrated by plant-sim.
    pub const SIMULATED: Source = Source(0);
    /// Estimated by the servo bridge's digital twin.
    pub const ESTIMATED: Source = Source(1);
    /// Measured by the servo board.
    pub const MEASURED: Source = Source(2);

    /// `simulated`, `estimated`, `measured` (the `source` column of `state.csv`); `unknown` for
    /// a value no process sends.
    pub fn name(self) -> &'static str {
        match self {
            Source::SIMULATED => "simulated",
            Source::ESTIMATED => "estimated",
            Source::MEASURED => "measured",
            _ => "unknown",
        }
    }
}

/// The finger's state x(t_k).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, PlacementDefault)]
#[type_name("hand::v3::StateSample")]
pub struct StateSample {
    pub k: u64,
    pub t: f64,
    pub joints: u32,
    /// Where the state comes from.
    pub source: Source,
    /// Joint angles (rad) and rates (rad/s).
    pub q: [f64; MAX_JOINTS],
    pub qd: [f64; MAX_JOINTS],
    /// Sequence number of the command that produced this state (u64::MAX for the initial state).
    pub command_seq: u64,
    /// Origin stamp of the reference behind that command (0 for the initial state), so the
    /// end-to-end latency of the loop can be measured here.
    pub origin_ns: u64,
    /// Command samples the producer of this state missed so far (sequence gaps).
    pub commands_lost: u64,
    /// When the producer received that command (CLOCK_MONOTONIC ns; 0 for the initial state).
    pub command_received_ns: u64,
    /// Command samples the producer of this state rejected so far (non-finite, out of range,
    /// stale, repeated or out of order; [`crate::check`]).
    pub commands_rejected: u64,
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Bits of a command's flags (a `u32` on the wire).
// repr(C) with one u32 field: the layout of a u32 (iceoryx2's derive requires repr(C)).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, ZeroCopySend, PlacementDefault)]
#[type_name("hand::v3::CommandFlags")]
pub struct CommandFlags(pub u32);

impl CommandFlags {
    /// No flag set.
    pub const NONE: CommandFlags = CommandFlags(0);
    /// The controller step failed; `tau` holds the last good torques (or zero).
    pub const STEP_FAILED: CommandFlags = CommandFlags(1);
    /// The command was published after the next period's deadline (realtime mode).
    pub const LATE: CommandFlags = CommandFlags(2);
    /// The torques come from gains computed ahead at a predicted state
    /// (`controller.schedule = "predicted"`).
    pub const AHEAD: CommandFlags = CommandFlags(4);
    /// Gains were computed ahead but not used (the state was beyond the prediction's
    /// tolerance, or another reference came): the step solved again.
    pub const RECOMPUTED: CommandFlags = CommandFlags(8);

    /// Whether every bit of `other` is set.
    pub fn contains(self, other: CommandFlags) -> bool {
        self.0 & other.0 == other.0
    }
}

impl std::fmt::Display for CommandFlags {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::ops::BitOr for CommandFlags {
    type Output = CommandFlags;
    fn bitor(self, rhs: CommandFlags) -> CommandFlags {
        CommandFlags(self.0 | rhs.0)
    }
}

impl std::ops::BitOrAssign for CommandFlags {
    fn bitor_assign(&mut self, rhs: CommandFlags) {
        self.0 |= rhs.0;
    }
}

/// The joint torques computed for period k, with what they answer and the step's diagnostics.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, PlacementDefault)]
#[type_name("hand::v3::CommandSample")]
pub struct CommandSample {
    pub k: u64,
    pub t: f64,
    pub joints: u32,
    /// What went wrong, if anything.
    pub flags: CommandFlags,
    /// Joint torques (N m).
    pub tau: [f64; MAX_JOINTS],
    /// Sequence numbers of the reference and state samples this command answers.
    pub reference_seq: u64,
    pub state_seq: u64,
    /// Publish stamp of that reference (CLOCK_MONOTONIC ns): the origin of the chain.
    pub origin_ns: u64,
    /// When the controller received the reference (CLOCK_MONOTONIC ns).
    pub received_ns: u64,
    /// Controller diagnostics: closed-loop abscissa (1/s), Riccati residual, step time (ns).
    pub abscissa: f64,
    pub residual: f64,
    pub solve_ns: u64,
    pub cold_start: u32,
    pub newton_iterations: u32,
    /// Deadline misses of the controller so far.
    pub deadline_misses: u64,
    /// Reference and state samples the controller missed so far (sequence gaps).
    pub references_lost: u64,
    pub states_lost: u64,
    /// Reference and state samples the controller rejected so far ([`crate::check`]).
    pub references_rejected: u64,
    pub states_rejected: u64,
}

/// Most servo channels a bridge drives (a Mini Maestro 24 has 24).
pub const MAX_CHANNELS: usize = 24;

/// What the bridge's outputs were doing when it wrote a frame (docs/architecture.md §7; a `u32` on the
/// wire).
// repr(C) with one u32 field: the layout of a u32 (iceoryx2's derive requires repr(C)).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, ZeroCopySend, PlacementDefault)]
#[type_name("hand::v3::OutputState")]
pub struct OutputState(pub u32);

impl OutputState {
    /// Following the digital twin.
    pub const TRACK: OutputState = OutputState(0);
    /// Holding the last safe pulses (commands stale).
    pub const HOLD: OutputState = OutputState(1);
    /// Parked or released (silence, or the bridge stopping).
    pub const SAFE: OutputState = OutputState(2);

    /// The name written to `servo.csv`.
    pub fn name(self) -> &'static str {
        match self {
            OutputState::TRACK => "track",
            OutputState::HOLD => "hold",
            OutputState::SAFE => "safe",
            _ => "unknown",
        }
    }
}

/// One servo frame as the bridge wrote it to the board (the `servo` stream of docs/architecture.md §2).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, PlacementDefault)]
#[type_name("hand::v3::ServoSample")]
pub struct ServoSample {
    /// Frame index, from 0.
    pub frame: u64,
    /// Period of the twin's state the pulses were computed from.
    pub k: u64,
    /// Channels in use, and what the outputs were doing.
    pub channels: u32,
    pub output: OutputState,
    /// Channel numbers and pulse widths (µs; 0 releases the channel).
    pub channel: [u32; MAX_CHANNELS],
    pub pulse_us: [f64; MAX_CHANNELS],
    /// Per channel, how far the pulse the mapping asked lay past the channel's limits (µs;
    /// below `min` negative, above `max` positive, 0 within): the pulse written was clipped.
    pub excess_us: [f64; MAX_CHANNELS],
    /// CLOCK_MONOTONIC ns around the serial write (write and flush); both 0 when the frame did
    /// not reach the port (port down).
    pub write_started_ns: u64,
    pub write_done_ns: u64,
    /// Serial failures so far.
    pub serial_failures: u64,
}

impl ServoSample {
    fn used(&self) -> usize {
        (self.channels as usize).min(MAX_CHANNELS)
    }
    /// The channel numbers in use.
    pub fn used_channels(&self) -> &[u32] {
        &self.channel[..self.used()]
    }
    /// Their pulses (µs).
    pub fn used_pulses(&self) -> &[f64] {
        &self.pulse_us[..self.used()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_are_fixed() {
        assert_eq!(std::mem::size_of::<Stamp>(), 16);
        assert_eq!(std::mem::size_of::<RefPoint>(), 3 * MAX_JOINTS * 8);
        assert_eq!(
            std::mem::size_of::<ReferenceSample>(),
            8 * 7 + 8 + (MAX_PREVIEW + 1) * std::mem::size_of::<RefPoint>()
        );
        assert_eq!(std::mem::align_of::<CommandSample>(), 8);
        assert_eq!(
            std::mem::size_of::<StateSample>(),
            8 * 2 + 8 + 16 * MAX_JOINTS + 40
        );
        assert_eq!(
            std::mem::size_of::<ServoSample>(),
            8 * 2 + 8 + 20 * MAX_CHANNELS + 24
        );
    }
}
