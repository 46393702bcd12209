//! The `[servo]` section's channel table (docs/architecture.md §6): which board channel follows which
//! joints, and its calibration; the board, port, frame rate and fail-safe timings. The mapping
//! from angles to pulses is the servo bridge's.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

pub use super::channels::{ChannelMap, Feedback, MappingError};
use super::problems::Problems;
use crate::msg::MAX_CHANNELS;

/// Which protocol the servo board speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum BoardKind {
    Maestro,
    Ssc32,
}

impl BoardKind {
    /// The board's highest servo channel.
    pub fn highest_channel(self) -> u8 {
        match self {
            BoardKind::Maestro => 23,
            BoardKind::Ssc32 => 31,
        }
    }
}

impl std::str::FromStr for BoardKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "maestro" => Ok(BoardKind::Maestro),
            "ssc32" => Ok(BoardKind::Ssc32),
            _ => Err(format!("unknown board `{s}`; expected maestro or ssc32")),
        }
    }
}

/// Largest 14-bit value of the Maestro's data bytes (speed, targets in quarter-µs).
pub const MAESTRO_MAX: u16 = 0x3FFF;

/// Highest Maestro input channel that reads an analog voltage.
pub const MAESTRO_ANALOG_INPUTS: u8 = 11;

/// What the bridge does after a long silence of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Silence {
    /// Stop driving the servos (Maestro target 0, SSC-32 pulse 0).
    Release,
    /// Drive every channel to its neutral pulse.
    Park,
}

/// The servo bridge: board, port and channel table (docs/architecture.md §6–7).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ServoToml {
    /// `maestro` or `ssc32`.
    pub board: BoardKind,
    /// Serial port (`--port` overrides).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub port: Option<String>,
    /// Baud rate: one the board speaks (Maestro 300 to 200000, SSC-32 2400, 9600, 38400 or
    /// 115200).
    pub baud: u32,
    /// Servo frames per second written to the board, 1 to 333 and at most the control rate.
    pub frame_rate: f64,
    /// Control periods without a new command before the bridge holds the last safe pulses,
    /// 1 to 100000.
    pub timeout_periods: u32,
    /// Seconds without a command before the bridge releases or parks, up to 3600.
    pub silence: f64,
    /// `release` or `park`.
    pub on_silence: Silence,
    /// Fastest a joint may move between two feedback measurements (rad/s), up to 1000: a
    /// measurement implying more is rejected.
    pub max_joint_rate: f64,
    /// Maestro: send runs of consecutive channels as one Set Multiple Targets (the Mini
    /// Maestro 12, 18 and 24 know it; the Micro Maestro 6 does not), else a Set Target each.
    pub multiple_targets: bool,
    /// Seconds without a frame from the bridge before `hand` takes it for hung: it kills the
    /// bridge, writes the safe frame itself and fails the run; at least two frame periods, up
    /// to 10.
    pub watchdog: f64,
    /// Run even when the reference drives a channel past its pulse limits (the bridge clips;
    /// a warning names the channels), instead of refusing the configuration.
    pub allow_clipping: bool,
    /// Largest share of a run (0 to 1) whose servo outputs may be other than tracking (held,
    /// released, parked, not written, or no frame at all) before the run fails.
    pub max_untracked: f64,
    /// The channel table (default: one Futaba S3114 per joint on channels 0, 1, …).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub channels: Option<Vec<ChannelMap>>,
}

impl Default for ServoToml {
    fn default() -> Self {
        ServoToml {
            board: BoardKind::Maestro,
            port: None,
            baud: 115_200,
            frame_rate: 50.0,
            timeout_periods: 5,
            silence: 1.0,
            on_silence: Silence::Release,
            max_joint_rate: 30.0,
            multiple_targets: false,
            watchdog: 0.1,
            allow_clipping: false,
            max_untracked: 0.1,
            channels: None,
        }
    }
}

