//! `hand-gateway --prefix P [--zenoh CONFIG] [--ros2] [--rate HZ]` (or `hand gateway …`):
//! republish a running set's streams beyond the box, decimated, without ever being in its control path. One thread
//! drains the set's shared memory into a bounded ring ([`tap`]); another puts what it takes on
//! Zenoh ([`zenoh_out`]) and, with `--ros2`, on ROS 2 topics ([`ros_out`]). The gateway only
//! publishes: it accepts nothing from the network and writes nothing into the set.

mod decimate;
mod loopback;
mod peers;
pub mod ros_env;
mod ros_out;
mod tap;
mod zenoh_out;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::Args;
use shared::process::ProcError;
use tap::{Counts, Item, Taps};

#[derive(Debug, Args)]
pub struct GatewayArgs {
    /// Service prefix of the set to republish (every finger under it).
    #[arg(long, default_value = "hand")]
    pub prefix: String,
    /// A Zenoh configuration file (JSON5) for the gateway's session, taken as it is (see
    /// configs/zenoh-gateway-tls.json5); without it the gateway is a peer listening on --listen
    /// with scouting off and an access-control list that takes no put or token from others.
    #[arg(long, conflicts_with = "listen")]
    pub zenoh: Option<PathBuf>,
    /// Where the default configuration listens (a Zenoh endpoint, PROTOCOL/HOST:PORT).
    #[arg(long, default_value = record::keys::DEFAULT_LISTEN)]
    pub listen: String,
    /// Also publish ROS 2 topics (JointState per finger, diagnostics) through DDS.
    #[arg(long)]
    pub ros2: bool,
    /// ROS 2 domain id, 0 to 232 (default: `ROS_DOMAIN_ID`, else 0). DDS stays on this host
    /// unless `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET` asks for the network or `ROS_STATIC_PEERS`
    /// names peers (docs/gateway.md).
    #[arg(long)]
    pub ros2_domain: Option<u16>,
    /// reliable (ROS 2's default profile: every reader matches, what a reliable one missed is
    /// sent again) | sensor (its sensor-data profile: best effort, the least traffic, only
    /// best-effort readers match).
    #[arg(long, value_enum, default_value = "reliable")]
    pub ros2_qos: ros_env::RosQos,
    /// Samples per second and stream, in the set's own time (0 for every sample), 0 to 10000.
    #[arg(long, default_value_t = 100)]
    pub rate: u32,
    /// Put JSON objects (the CSV columns by name) instead of the binary layout.
    #[arg(long)]
    pub json: bool,
}

/// Kept samples waiting for the network side.
const RING: usize = 4096;

fn check(args: &GatewayArgs) -> Result<(), ProcError> {
    let origin = Path::new("the command line");
    shared::config::check_name(origin, "--prefix", &args.prefix)?;
    let usage = |m: String| Err(ProcError::Usage(m));
    if args.rate > 10_000 {
        return usage(format!(
            "--rate must be 0 (every sample) to 10000 Hz, got {}",
            args.rate
        ));
    }
    if let Some(p) = &args.zenoh {
        if !p.is_file() {
            return usage(format!(
                "--zenoh {}: no such file (a Zenoh JSON5 configuration)",
                p.display()
            ));
        }
    }
    Ok(())
}

/// A run-time failure with its causes.
fn runtime(e: anyhow::Error) -> ProcError {
    ProcError::Runtime(format!("{e:#}"))
}

/// Republish until `stop` is set (SIGINT, SIGTERM) or the publishing side fails; tells systemd
/// it is ready once both sides are open, and prints a line at the start and the counts at the
/// end.
pub fn run(args: &GatewayArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    check(args)?;
    let (config, warning) = record::keys::gateway_config(args.zenoh.as_deref(), &args.listen)
        .map_err(|e| ProcError::Usage(format!("{e:#}")))?;
    if let Some(w) = warning {
        tracing::warn!("{w}");
    }
    let ros_settings = match args.ros2 {
        true => Some(
            ros_env::resolve(args.ros2_domain, args.ros2_qos, |k| std::env::var(k).ok())
                .map_err(ProcError::Usage)?,
        ),
        false => None,
    };
    if let Some(s) = &ros_settings {
        s.supported().map_err(ProcError::Usage)?;
    }
    let zenoh =
        zenoh_out::ZenohOut::open(config, &args.prefix, args.rate, args.json).map_err(runtime)?;
    let ros = match &ros_settings {
        Some(s) => Some(ros_out::RosOut::open(&args.prefix, s).map_err(runtime)?),
        None => None,
    };
    let mut taps = Taps::new(&args.prefix, args.rate).map_err(runtime)?;
    println!(
        "gateway: republishing {}/… at {} on Zenoh hand/{}/… (listening on {}){}",
        args.prefix,
        rate_text(args.rate),
        args.prefix,
        zenoh.listen,
        match (
            &ros_settings,
            ros.as_ref().and_then(|r| r.sockets.as_deref())
        ) {
            (Some(s), None) => format!(" and ROS 2 ({})", s.describe()),
            (Some(s), Some(n)) => format!(" and ROS 2 ({}; {n})", s.describe()),
            (None, _) => String::new(),
        }
    );
    let (mut tx, rx) = rtrb::RingBuffer::<Item>::new(RING);
    let done = Arc::new(AtomicBool::new(false));
    let publisher = {
        let done = done.clone();
        std::thread::Builder::new()
            .name("gateway-out".into())
            .spawn(move || publish(rx, zenoh, ros, &done))
            .map_err(|e| ProcError::Runtime(format!("starting the publishing thread: {e}")))?
    };
    shared::process::sd::ready("hand-gateway");
    let drained = drain(&mut taps, &mut tx, stop, &publisher);
    let _ = tx.push(Item::Counts(taps.counts));
    done.store(true, Ordering::Release);
    let out = publisher
        .join()
        .map_err(|_| ProcError::Runtime("the gateway's publishing thread panicked".into()))?;
    let (zenoh_n, ros_n) = out.map_err(runtime)?;
    drained.map_err(runtime)?;
    summary(&taps.counts, zenoh_n, ros_n);
    Ok(())
}

