//! Ctrl-C and SIGTERM, for every command. The handler is installed once, before any command
//! runs ([`install`]). A command that polls [`interrupted`] (it has a recording to keep or a
//! terminal to restore) says so with [`polled`]; for any other a signal ends `hand` at once with
//! exit 130, as the default disposition would, less abruptly.

use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;

use super::failure::{runtime, Failure};

static STOP: AtomicBool = AtomicBool::new(false);
static POLLED: AtomicBool = AtomicBool::new(false);
static HANDLER: std::sync::Once = std::sync::Once::new();

/// Install the handler (once; later calls do nothing).
pub fn install() -> Result<(), Failure> {
    let mut result = Ok(());
    HANDLER.call_once(|| {
        result = ctrlc::set_handler(|| {
            STOP.store(true, Ordering::SeqCst);
            if !POLLED.load(Ordering::SeqCst) {
                std::process::exit(130);
            }
        })
        .context("installing the signal handler")
        .map_err(runtime);
    });
    result
}

/// This command polls [`interrupted`] from now on: a signal sets the flag and no longer ends
/// `hand` at once. Installs the handler if need be.
pub fn polled() -> Result<(), Failure> {
    POLLED.store(true, Ordering::SeqCst);
    install()
}

/// True once Ctrl-C or SIGTERM has been received.
pub fn interrupted() -> bool {
    STOP.load(Ordering::SeqCst)
}