/// The validated servo settings.
#[derive(Debug, Clone)]
pub struct ServoSettings {
    pub board: BoardKind,
    pub port: Option<String>,
    pub baud: u32,
    pub frame_rate: f64,
    pub timeout_periods: u32,
    pub silence: f64,
    pub on_silence: Silence,
    /// Fastest plausible joint rate between feedback measurements (rad/s).
    pub max_joint_rate: f64,
    /// Maestro Set Multiple Targets for consecutive channels.
    pub multiple_targets: bool,
    /// Seconds without a bridge frame before `hand` takes the bridge for hung.
    pub watchdog: f64,
    /// Run clipped (a warning) rather than refuse a reference the channels cannot reach.
    pub allow_clipping: bool,
    /// Largest share of a run whose outputs may be other than tracking.
    pub max_untracked: f64,
    pub channels: Vec<ChannelMap>,
    /// Measured positions, when channels have `feedback`.
    pub feedback: Option<FeedbackSolve>,
}

/// How the joint angles follow from the feedback channels' angles θ (least squares over the
/// feedback channels' weights W): q = (WᵀW)⁻¹Wᵀ (θ − offset).
#[derive(Debug, Clone, PartialEq)]
pub struct FeedbackSolve {
    /// Indices into the channel table of the channels with feedback, in order.
    pub channels: Vec<usize>,
    /// Their Maestro input channels, in the same order (what the bridge reads).
    pub inputs: Vec<u8>,
    /// One row per joint, one column per feedback channel.
    pub pinv: Vec<Vec<f64>>,
}

/// The least-squares map from the feedback channels' angles to the joint angles; `Err` with
/// the rank when the channels do not determine every joint.
fn feedback_solve(channels: &[ChannelMap], joints: usize) -> Result<Option<FeedbackSolve>, String> {
    let idx: Vec<usize> = (0..channels.len())
        .filter(|&i| channels[i].feedback.is_some())
        .collect();
    if idx.is_empty() {
        return Ok(None);
    }
    let w = nalgebra::DMatrix::from_fn(idx.len(), joints, |r, c| channels[idx[r]].weights[c]);
    let sv = w.singular_values();
    let largest = sv.max();
    let rank = sv
        .iter()
        .filter(|s| **s > 1e-9 * largest.max(1e-300))
        .count();
    if rank < joints {
        return Err(format!(
            "the weights of the channels with feedback determine {rank} of the {joints} joints: every joint needs a channel with feedback that moves it"
        ));
    }
    let gram = w.transpose() * &w;
    let inv = gram
        .try_inverse()
        .ok_or_else(|| "the feedback channels' weights are singular".to_string())?;
    let pinv = inv * w.transpose();
    let inputs = idx
        .iter()
        .filter_map(|&i| channels[i].feedback.as_ref().map(|f| f.input))
        .collect();
    Ok(Some(FeedbackSolve {
        channels: idx,
        inputs,
        pinv: (0..joints)
            .map(|j| pinv.row(j).iter().copied().collect())
            .collect(),
    }))
}

/// Baud rates a serial port can be set to (termios), within what the Maestro speaks.
const STANDARD_BAUDS: [u32; 13] = [
    300, 600, 1200, 2400, 4800, 9600, 14400, 19200, 38400, 57600, 115_200, 128_000, 200_000,
];

impl BoardKind {
    /// Whether the board speaks `baud`.
    pub fn speaks(self, baud: u32) -> bool {
        match self {
            BoardKind::Maestro => STANDARD_BAUDS.contains(&baud),
            BoardKind::Ssc32 => [2400, 9600, 38400, 115_200].contains(&baud),
        }
    }

    /// Bytes one frame of `channels` channels takes on the wire (the longest form).
    pub fn frame_bytes(self, channels: usize) -> usize {
        match self {
            BoardKind::Maestro => 4 * channels,
            // "#31P2500" per channel, "T1000\r".
            BoardKind::Ssc32 => 8 * channels + 6,
        }
    }
}

