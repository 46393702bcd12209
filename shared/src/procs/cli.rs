//! The command line shared by the process binaries, and their signal handling: `ctrlc` owns
//! SIGINT and SIGTERM (iceoryx2's own handlers are disabled on every node) and sets a stop flag
//! the loops poll.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::Parser;

use super::{ProcArgs, ProcError};
use crate::config::{Mode, Wake};

#[derive(Debug, Parser)]
struct Args {
    /// The run's TOML configuration.
    #[arg(long)]
    config: PathBuf,
    /// Service name prefix (overrides `ipc.prefix`).
    #[arg(long)]
    prefix: Option<String>,
    /// lockstep | realtime (overrides `ipc.mode`).
    #[arg(long)]
    mode: Option<Mode>,
    /// event | spin (overrides `ipc.wake`).
    #[arg(long)]
    wake: Option<Wake>,
    /// Seconds to wait for the stop request after the last period.
    #[arg(long, default_value_t = 10.0)]
    linger: f64,
    /// Serial port of the servo board (servo-bridge; overrides `servo.port`).
    #[arg(long)]
    port: Option<String>,
}

/// Parse arguments, install the signal handler, run, and map the outcome to an exit code.
pub fn main(name: &'static str, run: fn(&ProcArgs, &AtomicBool) -> Result<(), ProcError>) -> i32 {
    let about = format!("{name}: one process of the hand controller set (see `hand sim`)");
    let cmd = <Args as clap::CommandFactory>::command()
        .name(name)
        .about(about);
    let args = match cmd
        .try_get_matches()
        .and_then(|m| <Args as clap::FromArgMatches>::from_arg_matches(&m))
    {
        Ok(a) => a,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    if let Err(e) = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst)) {
        eprintln!("{name}: error: cannot install the signal handler: {e}");
        return 1;
    }
    let pargs = ProcArgs {
        config: args.config,
        prefix: args.prefix,
        mode: args.mode,
        wake: args.wake,
        linger: args.linger,
        port: args.port,
    };
    match run(&pargs, &stop) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("{name}: error: {e}");
            e.exit_code()
        }
    }
}
