//! Exit-code discipline: 0 success, 2 bad usage or configuration, 1 runtime failure, 130 a
//! run stopped by Ctrl-C or SIGTERM (128 + SIGINT, the shell's convention).

use std::fmt;

/// A failed command and the exit code it maps to.
#[derive(Debug)]
pub enum Failure {
    /// Bad usage or configuration: exit 2.
    Usage(anyhow::Error),
    /// Something failed while running: exit 1.
    Runtime(anyhow::Error),
    /// Stopped by Ctrl-C or SIGTERM: exit 130.
    Interrupted(anyhow::Error),
}

impl Failure {
    pub fn code(&self) -> i32 {
        match self {
            Failure::Usage(_) => 2,
            Failure::Runtime(_) => 1,
            Failure::Interrupted(_) => 130,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Usage(e) | Failure::Runtime(e) | Failure::Interrupted(e) => {
                write!(f, "{e:#}")
            }
        }
    }
}

/// Mark an error as a usage/configuration error.
/// What `--zenoh` says in a `hand` built without its viewers over Zenoh.
#[cfg(not(feature = "zenoh"))]
pub const WITHOUT_ZENOH: &str = "this hand was built without its Zenoh viewers (feature `zenoh`): rebuild it with `cargo build --release --features hand/zenoh`";

pub fn usage<E: Into<anyhow::Error>>(e: E) -> Failure {
    Failure::Usage(e.into())
}

/// Mark an error as a runtime failure.
pub fn runtime<E: Into<anyhow::Error>>(e: E) -> Failure {
    Failure::Runtime(e.into())
}
