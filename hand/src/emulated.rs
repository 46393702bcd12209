//! The emulated board as `hand run --emulated-board`, `hand bench` and `hand emulate-board`
//! (`cmd::emulate_board`) use it: started on a pseudo-terminal with its servo model, and what it received written to
//! `board.csv`.

use std::io::Write;
use std::path::Path;

use anyhow::{anyhow, Context};
use clap::Args;
use servo_bridge::emulator::{pulse_of, BoardLog, EmulatedBoard};
use servo_bridge::servo_model::ServoParams;
use shared::config;

use crate::base::failure::{runtime, usage, Failure};

/// The emulated board's servo model (docs/servo-bridge.md, The emulated board): on by default, a Futaba
/// S3114 at 4.8 V on the default channel table.
#[derive(Debug, Clone, Args)]
pub struct ModelArgs {
    /// Emulate ideal servos instead: each horn on its last target at once, the feedback exact.
    #[arg(long)]
    pub ideal_servos: bool,
    /// The servos' speed limit (µs of pulse per second; S3114: 0.10 s/60° = 6000).
    #[arg(long, default_value_t = 6000.0, value_name = "US_PER_S")]
    pub servo_speed: f64,
    /// The servos' first-order lag (time constant, s).
    #[arg(long, default_value_t = 0.02, value_name = "S")]
    pub servo_lag: f64,
    /// Half-width of the servos' deadband (µs).
    #[arg(long, default_value_t = 2.0, value_name = "US")]
    pub servo_deadband: f64,
    /// How far each horn sits short of its target under its load (µs: load torque over
    /// stiffness times the channel's µs per radian).
    #[arg(long, default_value_t = 0.0, value_name = "US")]
    pub servo_droop: f64,
    /// Standard deviation of the feedback potentiometers' noise (counts of 0–1023).
    #[arg(long, default_value_t = 0.5, value_name = "COUNTS")]
    pub feedback_noise: f64,
}

impl Default for ModelArgs {
    fn default() -> Self {
        let p = ServoParams::default();
        ModelArgs {
            ideal_servos: false,
            servo_speed: p.speed_us_s,
            servo_lag: p.lag_s,
            servo_deadband: p.deadband_us,
            servo_droop: p.droop_us,
            feedback_noise: p.noise_counts,
        }
    }
}

impl ModelArgs {
    /// The model (None: ideal servos); bad values are a usage error.
    pub fn params(&self) -> Result<Option<ServoParams>, Failure> {
        if self.ideal_servos {
            return Ok(None);
        }
        let p = ServoParams {
            speed_us_s: self.servo_speed,
            lag_s: self.servo_lag,
            deadband_us: self.servo_deadband,
            droop_us: self.servo_droop,
            noise_counts: self.feedback_noise,
        };
        p.check().map_err(|e| {
            usage(anyhow!(
                "--servo-speed/--servo-lag/--servo-deadband/--servo-droop/--feedback-noise: {e}"
            ))
        })?;
        Ok(Some(p))
    }

    pub fn describe(&self) -> String {
        if self.ideal_servos {
            return "ideal servos".into();
        }
        format!(
            "servo model: {} µs/s, lag {} s, deadband ±{} µs, droop {} µs, feedback noise {} counts",
            self.servo_speed, self.servo_lag, self.servo_deadband, self.servo_droop, self.feedback_noise
        )
    }
}

/// Write what an emulated board received: one row per channel command, with the frame it
/// belongs to and where the channel's horn was when it came (empty before its first target).
pub fn write_board_log(path: &Path, log: &BoardLog, channels: &[u8]) -> anyhow::Result<()> {
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
    writeln!(w, "received_ns,channel,pulse_us,frame,horn_us")?;
    for (i, (t, c)) in log.commands.iter().enumerate() {
        for ch in channels {
            if let Some(p) = pulse_of(c, *ch) {
                let frame = log.frames.get(i).copied().unwrap_or(0);
                let horn = log
                    .horns
                    .get(i)
                    .and_then(|h| h.iter().find(|(c, _)| c == ch))
                    .and_then(|(_, h)| *h)
                    .map_or(String::new(), |h| h.to_string());
                writeln!(w, "{t},{ch},{p},{frame},{horn}")?;
            }
        }
    }
    w.flush()?;
    Ok(())
}

/// An emulated board of the configuration's kind on a pseudo-terminal linked at
/// `out/board.tty`.
pub fn start(
    cfg: &config::Config,
    out: &Path,
    model: &ModelArgs,
) -> Result<EmulatedBoard, Failure> {
    let link = out.join("board.tty");
    // Channels with a feedback potentiometer are wired to their inputs on the emulated board.
    let wired = cfg
        .servo
        .channels
        .iter()
        .filter(|c| c.feedback.is_some())
        .cloned()
        .collect();
    let b = EmulatedBoard::start_modelled(cfg.servo.board, &link, wired, model.params()?)
        .with_context(|| format!("starting the emulated board on {}", link.display()))
        .map_err(runtime)?;
    println!(
        "emulated {:?} board on {} ({})",
        cfg.servo.board,
        link.display(),
        model.describe()
    );
    Ok(b)
}

/// Write what the emulated board decoded to `out/board.csv` and print its summary.
pub fn finish(b: &EmulatedBoard, cfg: &config::Config, out: &Path) -> Result<(), Failure> {
    let log = b.snapshot();
    let channels: Vec<u8> = cfg.servo.channels.iter().map(|c| c.channel).collect();
    write_board_log(&out.join("board.csv"), &log, &channels).map_err(runtime)?;
    let last: Vec<String> = channels
        .iter()
        .map(|ch| {
            format!(
                "{ch}: {}",
                log.last_pulse(*ch)
                    .map_or("—".into(), |p| format!("{p} µs"))
            )
        })
        .collect();
    let multi = if log.multiple_targets > 0 {
        format!(
            " (from {} Set Multiple Targets among them)",
            log.multiple_targets
        )
    } else {
        String::new()
    };
    println!(
        "emulated board: {} commands decoded{multi}, {} bytes of garbage; last pulses {}",
        log.commands.len(),
        log.garbage,
        last.join(", ")
    );
    Ok(())
}
