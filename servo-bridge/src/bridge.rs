//! The bridge's logic without the transport: the digital twin integrated under each command,
//! the fail-safe state machine, the joint-to-pulse mapping with its rate limits, measured
//! positions, and the frames for the serial thread at the servo frame rate.

use shared::config::Config;
use shared::model::MAX_JOINTS;
use shared::msg::{CommandSample, Source, MAX_CHANNELS};
use shared::plant::Plant;

use crate::failsafe::{safe_pulses, FailSafe, Output};
use crate::feedback::{measure, Rejected};
use crate::mapping::{excess, raw_pulse, RateLimiter};
use crate::serial_line::{Frame, Written};

/// What became of a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Commanded {
    /// The twin advanced to this period: publish its state.
    Stepped(u64),
    /// Non-finite torques, or a twin step that failed: ignored, outputs held.
    Ignored,
    /// The command of the last period: the run is over.
    Done,
}

/// The outputs changed state: from, to, and how long it had been without a command (ns).
pub type Change = (Output, Output, u64);

/// How fast (µs/s) a channel without a `rate_limit` moves back to the twin's pulse when the
/// outputs track again after a hold or a release (about 105°/s on a Futaba S3114: 600 µs,
/// 60°, in 0.57 s). A channel with a `rate_limit` re-engages at that rate.
pub const REENGAGE_RATE: f64 = 1050.0;

/// The bridge of one configuration.
pub struct Bridge<'c> {
    cfg: &'c Config,
    twin: Plant,
    /// Period of the twin's state.
    twin_k: u64,
    /// What the next state published is.
    source: Source,
    failsafe: FailSafe,
    limiters: Vec<RateLimiter>,
    /// Channels moving back to the twin's pulse after a hold or a release (rate-limited at
    /// their `rate_limit`, else [`REENGAGE_RATE`], until they reach it).
    reengaging: Vec<bool>,
    last_safe: Vec<Option<f64>>,
    pulses: Vec<(u8, f64)>,
    /// Per channel of the frame being made, how far its asked pulse lay past its limits (µs).
    excess: Vec<f64>,
    /// Each channel's excess in the last tracking frame (what a held frame repeats).
    last_excess: Vec<f64>,
    frame_index: u64,
    frame_ns: u64,
    frame_ms: u32,
    next_frame_ns: u64,
    last_cmd_ns: u64,
    /// Commands ignored (non-finite torques, failed twin steps).
    pub bad_commands: u64,
    /// States whose angles were measured.
    pub measured: u64,
    /// Measurements rejected, by [`Rejected`] reason.
    pub rejected: [u64; 4],
    /// The last accepted measurement and when its frame was written (ns).
    last_measured: Option<([f64; MAX_JOINTS], u64)>,
}

impl<'c> Bridge<'c> {
    /// A bridge at rest in the initial state, started at `now_ns`.
    pub fn new(cfg: &'c Config, now_ns: u64) -> Self {
        let channels = cfg.servo.channels.len();
        Bridge {
            cfg,
            twin: Plant::new(
                &cfg.finger,
                &cfg.initial_angles,
                &cfg.initial_rates,
                cfg.plant_substeps,
            ),
            twin_k: 0,
            source: Source::ESTIMATED,
            failsafe: FailSafe::new(cfg),
            limiters: vec![RateLimiter::default(); channels],
            reengaging: vec![false; channels],
            last_safe: vec![None; channels],
            pulses: Vec::with_capacity(channels),
            excess: Vec::with_capacity(channels),
            last_excess: vec![0.0; channels],
            frame_index: 0,
            frame_ns: (1e9 / cfg.servo.frame_rate) as u64,
            frame_ms: (1e3 / cfg.servo.frame_rate).round() as u32,
            next_frame_ns: now_ns,
            last_cmd_ns: now_ns,
            bad_commands: 0,
            measured: 0,
            rejected: [0; 4],
            last_measured: None,
        }
    }

    /// Go on from a state the set published (a restarted bridge): the twin starts there and
    /// every channel's output from that state's pulse, re-engaging from it at its rate limit
    /// (else [`REENGAGE_RATE`]) rather than from neutral: the finger has not moved far while
    /// the bridge was away, so its first frame is where the last one left the servos.
    pub fn resume(&mut self, q: &[f64], qd: &[f64]) {
        let cfg = self.cfg;
        self.twin = Plant::new(&cfg.finger, q, qd, cfg.plant_substeps);
        for (i, c) in cfg.servo.channels.iter().enumerate() {
            let from = raw_pulse(c, q).map_or(c.neutral, |p| p.clamp(c.min, c.max));
            self.limiters[i] = RateLimiter::at(from);
            self.last_safe[i] = Some(from);
            self.reengaging[i] = true;
        }
    }

