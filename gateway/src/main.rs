//! hand-gateway: a set's streams republished on Zenoh and ROS 2 (see the library).

use clap::Parser;

/// hand-gateway: republish a running set's streams on Zenoh (and ROS 2 with --ros2),
/// decimated, never in its control path (also started as `hand gateway`).
#[derive(Debug, Parser)]
#[command(name = "hand-gateway", version)]
struct Args {
    #[command(flatten)]
    gateway: gateway::GatewayArgs,
    #[command(flatten)]
    log: process_cli::LogArgs,
}

/// The exit code of a gateway stopped by SIGINT or SIGTERM, as a shell reports a command
/// Ctrl-C ended (its systemd unit counts it a success: `SuccessExitStatus=130`).
const STOPPED: i32 = 130;

fn main() {
    let args = Args::parse();
    let mut stopped = false;
    let code = process_cli::run_named("hand-gateway", args.log.verbosity(), |stop| {
        let outcome = gateway::run(&args.gateway, stop);
        stopped = stop.load(std::sync::atomic::Ordering::SeqCst);
        outcome
    });
    std::process::exit(match (code, stopped) {
        (0, true) => STOPPED,
        _ => code,
    });
}
