//! Logging: `tracing` events as `<process>: <message>` lines (warnings and errors marked) on
//! standard error, written by a background thread through a bounded, lossy queue, so that no
//! periodic loop or serial thread ever blocks on a full pipe or panics on a closed one. The
//! level is `RUST_LOG` when set, else info (`-q`: warn, `-v`: debug, `-vv`: trace).

use std::fmt;

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::EnvFilter;

/// Keeps the log writer alive; dropping it flushes what is queued.
pub type LogGuard = Option<tracing_appender::non_blocking::WorkerGuard>;

/// The verbosity of `-v` (count) and `-q`: −1 quiet, 0 normal, 1 debug, 2 trace.
pub fn verbosity(verbose: u8, quiet: bool) -> i8 {
    if quiet {
        -1
    } else {
        verbose.min(2) as i8
    }
}

/// The default filter of a verbosity: the libraries of the gateway and the remote views (the
/// Zenoh engine, the DDS stack and its ROS 2 layer) one step quieter, their session lines not
/// being ours (`-v` shows their info, `-vv` everything). Two of their warnings are not a
/// user's to act on and show from `-v` only: the DDS stack's for every datagram over 1500
/// bytes, and ros2-client's for a `ROS_DISTRO` not set (a mismatch is an error, always shown).
fn level(verbosity: i8) -> &'static str {
    match verbosity {
        ..=-1 => "warn,rustdds::network::udp_sender=error,ros2_client::distributions=error",
        0 => "info,zenoh=warn,rustdds=warn,ros2_client=warn,rustdds::network::udp_sender=error,ros2_client::distributions=error",
        1 => "debug,zenoh=info,rustdds=info,ros2_client=info",
        _ => "trace",
    }
}

struct Lines {
    process: &'static str,
}

impl<S, N> FormatEvent<S, N> for Lines
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut w: Writer<'_>,
        event: &Event<'_>,
    ) -> fmt::Result {
        write!(w, "{}: ", self.process)?;
        match *event.metadata().level() {
            Level::ERROR => write!(w, "error: ")?,
            Level::WARN => write!(w, "warning: ")?,
            _ => {}
        }
        ctx.field_format().format_fields(w.by_ref(), event)?;
        writeln!(w)
    }
}

/// A writer that hands lines to a background thread through a bounded queue and drops them
/// when the queue is full: the caller never waits for `out`.
fn lossy<W: std::io::Write + Send + 'static>(
    out: W,
) -> (
    tracing_appender::non_blocking::NonBlocking,
    tracing_appender::non_blocking::WorkerGuard,
) {
    tracing_appender::non_blocking::NonBlockingBuilder::default()
        .lossy(true)
        .buffered_lines_limit(4096)
        .finish(out)
}

/// Install the process's subscriber (once; a second call leaves the first in place) and set
/// iceoryx2's own level from `IOX2_LOG_LEVEL`, Error by default.
pub fn init_logging(process: &'static str, verbosity: i8) -> LogGuard {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level(verbosity)));
    let (writer, guard) = lossy(std::io::stderr());
    let installed = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(writer)
        .event_format(Lines { process })
        .try_init()
        .is_ok();
    installed.then_some(guard)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pipe: (read end, write end).
    fn pipe() -> (std::fs::File, std::fs::File) {
        let (r, w) = std::io::pipe().unwrap();
        (
            std::fs::File::from(std::os::fd::OwnedFd::from(r)),
            std::fs::File::from(std::os::fd::OwnedFd::from(w)),
        )
    }

    /// Log `lines` lines through the lossy writer into `out` on a thread; whether that thread
    /// finished within a minute (a blocking writer on a full pipe never would).
    fn flood(out: std::fs::File, lines: usize) -> bool {
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let (writer, guard) = lossy(out);
            let sub = tracing_subscriber::fmt()
                .with_writer(writer)
                .event_format(Lines { process: "test" })
                .finish();
            tracing::subscriber::with_default(sub, || {
                for i in 0..lines {
                    tracing::info!("line {i} of a flood that no one reads");
                }
            });
            // The loop is done; the worker may still be stuck on the pipe, and is left there.
            let _ = done_tx.send(());
            std::mem::forget(guard);
        });
        done_rx
            .recv_timeout(std::time::Duration::from_secs(60))
            .is_ok()
    }

    #[test]
    fn a_full_or_closed_standard_error_never_blocks_or_panics_the_logger() {
        // A pipe nobody reads fills after 64 KiB; 200,000 lines are about 10 MB.
        let (_unread, w) = pipe();
        assert!(flood(w, 200_000), "logging blocked on a full pipe");
        // A pipe whose reader is gone: writes fail (EPIPE), nothing panics.
        let (r, w) = pipe();
        drop(r);
        assert!(flood(w, 10_000), "logging blocked or died on a closed pipe");
    }

    #[test]
    fn verbosity_levels() {
        assert!(level(verbosity(0, true)).starts_with("warn,"));
        assert!(level(verbosity(0, false)).starts_with("info,zenoh=warn,rustdds=warn,"));
        assert!(level(verbosity(1, false)).starts_with("debug,zenoh=info,rustdds=info,"));
        assert_eq!(level(verbosity(5, false)), "trace");
        // Every directive parses.
        for v in [-1, 0, 1, 2] {
            EnvFilter::try_new(level(v)).unwrap();
        }
    }
}
