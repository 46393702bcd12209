//! `hand run`: reference-gen, controller and the servo bridge (no plant-sim) in realtime mode,
//! recorded and summarised like `hand sim`; `--emulated-board` puts a built-in emulated board on
//! a pseudo-terminal in place of the hardware (`crate::emulated`).

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use clap::Args;
use servo_bridge::board::Board;
use shared::config::{self, Mode};
use shared::process::ProcessKind;

use crate::base::failure::{usage, Failure};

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
    /// Write into an --out directory that exists and is not empty (files of the same names
    /// are replaced); without it such a directory is refused.
    #[arg(long, requires = "out")]
    pub overwrite: bool,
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
    let out = crate::base::run_dir::claim(args.out.as_deref(), args.overwrite, &hand.name)?;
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
