//! The process's iceoryx2 node: pinned configuration, signal handling left to `ctrlc`, dead
//! nodes reclaimed, and a watchdog on its creation.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use super::{Bus, IpcError, Svc};

/// iceoryx2's configuration, pinned to its built-in defaults: never read from a
/// `config/iceoryx2.toml` in the working directory (or the user's or system's iceoryx2
/// configuration), which would silently move the root path and the shared-memory prefix away
/// from the other processes of the set.
pub fn pinned_config() -> &'static iceoryx2::config::Config {
    static PINNED: std::sync::OnceLock<iceoryx2::config::Config> = std::sync::OnceLock::new();
    PINNED.get_or_init(iceoryx2::config::Config::default)
}

/// The process's node, named `<prefix>/<process>`: signal handling disabled (ctrlc owns
/// SIGINT/SIGTERM), and resources of dead nodes reclaimed at creation. Returns the node and how
/// many dead nodes were cleaned up.
pub fn node(bus: &Bus, process: crate::config::ProcessKind) -> Result<(Node<Svc>, u64), IpcError> {
    named_node(&format!("{}/{}", bus.prefix, process.name()))
}

/// How long a node's creation may take before the process gives up on iceoryx2's management
/// segment (set once at start from `ipc.peer_timeout`).
static NODE_TIMEOUT_MS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(5_000);

/// Give up on iceoryx2 after `timeout` when a node cannot be created (see [`named_node`]).
pub fn set_node_timeout(timeout: Duration) {
    NODE_TIMEOUT_MS.store(
        timeout.as_millis().min(u64::MAX as u128) as u64,
        std::sync::atomic::Ordering::Relaxed,
    );
}

/// Run `create`; if it has not returned within the node timeout, iceoryx2's management
/// segment is unusable (iceoryx2 retries such a segment forever): say so and exit 1.
pub fn within_node_timeout<T>(name: &str, create: impl FnOnce() -> T) -> T {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let done = Arc::new(AtomicBool::new(false));
    let (flag, node) = (done.clone(), name.to_string());
    let limit = Duration::from_millis(NODE_TIMEOUT_MS.load(Ordering::Relaxed));
    let watchdog = std::thread::Builder::new()
        .name("iox2-watchdog".into())
        .spawn(move || {
            let start = Instant::now();
            while !flag.load(Ordering::Acquire) {
                if start.elapsed() > limit {
                    eprintln!(
                        "error: creating the iceoryx2 node `{node}` did not finish within {:.1} s: iceoryx2's management segment ({}iceoryx2_…_global_mgmt under /dev/shm, state under /tmp/iceoryx2) is unusable, e.g. truncated by another local user; stop every iceoryx2 process, remove those files and start again (docs/commands.md, iceoryx2's shared memory)",
                        limit.as_secs_f64(),
                        pinned_config().global.prefix.as_str()
                    );
                    std::process::exit(1);
                }
                std::thread::park_timeout(Duration::from_millis(20));
            }
        });
    let out = create();
    done.store(true, Ordering::Release);
    if let Ok(w) = watchdog {
        w.thread().unpark();
        let _ = w.join();
    }
    out
}

/// A node of any name (the recorder, the monitor, the benchmarks).
pub fn named_node(name: &str) -> Result<(Node<Svc>, u64), IpcError> {
    // iceoryx2 logs a warning when it runs on its built-in defaults; that is intended here.
    set_log_level_from_env_or(LogLevel::Error);
    let err = |source: Box<dyn std::error::Error + Send + Sync>| IpcError::Node {
        node: name.to_string(),
        source,
    };
    let node_name = NodeName::new(name).map_err(|e| err(Box::new(e)))?;
    let node = within_node_timeout(name, || {
        NodeBuilder::new()
            .config(pinned_config())
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
    })
    .map_err(|e| err(Box::new(e)))?;
    let cleaned = node.try_cleanup_dead_nodes();
    Ok((node, cleaned.cleanups))
}
