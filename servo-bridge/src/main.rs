//! servo-bridge: drives real servos from the controller's commands through a digital twin.

use clap::Parser;

/// servo-bridge: the servo board's side of the hand controller set (normally started by
/// `hand run`).
#[derive(Debug, Parser)]
#[command(name = "servo-bridge", version)]
struct Args {
    #[command(flatten)]
    common: process_cli::CommonArgs,
    /// Serial port of the servo board (overrides `servo.port`).
    #[arg(long)]
    port: Option<String>,
    /// Start FINGER's twin from this state instead of the configuration's initial one
    /// (FINGER=q1,q2,…/qd1,qd2,…, rad and rad/s; `hand` passes it to a restarted bridge).
    #[arg(long, value_name = "FINGER=Q/QD")]
    resume: Vec<shared::process::Resume>,
}

fn main() {
    let args = Args::parse();
    let mut pargs = args.common.into_proc_args();
    pargs.port = args.port;
    pargs.resume = args.resume;
    std::process::exit(process_cli::run(
        shared::process::ProcessKind::ServoBridge,
        &pargs,
        servo_bridge::run,
    ));
}
