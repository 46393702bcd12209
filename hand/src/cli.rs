//! Argument parsing and dispatch.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::base::failure::{runtime, Failure};

#[derive(Debug, Parser)]
#[command(
    name = "hand",
    version,
    about = "Real-time finite-horizon SDRE control of robotic fingers"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// More log lines, here and in the processes started (-v debug, -vv trace); `RUST_LOG`
    /// overrides.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    /// Fewer log lines: warnings and errors only.
    #[arg(short, long, global = true)]
    pub quiet: bool,
}

#[derive(Debug, Subcommand)]
pub enum ConfigWhat {
    /// Print the JSON Schema of a configuration file (derived from the types).
    Schema,
    /// Print a configuration as resolved: every default filled in (what a run records).
    Show {
        /// The TOML configuration.
        config: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check a configuration file and print what it describes.
    Validate {
        /// The TOML configuration.
        config: PathBuf,
    },
    /// The configuration's schema, or a file with every default filled in.
    #[command(subcommand)]
    Config(ConfigWhat),
    /// Simulate a finger: reference, controller and plant (default: the thesis' thumb tracking
    /// sin t with the `preview` variant).
    Sim(crate::cmd::sim::SimArgs),
    /// Drive servos: reference-gen, controller and servo-bridge on a serial board (or
    /// `--emulated-board`), realtime, recorded like `hand sim`.
    Run(crate::cmd::run::RunArgs),
    /// Set one servo channel to a pulse, or sweep it, for calibration by hand.
    Servo(crate::cmd::servo::ServoArgs),
    /// Fit a feedback servo's calibration line: sweep the channel, read its input, print its
    /// `[[servo.channels]]` entry with `feedback = { input, at_min, at_max }`.
    Calibrate(crate::cmd::calibrate::CalibrateArgs),
    /// Identify a finger's dynamics from a recorded run (an excitation): masses, inertias,
    /// friction; write them as a configuration.
    Identify(crate::cmd::identify::IdentifyArgs),
    /// An emulated servo board on a pseudo-terminal (for trying and testing the bridge).
    EmulateBoard(crate::cmd::emulate_board::EmulateArgs),
    /// A long realtime run reported as a soak: memory of every process, samples lost,
    /// deadline misses (`soak.json`).
    Soak(crate::cmd::soak::SoakArgs),
    /// Record a set that something else started (systemd, a shell) until it stops or Ctrl-C.
    Record(crate::cmd::record::RecordArgs),
    /// Republish a running set beyond the box, decimated: Zenoh (binary or JSON samples,
    /// liveliness) and, with --ros2, ROS 2 JointState and diagnostics. Publishes only.
    ///
    /// Runs `hand-gateway` (installed beside `hand`) with these arguments: `hand gateway
    /// --help` is its help.
    #[command(disable_help_flag = true)]
    Gateway {
        /// The gateway's arguments (--prefix, --zenoh, --listen, --ros2, --rate, --json).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
        args: Vec<std::ffi::OsString>,
    },
    /// Install the six binaries and the deployment kit (systemd units, logind drop-in, limits,
    /// udev rule) on this machine.
    Install(crate::cmd::install::InstallArgs),
    /// Every controller variant on the same case, in-process: one table, JSON, CSV and
    /// overlaid figures; `--robustness` adds a table of errors on a set of wrong plants.
    Compare(crate::compare::CompareArgs),
    /// Latency benchmarks.
    Bench(crate::bench::BenchArgs),
    /// The echo side of `hand bench ipc` (started by it).
    #[command(hide = true)]
    BenchPeer(crate::bench::peer::PeerArgs),
    /// PNG figures of a run, written next to it.
    Plot {
        /// A run directory (with trajectory.csv).
        run_dir: PathBuf,
    },
    /// Live terminal front panel of a running process set.
    Monitor(crate::monitor::MonitorArgs),
}

/// Parse, run, report; returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let verbosity = process_cli::log::verbosity(cli.verbose, cli.quiet);
    crate::set_run::set_verbosity(verbosity);
    let _log = process_cli::init_logging("hand", verbosity);
    // Once, for every command (a command that polls the flag says so).
    if let Err(f) = crate::base::signal::install() {
        eprintln!("hand: error: {f}");
        return f.code();
    }
    match run(cli) {
        Ok(()) => 0,
        Err(f) => {
            eprintln!("hand: error: {f}");
            f.code()
        }
    }
}

pub fn run(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Command::Validate { config } => crate::cmd::validate::validate(&config),
        Command::Config(ConfigWhat::Schema) => crate::cmd::config::schema(),
        Command::Config(ConfigWhat::Show { config }) => crate::cmd::config::show(&config),
        Command::Sim(args) => crate::cmd::sim::sim(args),
        Command::Soak(args) => crate::cmd::soak::soak(args),
        Command::Record(args) => crate::cmd::record::record(args),
        Command::Gateway { args } => crate::cmd::gateway::gateway(args, cli.verbose, cli.quiet),
        Command::Install(args) => crate::cmd::install::install(&args),
        Command::Compare(args) => crate::compare::compare(&args),
        Command::Bench(b) => crate::cmd::bench::bench(b),
        Command::BenchPeer(a) => crate::bench::peer::run(&a).map_err(runtime),
        Command::Plot { run_dir } => crate::cmd::plot::plot(&run_dir),
        Command::Monitor(a) => crate::cmd::monitor::monitor(&a),
        Command::Run(a) => crate::cmd::run::run(a),
        Command::Servo(a) => crate::cmd::servo::servo(a),
        Command::Calibrate(a) => crate::cmd::calibrate::calibrate(a),
        Command::Identify(a) => crate::cmd::identify::identify(a),
        Command::EmulateBoard(a) => crate::cmd::emulate_board::emulate(a),
    }
}
