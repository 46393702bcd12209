//! The emulated board as `hand run --emulated-board`, `hand bench` and `hand emulate-board` use
//! it: started on a pseudo-terminal with its servo model, and what it received written to
//! `board.csv`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{anyhow, Context};
use clap::Args;
use servo_bridge::emulator::{pulse_of, BoardKind, BoardLog, EmulatedBoard};
use servo_bridge::servo_model::ServoParams;
use shared::config;
use shared::config::servo::{ChannelMap, Feedback};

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

#[derive(Debug, Args)]
pub struct EmulateArgs {
    /// maestro | ssc32.
    #[arg(long, default_value = "maestro")]
    pub board: BoardKind,
    /// Where to put the symlink to the pseudo-terminal.
    #[arg(long)]
    pub link: PathBuf,
    /// Write the decoded commands here when stopped (Ctrl-C / SIGTERM).
    #[arg(long)]
    pub log: PathBuf,
    /// Channels to log.
    #[arg(long, value_delimiter = ',', default_value = "0,1,2,3")]
    pub channels: Vec<u8>,
    /// Wire a channel's feedback potentiometer to an analog input, answered to Get Position:
    /// `CHANNEL=INPUT:AT_MIN:AT_MAX`, the readings at 900 and 2100 µs (repeatable).
    #[arg(long, value_name = "C=I:AT_MIN:AT_MAX", value_parser = parse_wiring)]
    pub feedback: Vec<ChannelMap>,
    #[command(flatten)]
    pub servo_model: ModelArgs,
}

/// `C=I:AT_MIN:AT_MAX` as a default (S3114) channel wired to its input.
fn parse_wiring(s: &str) -> Result<ChannelMap, String> {
    let bad = || format!("{s}: expected CHANNEL=INPUT:AT_MIN:AT_MAX, e.g. 0=6:100:900");
    let (ch, rest) = s.split_once('=').ok_or_else(bad)?;
    let parts: Vec<&str> = rest.split(':').collect();
    let [input, lo, hi] = parts[..] else {
        return Err(bad());
    };
    let channel: u8 = ch.trim().parse().map_err(|_| bad())?;
    let input: u8 = input.trim().parse().map_err(|_| bad())?;
    let (at_min, at_max): (f64, f64) = (
        lo.trim().parse().map_err(|_| bad())?,
        hi.trim().parse().map_err(|_| bad())?,
    );
    if channel > BoardKind::Maestro.highest_channel()
        || input > servo_bridge::protocol::MAESTRO_ANALOG_INPUTS
    {
        return Err(format!("{s}: no such channel or analog input on a Maestro"));
    }
    let ok = |v: f64| v.is_finite() && (0.0..=1023.0).contains(&v);
    if !(ok(at_min) && ok(at_max)) || (at_max - at_min).abs() < 1.0 {
        return Err(format!(
            "{s}: AT_MIN and AT_MAX must be distinct readings in 0..1023"
        ));
    }
    let mut c = ChannelMap::futaba_s3114(channel, 0, 1);
    c.feedback = Some(Feedback {
        input,
        at_min,
        at_max,
    });
    Ok(c)
}

/// `hand emulate-board`: an emulated board until Ctrl-C or SIGTERM.
pub fn emulate(a: EmulateArgs) -> Result<(), Failure> {
    let b = EmulatedBoard::start_modelled(
        a.board,
        &a.link,
        a.feedback.clone(),
        a.servo_model.params()?,
    )
    .map_err(|e| match e.kind() {
        std::io::ErrorKind::AlreadyExists => usage(anyhow!("--link: {e}")),
        _ => runtime(anyhow!(
            "starting the emulated board on {}: {e}",
            a.link.display()
        )),
    })?;
    crate::base::signal::polled()?;
    println!(
        "emulated {:?} board on {} ({})",
        a.board,
        a.link.display(),
        a.servo_model.describe()
    );
    let _ = std::io::stdout().flush();
    while !crate::base::signal::interrupted() {
        std::thread::sleep(Duration::from_millis(10));
    }
    write_board_log(&a.log, &b.snapshot(), &a.channels).map_err(runtime)?;
    Ok(())
}