    /// The finger this bridge drives.
    pub fn finger(&self) -> &str {
        &self.cfg.finger_name
    }

    /// The twin (what the state published carries).
    pub fn twin(&self) -> &Plant {
        &self.twin
    }

    /// Where the next state comes from; taking it marks the following ones estimated again.
    pub fn take_source(&mut self) -> Source {
        std::mem::replace(&mut self.source, Source::ESTIMATED)
    }

    /// A command received at `now_ns`.
    pub fn command(&mut self, cmd: &CommandSample, now_ns: u64) -> Commanded {
        self.last_cmd_ns = now_ns;
        let n = self.cfg.joints();
        if cmd.k >= self.cfg.steps() as u64 {
            return Commanded::Done;
        }
        if !cmd.tau[..n].iter().all(|t| t.is_finite())
            || self.twin.step(&cmd.tau, self.cfg.period).is_err()
        {
            self.bad_commands += 1;
            return Commanded::Ignored;
        }
        self.twin_k = cmd.k + 1;
        Commanded::Stepped(self.twin_k)
    }

    /// A frame the serial thread is done with. `Ok(true)` when its feedback readings replaced
    /// the twin's angles (the next state is then marked measured); a measurement that is not
    /// plausible is counted and returned, and changes nothing.
    pub fn written(&mut self, w: &Written) -> Result<bool, Rejected> {
        let (Some(r), Some(fs), Some((_, at))) = (&w.readings, &self.cfg.servo.feedback, w.stamps)
        else {
            return Ok(false);
        };
        let n = self.cfg.joints();
        // The largest move since the last accepted measurement (a frame, at least).
        let dt = self
            .last_measured
            .map_or(0.0, |(_, t)| at.saturating_sub(t) as f64 / 1e9)
            .max(self.frame_ns as f64 / 1e9);
        let max_step = self.cfg.servo.max_joint_rate * dt;
        let last = self.last_measured.as_ref().map(|(q, _)| &q[..n]);
        let mut q = [0.0; MAX_JOINTS];
        q[..n].copy_from_slice(&self.twin.q[..n]);
        if let Err(why) = measure(&self.cfg.servo.channels, fs, r, last, max_step, &mut q[..n]) {
            self.rejected[why.index()] += 1;
            return Err(why);
        }
        self.twin.q[..n].copy_from_slice(&q[..n]);
        self.last_measured = Some((q, at));
        self.source = Source::MEASURED;
        self.measured += 1;
        Ok(true)
    }

    /// The frame due at `now_ns`, if one is, with the outputs' change of state if any.
    pub fn frame(&mut self, now_ns: u64) -> Option<(Frame, Option<Change>)> {
        if now_ns < self.next_frame_ns {
            return None;
        }
        self.next_frame_ns =
            self.next_frame_ns.max(now_ns.saturating_sub(self.frame_ns)) + self.frame_ns;
        let quiet = now_ns.saturating_sub(self.last_cmd_ns);
        let (output, before) = self.failsafe.update(quiet);
        self.pulses.clear();
        self.excess.clear();
        if output == Output::Track && before.is_some() {
            self.reengage(before == Some(Output::Silent));
        }
        if output == Output::Track {
            self.track_pulses();
        } else {
            safe_pulses(self.cfg, &self.last_safe, output, &mut self.pulses);
            // A held pulse that was clipped is still at its limit; a released one is not.
            let held = output == Output::Hold;
            self.excess
                .extend(self.last_excess.iter().map(|e| if held { *e } else { 0.0 }));
        }
        Some((self.make_frame(output), before.map(|b| (b, output, quiet))))
    }

    /// The outputs track again: every channel moves from where it is (the last pulse written;
    /// its neutral after a release or park, where the horn's position is not known) to the
    /// twin's pulse at its rate limit, never in one step.
    fn reengage(&mut self, after_silence: bool) {
        for ((c, lim), (safe, r)) in self
            .cfg
            .servo
            .channels
            .iter()
            .zip(&mut self.limiters)
            .zip(self.last_safe.iter().copied().zip(&mut self.reengaging))
        {
            let from = if after_silence {
                c.neutral
            } else {
                safe.unwrap_or(c.neutral)
            };
            *lim = RateLimiter::at(from);
            *r = true;
        }
    }

