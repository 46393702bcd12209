//! `hand`: the operator's command line. All logic lives in the library modules.

use std::sync::atomic::{AtomicBool, Ordering};

/// A print to a closed standard output or error (`hand validate F | head -1`) panicked.
static CLOSED_OUTPUT: AtomicBool = AtomicBool::new(false);

fn main() {
    // A closed output is the reader's choice, not a bug: no backtrace, the set still stopped
    // by unwinding, exit 1. Any other panic is reported as before (exit 101).
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to std") {
            CLOSED_OUTPUT.store(true, Ordering::SeqCst);
        } else {
            default(info);
        }
    }));
    let code = match std::panic::catch_unwind(hand::cli::main) {
        Ok(code) => code,
        Err(_) if CLOSED_OUTPUT.load(Ordering::SeqCst) => 1,
        Err(_) => 101,
    };
    std::process::exit(code);
}
