//! The bridge's fail-safe state machine (docs/architecture.md §7) as a pure function of time and inputs:
//! a command older than `timeout_periods` periods holds the last safe pulses, one older than
//! `silence` seconds releases or parks the servos, a fresh command tracks again.

use shared::config::{Config, Silence};
use shared::msg::OutputState;

/// What the outputs are doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// Following the twin (or the measured) angles.
    Track,
    /// Holding the last safe pulses.
    Hold,
    /// Released or parked, per `servo.on_silence`.
    Silent,
}

impl Output {
    /// `Track`, `Hold`, `Silent` (as the log says them).
    pub fn name(self) -> &'static str {
        match self {
            Output::Track => "Track",
            Output::Hold => "Hold",
            Output::Silent => "Silent",
        }
    }

    /// The code of this state on the `servo` stream.
    pub fn code(self) -> OutputState {
        match self {
            Output::Track => OutputState::TRACK,
            Output::Hold => OutputState::HOLD,
            Output::Silent => OutputState::SAFE,
        }
    }
}

/// The thresholds and the current state.
#[derive(Debug, Clone, Copy)]
pub struct FailSafe {
    hold_ns: u64,
    silence_ns: u64,
    output: Output,
}

impl FailSafe {
    pub fn new(cfg: &Config) -> Self {
        FailSafe {
            hold_ns: (cfg.servo.timeout_periods as f64 * cfg.period * 1e9) as u64,
            silence_ns: (cfg.servo.silence * 1e9) as u64,
            output: Output::Track,
        }
    }

    pub fn output(&self) -> Output {
        self.output
    }

    /// The state `quiet_ns` after the last command: the new state, and the old one when it
    /// changed.
    pub fn update(&mut self, quiet_ns: u64) -> (Output, Option<Output>) {
        let wanted = if quiet_ns > self.silence_ns {
            Output::Silent
        } else if quiet_ns > self.hold_ns {
            Output::Hold
        } else {
            Output::Track
        };
        let before = self.output;
        self.output = wanted;
        (wanted, (wanted != before).then_some(before))
    }
}

/// The safe pulses of `out` (hold: the last safe ones, neutral where none; silent: parked or
/// released), appended to `pulses` (no allocation within its capacity).
pub fn safe_pulses(cfg: &Config, last: &[Option<f64>], out: Output, pulses: &mut Vec<(u8, f64)>) {
    pulses.extend(cfg.servo.channels.iter().zip(last).map(|(c, l)| {
        let p = match (out, cfg.servo.on_silence) {
            (Output::Silent, Silence::Release) => 0.0,
            (Output::Silent, Silence::Park) => c.neutral,
            _ => l.unwrap_or(c.neutral),
        };
        (c.channel, p)
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(on_silence: &str) -> Config {
        let text = format!(
            "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\n[servo]\non_silence = \"{on_silence}\"\ntimeout_periods = 5\nsilence = 1.0\n"
        );
        shared::config::parse(&text, std::path::Path::new("t.toml"), "t").unwrap()
    }

    fn safe(cfg: &Config, last: &[Option<f64>], out: Output) -> Vec<(u8, f64)> {
        let mut v = Vec::new();
        safe_pulses(cfg, last, out, &mut v);
        v
    }

    #[test]
    fn safe_outputs_hold_park_and_release() {
        let last = [Some(1700.0), None];
        let release = cfg("release");
        assert_eq!(
            safe(&release, &last, Output::Hold),
            vec![(0, 1700.0), (1, 1520.0)],
            "hold the last safe pulse, neutral if none"
        );
        assert_eq!(
            safe(&release, &last, Output::Silent),
            vec![(0, 0.0), (1, 0.0)],
            "release: pulse 0"
        );
        let park = cfg("park");
        assert_eq!(
            safe(&park, &last, Output::Silent),
            vec![(0, 1520.0), (1, 1520.0)],
            "park: neutral"
        );
    }

    #[test]
    fn track_hold_silent_by_time_since_the_last_command() {
        // 5 periods of 1 ms hold, 1 s silence.
        let mut f = FailSafe::new(&cfg("release"));
        assert_eq!(f.update(0), (Output::Track, None));
        assert_eq!(f.update(5_000_000), (Output::Track, None), "at the limit");
        assert_eq!(
            f.update(5_000_001),
            (Output::Hold, Some(Output::Track)),
            "just past it"
        );
        assert_eq!(f.update(900_000_000), (Output::Hold, None));
        assert_eq!(
            f.update(1_000_000_001),
            (Output::Silent, Some(Output::Hold))
        );
        assert_eq!(
            f.update(10),
            (Output::Track, Some(Output::Silent)),
            "a fresh command tracks again"
        );
        assert_eq!(f.output(), Output::Track);
    }
}
