//! `hand run`: reference-gen, controller and the servo bridge (no plant-sim) in realtime mode,
//! recorded and summarised like `hand sim`; `--emulated-board` puts a built-in emulated board on
//! a pseudo-terminal in place of the hardware. Also `hand servo` (calibration by hand) and
//! `hand emulate-board` (`crate::emulated`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::anyhow;
use clap::Args;
use servo_bridge::board::Board;
use servo_bridge::emulator::BoardKind;
use shared::config::{self, Mode};
use shared::process::ProcessKind;

use crate::base::failure::{runtime, usage, Failure};

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Configuration file (its `[servo]` section describes the board).
    #[arg(long)]
    pub config: PathBuf,
    /// Serial port (overrides `servo.port`).
    #[arg(long)]
    pub port: Option<String>,
    /// Drive a built-in emulated board on a pseudo-terminal instead of hardware.
    #[arg(long)]
    pub emulated_board: bool,
    /// Service prefix (overrides `ipc.prefix`).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Output directory (default: runs/<name>-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `realtime` (default: hardware runs on the clock) or `lockstep` (with the emulated board:
    /// the chain as fast as the machine allows, repeatable; the frames still go out at the
    /// servo frame rate of the wall clock).
    #[arg(long, default_value = "realtime")]
    pub mode: Mode,
    #[command(flatten)]
    pub servo_model: crate::emulated::ModelArgs,
}

/// The hand as the board sees it: the first finger's settings with every finger's channels.
fn board_view(hand: &config::Hand) -> config::Config {
    let mut cfg = hand.fingers[0].clone();
    cfg.servo.channels = hand
        .fingers
        .iter()
        .flat_map(|f| f.servo.channels.clone())
        .collect();
    cfg.servo.feedback = None;
    cfg
}

pub fn run(args: RunArgs) -> Result<(), Failure> {
    let mut hand = config::load_hand(&args.config).map_err(usage)?;
    for w in &hand.warnings {
        eprintln!("hand: warning: {}: {w}", args.config.display());
    }
    if args.mode == Mode::Lockstep && !args.emulated_board {
        return Err(usage(anyhow!(
            "--mode lockstep is for the emulated board only: real servos run on the clock"
        )));
    }
    let o = config::Overrides {
        prefix: args.prefix.clone(),
        mode: Some(args.mode),
        ..Default::default()
    };
    hand.apply(&o, Path::new("the command line"))
        .map_err(usage)?;
    let cfg = board_view(&hand);
    // A run that cannot start leaves no directory behind: the port first.
    let port = match (args.emulated_board, &args.port, &cfg.servo.port) {
        (true, _, _) => None,
        (false, Some(p), _) | (false, None, Some(p)) => {
            if !Path::new(p).exists() {
                return Err(usage(anyhow!(
                    "serial port {p} does not exist (is the board connected and powered? set servo.port in {} or pass --port)",
                    args.config.display()
                )));
            }
            // A path that is no serial line (a file, /dev/null) is refused here too.
            if let Err(e) = Board::open(cfg.servo.board, p, cfg.servo.baud) {
                return Err(usage(anyhow!(
                    "cannot open serial port {p}: {e} (is it the board's serial line? set servo.port in {} or pass --port)",
                    args.config.display()
                )));
            }
            Some(p.clone())
        }
        (false, None, None) => {
            return Err(usage(anyhow!(
                "{}: servo.port: no serial port; set it, pass --port, or use --emulated-board",
                args.config.display()
            )))
        }
    };
    let lock = crate::set_run::own_prefix(&cfg)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::base::run_dir::run_dir(&hand.name));
    crate::base::run_dir::create(&out)?;
    for f in &hand.fingers {
        println!("{}", crate::report::describe_config(f));
    }
    let emulated = if args.emulated_board {
        Some(crate::emulated::start(&cfg, &out, &args.servo_model)?)
    } else {
        None
    };
    let port = emulated
        .as_ref()
        .map_or(port.unwrap_or_default(), |b| b.link.display().to_string());
    let result =
        crate::set_run::processes_with(&hand, &out, ProcessKind::ServoBridge, Some(port), &lock);
    if let Some(b) = &emulated {
        crate::emulated::finish(b, &cfg, &out)?;
    }
    crate::plot::plot_fingers(&hand, &out);
    result.map(|_| ())
}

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
pub fn servo(a: ServoArgs) -> Result<(), Failure> {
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
            true => println!("input {input}: {}", out[0]),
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
        for i in (0..=steps).chain((0..steps).rev()) {
            let p = a.min + (a.max - a.min) * i as f64 / steps as f64;
            b.write_frame(&[(channel, p)], 20).map_err(runtime)?;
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
