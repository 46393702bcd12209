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

fn main() {
    let args = Args::parse();
    std::process::exit(process_cli::run_named(
        "hand-gateway",
        args.log.verbosity(),
        |stop| gateway::run(&args.gateway, stop),
    ));
}