/// The shared-memory side's loop: drain the set every millisecond into the ring, with the
/// counts once a second, until told to stop or the publishing side has ended.
fn drain(
    taps: &mut Taps,
    tx: &mut rtrb::Producer<Item>,
    stop: &AtomicBool,
    publisher: &std::thread::JoinHandle<anyhow::Result<(u64, (u64, u64))>>,
) -> anyhow::Result<()> {
    let mut last_counts = Instant::now();
    loop {
        if stop.load(Ordering::SeqCst) || publisher.is_finished() {
            return Ok(());
        }
        taps.poll(&mut |item| tx.push(item).is_ok())?;
        if last_counts.elapsed() >= Duration::from_secs(1) {
            last_counts = Instant::now();
            let _ = tx.push(Item::Counts(taps.counts));
        }
        shared::process::sd::beat();
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// CLOCK_REALTIME − CLOCK_MONOTONIC (ns) now: a sample's monotonic stamp (`published_ns`) plus
/// this is its wall-clock time (ns since the Unix epoch). Taken once at the start; the status
/// message carries it, and the ROS 2 headers are stamped with it.
pub(crate) fn wall_anchor_ns() -> i64 {
    let wall = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64);
    wall - shared::clock::monotonic_ns() as i64
}

fn rate_text(rate: u32) -> String {
    match rate {
        0 => "every sample".into(),
        r => format!("{r} Hz"),
    }
}

fn summary(c: &Counts, zenoh: u64, (ros, ros_failed): (u64, u64)) {
    println!(
        "gateway: done: {} samples received ({} lost to a full buffer), {} kept by decimation ({} dropped: the network side stayed behind), {} Zenoh messages, {} ROS 2 messages ({} publishes failed: a reliable reader stayed behind)",
        c.received, c.lost, c.kept, c.dropped, zenoh, ros, ros_failed
    );
}

/// The publishing thread: take items until told to stop and the ring is empty. Returns the
/// messages put on Zenoh, and on ROS 2 with the publishes that failed.
fn publish(
    mut rx: rtrb::Consumer<Item>,
    mut zenoh: zenoh_out::ZenohOut,
    mut ros: Option<ros_out::RosOut>,
    stop: &AtomicBool,
) -> anyhow::Result<(u64, (u64, u64))> {
    let mut dropped = 0;
    let anchor = wall_anchor_ns();
    loop {
        let mut took = false;
        while let Ok(item) = rx.pop() {
            took = true;
            match item {
                Item::Finger { slot, name } => {
                    zenoh.finger(slot, &name);
                    if let Some(r) = ros.as_mut() {
                        r.finger(slot, &name)?;
                    }
                }
                Item::Record { slot, joints, row } => {
                    zenoh.row(slot, joints, &row)?;
                    if let Some(r) = ros.as_mut() {
                        r.row(slot, joints, &row);
                    }
                }
                Item::Alive { slot, mask } => zenoh.alive(slot, mask)?,
                Item::Gone { slot } => {
                    zenoh.gone(slot);
                    if let Some(r) = ros.as_mut() {
                        r.gone(slot);
                    }
                }
                Item::Counts(c) => {
                    dropped = c.dropped;
                    let status = serde_json::json!({
                        "counts": c,
                        "zenoh_messages": zenoh.published,
                        "zenoh_failed": zenoh.failed,
                        "ros2_messages": ros.as_ref().map_or(0, |r| r.published),
                        "ros2_failed": ros.as_ref().map_or(0, |r| r.failed),
                        "wall_clock_minus_monotonic_ns": anchor,
                    });
                    zenoh.status(&status)?;
                }
            }
        }
        if let Some(r) = ros.as_mut() {
            r.tick(dropped);
        }
        if !took {
            if stop.load(Ordering::Acquire) {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    Ok((
        zenoh.published,
        ros.as_ref().map_or((0, 0), |r| (r.published, r.failed)),
    ))
}