impl ServoToml {
    /// The channel table as written, or one Futaba S3114 per joint.
    /// The channel table: as given, or one Futaba S3114 per joint on consecutive channels,
    /// finger after finger.
    fn table(&self, fingers: &[(&str, usize)]) -> Vec<ChannelMap> {
        match &self.channels {
            Some(c) => c.clone(),
            None => {
                let mut next = 0u8;
                let mut table = Vec::new();
                for (name, n) in fingers {
                    for j in 0..*n {
                        let mut c = ChannelMap::futaba_s3114(next, j, *n);
                        c.finger = Some(name.to_string());
                        table.push(c);
                        next = next.saturating_add(1);
                    }
                }
                table
            }
        }
    }

    /// The finger (index into `fingers`) each channel serves, or a problem.
    fn owners(
        channels: &[ChannelMap],
        fingers: &[(&str, usize)],
        p: &mut Problems,
    ) -> Vec<Option<usize>> {
        let names: Vec<&str> = fingers.iter().map(|f| f.0).collect();
        channels
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let key = format!("servo.channels[{}].finger", i + 1);
                match &c.finger {
                    None if fingers.len() == 1 => Some(0),
                    None => {
                        p.add(
                            key,
                            format!(
                                "name the finger this channel serves (one of {})",
                                names.join(", ")
                            ),
                        );
                        None
                    }
                    Some(f) => {
                        let at = names.iter().position(|n| n == f);
                        if at.is_none() {
                            p.add(
                                key,
                                format!(
                                    "the hand has no finger `{f}` (it has {})",
                                    names.join(", ")
                                ),
                            );
                        }
                        at
                    }
                }
            })
            .collect()
    }

    /// Check the section for a hand of `fingers` (name, joints): each finger's settings, with
    /// only its own channels (channel numbers are unique over the hand).
    pub fn validate(
        &self,
        fingers: &[(&str, usize)],
        period: Option<f64>,
        p: &mut Problems,
    ) -> Option<Vec<ServoSettings>> {
        let before = p.count();
        let mut channels = self.table(fingers);
        let owners = Self::owners(&channels, fingers, p);
        for (c, o) in channels.iter_mut().zip(&owners) {
            if let Some(f) = o {
                c.finger = Some(fingers[*f].0.to_string());
            }
        }
        let joints: Vec<usize> = owners
            .iter()
            .map(|o| o.map_or(0, |f| fingers[f].1))
            .collect();
        self.check_channels(&channels, &joints, p);
        self.check_wire(channels.len(), period, p);
        self.check_timing(p);
        if p.count() != before {
            return None;
        }
        let mut settings = Vec::new();
        for (f, (name, n)) in fingers.iter().enumerate() {
            let own: Vec<ChannelMap> = (0..channels.len())
                .filter(|&i| owners[i] == Some(f))
                .map(|i| channels[i].clone())
                .collect();
            // The least-squares map only from channels that passed their own checks.
            let feedback = match feedback_solve(&own, *n) {
                Ok(fb) => fb,
                Err(m) => {
                    p.add("servo.channels", format!("finger `{name}`: {m}"));
                    None
                }
            };
            settings.push(ServoSettings {
                board: self.board,
                port: self.port.clone(),
                baud: self.baud,
                frame_rate: self.frame_rate,
                timeout_periods: self.timeout_periods,
                silence: self.silence,
                on_silence: self.on_silence,
                max_joint_rate: self.max_joint_rate,
                multiple_targets: self.multiple_targets,
                watchdog: self.watchdog,
                allow_clipping: self.allow_clipping,
                max_untracked: self.max_untracked,
                channels: own,
                feedback,
            });
        }
        (p.count() == before).then_some(settings)
    }

    fn check_timing(&self, p: &mut Problems) {
        if self.multiple_targets && self.board != BoardKind::Maestro {
            p.add(
                "servo.multiple_targets",
                "Set Multiple Targets is a Maestro command; the SSC-32 moves its channels as one group already",
            );
        }
        if !(1..=100_000).contains(&self.timeout_periods) {
            p.add(
                "servo.timeout_periods",
                format!("must be 1 to 100000 periods, got {}", self.timeout_periods),
            );
        }
        p.positive("servo.silence", self.silence, 3600.0, " s");
        if self.frame_rate > 0.0 {
            p.range(
                "servo.watchdog",
                self.watchdog,
                2.0 / self.frame_rate,
                10.0,
                " s (at least two frame periods of servo.frame_rate)",
            );
        }
        p.range(
            "servo.max_untracked",
            self.max_untracked,
            0.0,
            1.0,
            " (a share of the run)",
        );
        p.positive(
            "servo.max_joint_rate",
            self.max_joint_rate,
            1000.0,
            " rad/s",
        );
    }

    fn check_wire(&self, channels: usize, period: Option<f64>, p: &mut Problems) {
        let speaks = self.board.speaks(self.baud);
        if !speaks {
            p.add(
                "servo.baud",
                format!(
                    "{} baud is not a rate a {:?} board speaks ({})",
                    self.baud,
                    self.board,
                    match self.board {
                        BoardKind::Maestro => "300 to 200000: 9600, 57600, 115200, …",
                        BoardKind::Ssc32 => "2400, 9600, 38400 or 115200",
                    }
                ),
            );
        }
        let highest = period.map_or(333.0, |t| (1.0 / t).min(333.0));
        if let Some(rate) = p.range(
            "servo.frame_rate",
            self.frame_rate,
            1.0,
            highest,
            " Hz (333 Hz, the fastest hobby servo frame, or the control rate)",
        ) {
            // The frame has to fit on the wire within its period (10 bits a byte).
            let wire = self.board.frame_bytes(channels) as f64 * 10.0 / self.baud.max(1) as f64;
            if speaks && wire * rate > 1.0 {
                p.add(
                    "servo.frame_rate",
                    format!(
                        "{rate} frames/s of {} channels need {:.0} baud; servo.baud is {}",
                        channels,
                        wire * rate * self.baud as f64,
                        self.baud
                    ),
                );
            }
        }
    }

    /// Each channel's calibration, channel numbers the board has (each once), feedback inputs.
    fn check_channels(&self, channels: &[ChannelMap], joints: &[usize], p: &mut Problems) {
        if channels.len() > MAX_CHANNELS {
            p.add(
                "servo.channels",
                format!(
                    "{} channels; at most {MAX_CHANNELS} are supported",
                    channels.len()
                ),
            );
        }
        let highest = self.board.highest_channel();
        for (i, c) in channels.iter().enumerate() {
            let key = format!("servo.channels[{}]", i + 1);
            // A channel of an unknown finger has its problem already.
            if let Some(e) = (joints[i] > 0)
                .then(|| c.validate(joints[i]).err())
                .flatten()
            {
                p.add(key.clone(), e.to_string());
            }
            if c.channel > highest {
                p.add(
                    format!("{key}.channel"),
                    format!(
                        "channel {} does not exist on a {:?} board (0 to {highest})",
                        c.channel, self.board
                    ),
                );
            }
            if channels[..i].iter().any(|o| o.channel == c.channel) {
                p.add(
                    format!("{key}.channel"),
                    format!("channel {} appears twice in the table", c.channel),
                );
            }
            if let Some(f) = &c.feedback {
                if self.board != BoardKind::Maestro {
                    p.add(format!("{key}.feedback"), "feedback is read with the Maestro's Get Position; the SSC-32 has no analog inputs here: use board = \"maestro\" or remove feedback");
                }
                let clash = channels.iter().any(|o| o.channel == f.input)
                    || channels[..i]
                        .iter()
                        .any(|o| o.feedback.as_ref().is_some_and(|g| g.input == f.input));
                if clash {
                    p.add(format!("{key}.feedback"), format!("input {} is already used (as a servo output or another feedback input)", f.input));
                }
            }
        }
    }
}