    /// The safe frame every way out ends with (released or parked).
    pub fn safe_frame(&mut self) -> Frame {
        self.pulses.clear();
        self.excess.clear();
        safe_pulses(self.cfg, &self.last_safe, Output::Silent, &mut self.pulses);
        self.make_frame(Output::Silent)
    }

    /// The twin's angles through each channel's mapping and rate limit; a channel whose pulse
    /// is not finite keeps its last safe pulse.
    fn track_pulses(&mut self) {
        let n = self.cfg.joints();
        let mut q = [0.0; MAX_JOINTS];
        q[..n].copy_from_slice(&self.twin.q[..n]);
        let dt = self.frame_ns as f64 / 1e9;
        for ((c, lim), (safe, r)) in self
            .cfg
            .servo
            .channels
            .iter()
            .zip(&mut self.limiters)
            .zip(self.last_safe.iter_mut().zip(&mut self.reengaging))
        {
            match raw_pulse(c, &q[..n]) {
                Some(raw) => {
                    self.excess.push(excess(c, raw));
                    let target = raw.clamp(c.min, c.max);
                    let limit = c.rate_limit.or(r.then_some(REENGAGE_RATE));
                    let p = lim.step(target, dt, limit);
                    *r &= p != target;
                    *safe = Some(p);
                    self.pulses.push((c.channel, p));
                }
                None => {
                    self.excess.push(0.0);
                    self.pulses.push((c.channel, safe.unwrap_or(c.neutral)))
                }
            }
        }
    }

