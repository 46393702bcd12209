//! systemd integration (`deploy/systemd`, `Type=notify`): a process tells systemd it is ready
//! once its services are open and its loop starts, and where the unit sets `WatchdogSec` a thread
//! feeds the watchdog every half period of it while the periodic loop turns. A loop that stops
//! turning (a hang) stops the pings, and systemd restarts the unit (`Restart=on-failure`).
//! Outside systemd (no `NOTIFY_SOCKET`) nothing is sent and no thread starts.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Once;
use std::time::Duration;

use sd_notify::NotifyState;

/// Turns of the periodic loops so far (one atomic add per wait: nothing else in the loop).
static BEAT: AtomicU64 = AtomicU64::new(0);
static READY: Once = Once::new();

/// The loop turned once more.
#[inline]
pub fn beat() {
    BEAT.fetch_add(1, Ordering::Relaxed);
}

/// Tell systemd this process is ready (once per process, before its loop) and start feeding the
/// watchdog if the unit asks for one; each outcome is logged.
pub fn ready(process: &str) {
    READY.call_once(|| {
        if std::env::var_os("NOTIFY_SOCKET").is_none() {
            return;
        }
        let status = format!("{process}: services open, periodic loop running");
        if let Err(e) =
            sd_notify::notify(false, &[NotifyState::Ready, NotifyState::Status(&status)])
        {
            tracing::warn!("cannot notify systemd (READY=1): {e}");
            return;
        }
        if let Some(usec) = watchdog_usec() {
            let every = Duration::from_micros(usec / 2);
            let spawned = std::thread::Builder::new()
                .name("watchdog".into())
                .spawn(move || feed(every));
            match spawned {
                Ok(_) => tracing::info!(
                    "systemd watchdog: {} s, fed every {:.3} s while the loop turns",
                    usec as f64 / 1e6,
                    every.as_secs_f64()
                ),
                Err(e) => tracing::warn!("cannot start the watchdog thread: {e}"),
            }
        }
    });
}

/// The watchdog period systemd asks for, as libsystemd's `sd_watchdog_enabled` reads it:
/// `WATCHDOG_USEC`, for this process unless `WATCHDOG_PID` names another (the `sd-notify`
/// crate also demands `WATCHDOG_PID`, which systemd always sets but a parent passing the
/// variables on to its children cannot).
fn watchdog_usec() -> Option<u64> {
    let usec: u64 = std::env::var("WATCHDOG_USEC").ok()?.parse().ok()?;
    let pid = std::env::var("WATCHDOG_PID").ok();
    let ours = pid.is_none_or(|p| p.parse::<u32>() == Ok(std::process::id()));
    (usec > 0 && ours).then_some(usec)
}

/// Ping every `every` while the loop has turned since the last ping.
fn feed(every: Duration) {
    let mut last = BEAT.load(Ordering::Relaxed);
    loop {
        std::thread::sleep(every);
        let now = BEAT.load(Ordering::Relaxed);
        if now != last {
            let _ = sd_notify::notify(false, &[NotifyState::Watchdog]);
        } else {
            tracing::warn!(
                "the periodic loop has not turned for {:.3} s: systemd's watchdog is not fed",
                every.as_secs_f64()
            );
        }
        last = now;
    }
}
