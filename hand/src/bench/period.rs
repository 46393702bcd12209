//! `hand bench step`'s whole period of the controller: what the controller does between a
//! reference's arrival and its command's publication besides the step, part by part, through
//! the project's own iceoryx2 ports in one process (the set's transport without the other
//! processes: hot caches, one core, no wake-up). The parts, in the controller loop's order:
//! receive the reference, receive and check the newest state, the step (the control law alone
//! with `predicted`), publish the command. The gains of the next period are computed after
//! each period, untimed, as the controller does while it waits.

use anyhow::{anyhow, Result};
use shared::check::{self, Limits};
use shared::clock::monotonic_ns;
use shared::config::{Config, Schedule, Wake};
use shared::ipc::{self, Bus, Inlet, Outlet, Stream};
use shared::msg::{CommandSample, ReferenceSample, StateSample};

use controller::Controller;

use super::step::{workload, PartTime, Times};

/// The parts of a period, in order.
const PARTS: [&str; 4] = [
    "receive reference",
    "receive state",
    "step",
    "publish command",
];

/// Histograms of nanoseconds per part and of the period.
fn histograms() -> Result<Vec<hdrhistogram::Histogram<u64>>> {
    (0..=PARTS.len())
        .map(|_| hdrhistogram::Histogram::new_with_bounds(1, 1_000_000_000, 3).map_err(Into::into))
        .collect()
}

/// The ports of one controller and of its peers, on a prefix of this process's own.
struct Ports {
    ref_out: Outlet<ReferenceSample>,
    state_out: Outlet<StateSample>,
    refs: Inlet<ReferenceSample>,
    states: Inlet<StateSample>,
    cmd_out: Outlet<CommandSample>,
    cmd_in: Inlet<CommandSample>,
}

fn open(cfg: &Config) -> Result<(ipc::SvcNode, Ports)> {
    let bus = Bus {
        prefix: format!("hand-bench-period-{}", std::process::id()),
        lossless: false,
        ..Bus::of(cfg)
    };
    let (node, _) = ipc::named_node(&format!("{}/controller", bus.prefix))?;
    let mut ports = Ports {
        ref_out: Outlet::open(&node, &bus, Stream::Reference)?,
        state_out: Outlet::open(&node, &bus, Stream::State)?,
        refs: Inlet::open_for(
            &node,
            &bus,
            Stream::Reference,
            ipc::IN_ORDER_BUFFER,
            Wake::Hybrid,
        )?,
        states: Inlet::open_for(
            &node,
            &bus,
            Stream::State,
            ipc::IN_ORDER_BUFFER,
            Wake::Hybrid,
        )?,
        cmd_out: Outlet::open(&node, &bus, Stream::Command)?,
        cmd_in: Inlet::open_for(&node, &bus, Stream::Command, 1, Wake::Hybrid)?,
    };
    ports.refs.connect()?;
    ports.states.connect()?;
    ports.cmd_in.connect()?;
    ports.ref_out.connect()?;
    ports.state_out.connect()?;
    ports.cmd_out.connect()?;
    Ok((node, ports))
}

/// The controller's period through its ports for `periods` periods of `cfg`'s run with the
/// `predicted` schedule: per part and in all, median and 99th percentile.
pub fn profile(cfg: &Config, periods: usize) -> Result<Vec<PartTime>> {
    let mut cfg = cfg.clone();
    cfg.prediction.schedule = Schedule::Predicted;
    let (rows, samples) = workload(&cfg, None, periods)?;
    let (_node, mut p) = open(&cfg)?;
    let mut c = Controller::new(&cfg);
    let limits = Limits::of(&cfg.finger);
    let mut hs = histograms()?;
    let n = cfg.joints() as u32;
    let period_ns = (cfg.period * 1e9).round() as u64;
    for (row, r) in rows.iter().zip(&samples) {
        p.ref_out.publish(|s| *s = **r)?;
        p.state_out.publish(|s| {
            (s.k, s.t, s.joints, s.q, s.qd) = (r.k, r.t, n, row.q, row.qd);
        })?;
        let t0 = monotonic_ns();
        let sample = p
            .refs
            .oldest_fresh(|r| controller::overdue(r, period_ns))?
            .ok_or_else(|| anyhow!("no reference"))?;
        let t1 = monotonic_ns();
        let state = p.states.oldest()?.ok_or_else(|| anyhow!("no state"))?;
        let x = *state.payload();
        check::state(&x, &limits).map_err(|f| anyhow!("state: {}", f.describe()))?;
        drop(state);
        let t2 = monotonic_ns();
        let out = c.step(sample.payload(), &x.q, &x.qd);
        let t3 = monotonic_ns();
        p.cmd_out.publish(|cmd| {
            (cmd.k, cmd.t, cmd.joints, cmd.flags, cmd.tau) = (r.k, r.t, n, out.flags, out.tau);
            cmd.origin_ns = sample.user_header().published_ns;
            cmd.received_ns = t0;
        })?;
        let t4 = monotonic_ns();
        if let Some(e) = out.error {
            return Err(anyhow!("{}: step failed at t = {} s: {e}", cfg.name, r.t));
        }
        for (h, ns) in hs
            .iter_mut()
            .zip([t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0])
        {
            h.saturating_record(ns.max(1));
        }
        let _rejected = c.ahead(sample.payload(), &x.q, &x.qd, &out.tau);
        drop(sample);
        let _ = p.cmd_in.newest()?;
        // As the controller's loop does once the period is closed.
        p.cmd_out.loan_ahead();
    }
    let mut parts: Vec<PartTime> = PARTS
        .iter()
        .zip(&hs)
        .map(|(n, h)| Times::time(h, n))
        .collect();
    parts.push(Times::time(&hs[PARTS.len()], "period"));
    Ok(parts)
}