    fn make_frame(&mut self, out: Output) -> Frame {
        let c = self.pulses.len().min(MAX_CHANNELS);
        let mut f = Frame {
            frame: self.frame_index,
            k: self.twin_k,
            output: out.code(),
            channels: c,
            pulses: [(0, 0.0); MAX_CHANNELS],
            excess_us: [0.0; MAX_CHANNELS],
            frame_ms: self.frame_ms,
        };
        f.pulses[..c].copy_from_slice(&self.pulses[..c]);
        let e = self.excess.len().min(c);
        f.excess_us[..e].copy_from_slice(&self.excess[..e]);
        if out == Output::Track {
            let n = e.min(self.last_excess.len());
            self.last_excess[..n].copy_from_slice(&self.excess[..n]);
        }
        self.frame_index += 1;
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> Config {
        shared::config::parse(
            "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\n[run]\nduration = 1.0\n",
            std::path::Path::new("t.toml"),
            "t",
        )
        .unwrap()
    }

    fn command(k: u64, tau: f64) -> CommandSample {
        let mut c: CommandSample = shared::msg::blank();
        c.k = k;
        c.joints = 2;
        c.tau[..2].fill(tau);
        c
    }

    #[test]
    fn scripted_commands_track_hold_and_release() {
        let cfg = cfg();
        let mut b = Bridge::new(&cfg, 0);
        assert_eq!(b.command(&command(0, 0.001), 0), Commanded::Stepped(1));
        let (f, change) = b.frame(0).expect("the first frame is due at once");
        assert_eq!(f.output, shared::msg::OutputState::TRACK);
        assert!(change.is_none());
        assert!(
            b.frame(1_000).is_none(),
            "next frame one frame period later"
        );
        // Non-finite torques are ignored and never move the twin.
        let q = b.twin().q;
        assert_eq!(b.command(&command(1, f64::NAN), 1_000), Commanded::Ignored);
        assert_eq!(b.twin().q, q);
        assert_eq!(b.bad_commands, 1);
        // 20 ms later without a command: hold; 1.1 s later: released.
        let (f, change) = b.frame(21_000_000).unwrap();
        assert_eq!(f.output, shared::msg::OutputState::HOLD);
        assert_eq!(
            change.map(|c| (c.0, c.1)),
            Some((Output::Track, Output::Hold))
        );
        let (f, _) = b.frame(1_101_000_000).unwrap();
        assert_eq!(f.output, shared::msg::OutputState::SAFE);
        assert!(f.pulses().iter().all(|(_, p)| *p == 0.0), "released");
        assert_eq!(
            b.command(&command(1000, 0.0), 1_200_000_000),
            Commanded::Done
        );
        let s = b.safe_frame();
        assert_eq!(s.output, shared::msg::OutputState::SAFE);
    }

    /// The largest change of any channel's pulse between consecutive frames, among frames
    /// that drive the servo (a released channel, pulse 0, is not a position).
    fn largest_step(frames: &[Frame]) -> f64 {
        frames
            .windows(2)
            .flat_map(|w| w[0].pulses().iter().zip(w[1].pulses()))
            .filter(|((_, a), (_, b))| *a > 0.0 && *b > 0.0)
            .map(|((_, a), (_, b))| (b - a).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn outputs_come_back_at_their_rate_limit_after_a_hold_and_a_release() {
        let cfg = cfg();
        let mut b = Bridge::new(&cfg, 0);
        let frame_ns = 20_000_000u64;
        let limit = cfg.servo.channels[0].rate_limit.unwrap() * 0.02;
        let mut frames = Vec::new();
        let mut t = 0u64;
        // Drive the twin far from neutral with a steady torque, tracking.
        for k in 0..60u64 {
            b.command(&command(k.min(900), 0.02), t);
            if let Some((f, _)) = b.frame(t) {
                frames.push(f);
            }
            t += frame_ns;
        }
        let away = frames.last().unwrap().pulses()[0].1;
        assert!(
            (away - 1520.0).abs() > 1.5 * limit,
            "the twin moved: {away} µs"
        );
        // Silence: hold, then release; then commands again.
        let quiet_from = t;
        while t < quiet_from + 1_200_000_000 {
            if let Some((f, _)) = b.frame(t) {
                frames.push(f);
            }
            t += frame_ns;
        }
        assert!(frames
            .last()
            .unwrap()
            .pulses()
            .iter()
            .all(|(_, p)| *p == 0.0));
        let back = frames.len();
        for k in 60..90u64 {
            b.command(&command(k, 0.02), t);
            if let Some((f, _)) = b.frame(t) {
                frames.push(f);
            }
            t += frame_ns;
        }
        // The first pulse after the release is within a step of neutral, and no step is
        // larger than the channel's rate limit allows over a frame.
        let first = frames[back].pulses()[0].1;
        assert!(
            (first - 1520.0).abs() <= limit + 1e-9,
            "first pulse {first}"
        );
        assert!(
            largest_step(&frames) <= limit + 1e-9,
            "{}",
            largest_step(&frames)
        );
        assert!(frames[back..]
            .iter()
            .all(|f| f.output == shared::msg::OutputState::TRACK));
    }

    #[test]
    fn a_channel_without_a_rate_limit_reengages_at_the_default_rate() {
        let text = "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\n[run]\nduration = 1.0\n[[servo.channels]]\nchannel = 0\nweights = [1.0, 0.0]\ngain = 572.9577951308232\nneutral = 1520.0\nmin = 900.0\nmax = 2100.0\n[[servo.channels]]\nchannel = 1\nweights = [0.0, 1.0]\ngain = 572.9577951308232\nneutral = 1520.0\nmin = 900.0\nmax = 2100.0\n";
        let cfg = shared::config::parse(text, std::path::Path::new("t.toml"), "t").unwrap();
        let mut b = Bridge::new(&cfg, 0);
        let frame_ns = 20_000_000u64;
        let mut t = 0u64;
        for k in 0..60u64 {
            b.command(&command(k, 0.02), t);
            let _ = b.frame(t);
            t += frame_ns;
        }
        let away = b.twin().q[0] * 572.9577951308232 + 1520.0;
        // 1.2 s without a command: released; then a command: the pulse starts from neutral and
        // moves by at most the default re-engage rate per frame, not at once to the twin's.
        let (released, _) = b.frame(t + 1_200_000_000).unwrap();
        assert!(released.pulses().iter().all(|(_, p)| *p == 0.0));
        t += 1_220_000_000;
        b.command(&command(60, 0.0), t);
        let (f, _) = b.frame(t).unwrap();
        assert_eq!(f.output, shared::msg::OutputState::TRACK);
        let step = REENGAGE_RATE * 0.02;
        assert!(
            (away - 1520.0).abs() > 2.0 * step,
            "the twin moved: {away} µs"
        );
        assert!(
            (f.pulses()[0].1 - 1520.0).abs() <= step + 1e-9,
            "{:?}",
            f.pulses()
        );
    }
}
