//! `hand servo`: one pulse, a slow sweep, or an input's reading, for calibrating a channel by
//! hand.

use std::time::Duration;

use anyhow::anyhow;
use clap::Args;
use servo_bridge::board::Board;
use servo_bridge::emulator::BoardKind;

use crate::base::failure::{runtime, usage, Failure};

#[derive(Debug, Args)]
pub struct ServoArgs {
    /// Serial port of the board.
    #[arg(long)]
    pub port: String,
    /// maestro | ssc32.
    #[arg(long, default_value = "maestro")]
    pub board: BoardKind,
    /// Channel to drive.
    #[arg(long, required_unless_present = "read")]
    pub channel: Option<u8>,
    /// Pulse width in µs (0 releases the channel).
    #[arg(long)]
    pub pulse: Option<f64>,
    /// Instead: print the Get Position reading (0–1023) of this Maestro input channel, for
    /// calibrating a feedback servo (`feedback.at_min` / `at_max`).
    #[arg(long)]
    pub read: Option<u8>,
    /// Sweep from --min to --max and back instead.
    #[arg(long)]
    pub sweep: bool,
    #[arg(long, default_value_t = 900.0)]
    pub min: f64,
    #[arg(long, default_value_t = 2100.0)]
    pub max: f64,
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
}

/// `hand servo`: one pulse, or a slow sweep, for calibrating a channel by hand.
/// The options' ranges, against the board's channels, inputs and rates.
fn check(a: &ServoArgs) -> Result<(), Failure> {
    if !(a.min.is_finite() && a.max.is_finite() && 0.0 <= a.min && a.min < a.max && a.max <= 4095.0)
    {
        return Err(usage(anyhow!(
            "--min and --max must satisfy 0 ≤ min < max ≤ 4095 µs"
        )));
    }
    if let Some(c) = a.channel.filter(|c| *c > a.board.highest_channel()) {
        return Err(usage(anyhow!(
            "--channel {c} does not exist on a {:?} board (0 to {})",
            a.board,
            a.board.highest_channel()
        )));
    }
    if let Some(i) = a
        .read
        .filter(|i| *i > servo_bridge::protocol::MAESTRO_ANALOG_INPUTS)
    {
        return Err(usage(anyhow!(
            "--read {i} is not an analog input of the Maestro (0 to {})",
            servo_bridge::protocol::MAESTRO_ANALOG_INPUTS
        )));
    }
    if !a.board.speaks(a.baud) {
        return Err(usage(anyhow!(
            "--baud {} is not a rate a {:?} board speaks",
            a.baud,
            a.board
        )));
    }
    Ok(())
}

pub fn servo(a: ServoArgs) -> Result<(), Failure> {
    check(&a)?;
    let mut b = Board::open(a.board, &a.port, a.baud)
        .map_err(|e| usage(anyhow!("cannot open serial port {}: {e}", a.port)))?;
    if let Ok(Some(errs)) = b.errors() {
        println!("board errors: {errs}");
    }
    if let Some(input) = a.read {
        if a.board != BoardKind::Maestro {
            return Err(usage(anyhow!("--read needs a Maestro (Get Position)")));
        }
        let mut out = [0u16; 1];
        match b.positions(&[input], &mut out).map_err(runtime)? {
            true => println!("input {input}: {}{}", out[0], reading_hint(out[0])),
            false => {
                return Err(runtime(anyhow!(
                    "the board did not answer Get Position on input {input}"
                )))
            }
        }
        return Ok(());
    }
    let channel = a
        .channel
        .ok_or_else(|| usage(anyhow!("give --channel C (or --read INPUT)")))?;
    if a.sweep {
        let steps = 100;
        println!(
            "sweeping channel {channel}: {} → {} → {} µs over {:.0} s (Ctrl-C stops it)",
            a.min,
            a.max,
            a.min,
            (2 * steps + 1) as f64 * 0.02
        );
        for i in (0..=steps).chain((0..steps).rev()) {
            let p = a.min + (a.max - a.min) * i as f64 / steps as f64;
            b.write_frame(&[(channel, p)], 20).map_err(runtime)?;
            if i == steps {
                println!("at {} µs, coming back", a.max);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        println!("swept channel {channel} over [{}, {}] µs", a.min, a.max);
    } else {
        let p = a
            .pulse
            .ok_or_else(|| usage(anyhow!("give --pulse US or --sweep")))?;
        if !(p == 0.0 || (a.min..=a.max).contains(&p)) {
            return Err(usage(anyhow!(
                "--pulse {p} is outside [{}, {}] µs (0 releases)",
                a.min,
                a.max
            )));
        }
        b.write_frame(&[(channel, p)], 20).map_err(runtime)?;
        println!("channel {channel} set to {p} µs");
    }
    Ok(())
}

/// What a Get Position reading of an input means, and what to check when it is 0.
fn reading_hint(v: u16) -> String {
    let volts = v as f64 * 5.0 / 1023.0;
    match v {
        0 => " (0 V: nothing on the pin; check the feedback wire, and that the channel is an input in the Maestro's settings)".into(),
        _ => format!(" of 1023 ({volts:.2} V of 5 V on the pin)"),
    }
}
