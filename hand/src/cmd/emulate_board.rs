//! `hand emulate-board`: an emulated servo board on a pseudo-terminal until Ctrl-C or SIGTERM,
//! for trying and testing the bridge; what it decoded written to `--log`.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::anyhow;
use clap::Args;
use servo_bridge::emulator::{BoardKind, EmulatedBoard};
use shared::config::servo::{ChannelMap, Feedback};

use crate::base::failure::{runtime, usage, Failure};
use crate::emulated::{write_board_log, ModelArgs};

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
