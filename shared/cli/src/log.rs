//! Logging: `tracing` events as `<process>: <message>` lines (warnings and errors marked) on
//! standard error, written by a background thread through a bounded, lossy queue, so that no
//! periodic loop or serial thread ever blocks on a full pipe or panics on a closed one. The
//! level is `RUST_LOG` when set, else info (`-q`: warn, `-v`: debug, `-vv`: trace).

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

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

/// A library's line that a process knows to be expected where it runs and not the user's to
/// act on: shown from `-v` (or with `RUST_LOG`), muted at the default and quiet levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Muted {
    /// The line's target (the library's module path) starts with this.
    pub target: &'static str,
    /// Its message starts with this.
    pub starts: &'static str,
    /// And contains this (empty: anything).
    pub contains: &'static str,
}

impl Muted {
    fn matches(&self, target: &str, message: &str) -> bool {
        target.starts_with(self.target)
            && message.starts_with(self.starts)
            && message.contains(self.contains)
    }
}

static MUTED: OnceLock<&'static [Muted]> = OnceLock::new();
/// Whether the level is a default one (no `RUST_LOG`, verbosity 0 or quiet).
static DEFAULT_LEVEL: AtomicBool = AtomicBool::new(true);

/// Mute these lines at the default levels from now on (once per process; a second call is
/// refused and returns false). Each line logged is then read for its message, so only a
/// process whose libraries log rarely (the gateway) mutes anything.
pub fn mute(lines: &'static [Muted]) -> bool {
    MUTED.set(lines).is_ok()
}

/// The message and, for a line that came through the `log` crate, its original target.
#[derive(Default)]
struct Text {
    message: String,
    log_target: Option<String>,
}

impl Visit for Text {
    fn record_str(&mut self, field: &Field, value: &str) {
        match field.name() {
            "message" => self.message = value.to_string(),
            "log.target" => self.log_target = Some(value.to_string()),
            _ => {}
        }
    }

    fn record_debug(&mut self, field: &Field, value: &dyn fmt::Debug) {
        if field.name() == "message" {
            self.message = format!("{value:?}");
        }
    }
}

/// Drops the [`mute`]d lines.
struct Muting;

impl<S: Subscriber> Layer<S> for Muting {
    fn event_enabled(&self, event: &Event<'_>, _: Context<'_, S>) -> bool {
        let Some(rules) = MUTED.get() else {
            return true;
        };
        if !DEFAULT_LEVEL.load(Ordering::Relaxed) {
            return true;
        }
        let mut text = Text::default();
        event.record(&mut text);
        let target = text
            .log_target
            .as_deref()
            .unwrap_or(event.metadata().target());
        !rules.iter().any(|m| m.matches(target, &text.message))
    }
}

/// Install the process's subscriber (once; a second call leaves the first in place) and set
/// iceoryx2's own level from `IOX2_LOG_LEVEL`, Error by default.
pub fn init_logging(process: &'static str, verbosity: i8) -> LogGuard {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let from_env = EnvFilter::try_from_default_env().ok();
    DEFAULT_LEVEL.store(from_env.is_none() && verbosity <= 0, Ordering::Relaxed);
    let filter = from_env.unwrap_or_else(|| EnvFilter::new(level(verbosity)));
    let (writer, guard) = lossy(std::io::stderr());
    let installed = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(writer)
        .event_format(Lines { process })
        .finish()
        .with(Muting)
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

    /// The lines written to a buffer by a subscriber with the muting layer.
    #[derive(Clone, Default)]
    struct Buffer(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

    impl std::io::Write for Buffer {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn muted_lines_go_at_the_default_level_and_nothing_else() {
        static RULES: &[Muted] = &[Muted {
            target: "lib::net",
            starts: "No locators for",
            contains: "list: []",
        }];
        assert!(mute(RULES));
        assert!(!mute(RULES), "muted once per process");
        let buf = Buffer::default();
        let out = buf.clone();
        let sub = tracing_subscriber::fmt()
            .with_writer(move || out.clone())
            .event_format(Lines { process: "test" })
            .finish()
            .with(Muting);
        let log_all = || {
            tracing::warn!(target: "lib::net::writer", "No locators for reader {{ list: [] }}");
            tracing::warn!(target: "lib::net::writer", "No locators for reader {{ list: [1] }}");
            tracing::warn!(target: "lib::other", "No locators for reader {{ list: [] }}");
            tracing::warn!(target: "lib::net", "something else {{ list: [] }}");
        };
        tracing::subscriber::with_default(sub, || {
            log_all();
            DEFAULT_LEVEL.store(false, Ordering::Relaxed);
            log_all();
            DEFAULT_LEVEL.store(true, Ordering::Relaxed);
        });
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        // At the default level the first line is muted; with -v (or RUST_LOG) all four show.
        assert_eq!(lines.len(), 3 + 4, "{text}");
        assert!(lines[0].ends_with("{ list: [1] }"), "{text}");
        assert!(
            lines[1].ends_with("No locators for reader { list: [] }"),
            "{text}"
        );
        assert!(lines[2].ends_with("something else { list: [] }"), "{text}");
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
