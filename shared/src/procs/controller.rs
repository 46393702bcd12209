//! controller: on every reference sample, one finite-horizon SDRE step at the newest state.

use std::sync::atomic::AtomicBool;

use crate::clock::monotonic_ns;
use crate::config::Mode;
use crate::ipc::{self, Inlet, Outlet, Stream};
use crate::model::MAX_JOINTS;
use crate::msg::{flags, CommandSample, ReferenceSample, StateSample};
use crate::sdre::{AnyTracker, StepInput};

use super::wake::Waker;
use super::{linger, setup, stopped, wait_for_publishers, LoopGuard, ProcArgs, ProcError};

/// The newest state the controller knows.
#[derive(Clone, Copy)]
struct Known {
    k: u64,
    seq: u64,
    q: [f64; MAX_JOINTS],
    qd: [f64; MAX_JOINTS],
}

fn refresh(states: &mut Inlet<StateSample>, known: &mut Option<Known>) -> Result<(), ProcError> {
    if let Some(s) = states.newest()? {
        let p = s.payload();
        *known = Some(Known {
            k: p.k,
            seq: s.user_header().seq,
            q: p.q,
            qd: p.qd,
        });
    }
    Ok(())
}

/// Run the controller until the last period's command is sent (then linger) or `stop` is set.
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    let (cfg, bus) = setup("controller", args)?;
    let (node, cleaned) = ipc::node("controller")?;
    let mut references = Inlet::<ReferenceSample>::open(&node, &bus, Stream::Reference, 1)?;
    let mut states = Inlet::<StateSample>::open(&node, &bus, Stream::State, 1)?;
    let mut commands = Outlet::<CommandSample>::open(&node, &bus, Stream::Command)?;
    eprintln!(
        "controller: {} finger, variant {}, {} mode, services {}/{}/…; reclaimed {cleaned} dead node(s)",
        cfg.finger_name,
        cfg.variant.name(),
        cfg.mode.name(),
        bus.prefix,
        bus.finger
    );
    let (rn, sn) = (references.name().to_string(), states.name().to_string());
    wait_for_publishers(
        &[
            (
                rn.as_str(),
                "is reference-gen running with the same prefix?",
                &|| references.publishers(),
            ),
            (
                sn.as_str(),
                "is plant-sim (or servo-bridge) running with the same prefix?",
                &|| states.publishers(),
            ),
        ],
        &cfg,
        stop,
    )?;
    let n = cfg.joints();
    let period_ns = (cfg.period * 1e9) as u64;
    let mut tracker = AnyTracker::new(&cfg.finger, &cfg.weights, cfg.variant, cfg.duration);
    let mut known: Option<Known> = None;
    let mut last_tau = [0.0; MAX_JOINTS];
    let mut misses = 0u64;
    let mut failures = 0u64;
    let mut waker = Waker::new(&cfg);
    let guard = LoopGuard::enter();
    loop {
        if stopped(stop) {
            return Ok(());
        }
        waker.wait(&references)?;
        let Some(sample) = references.newest()? else {
            if stopped(stop) {
                return Ok(());
            }
            if references.publishers() == 0 {
                return Err(ProcError::Runtime(format!(
                    "controller: reference-gen left `{rn}` before the run ended"
                )));
            }
            continue;
        };
        let received_ns = monotonic_ns();
        let rstamp = *sample.user_header();
        let r: &ReferenceSample = sample.payload();
        refresh(&mut states, &mut known)?;
        if cfg.mode == Mode::Lockstep {
            // The state of this period was published before its reference; wait if it is not
            // here yet.
            while known.is_none_or(|s| s.k < r.k) {
                if stopped(stop) {
                    return Ok(());
                }
                waker.wait(&states)?;
                refresh(&mut states, &mut known)?;
            }
        }
        let Some(x) = known else {
            continue; // realtime: no state yet, skip this reference
        };
        let points = (r.points as usize).min(r.preview.len());
        let input = StepInput {
            t: r.t,
            q: &x.q[..n],
            qd: &x.qd[..n],
            z: &r.preview[0],
            z_final: &r.z_final,
            preview: &r.preview[..points],
            spacing: r.spacing,
        };
        let (tau, diag, mut fl) = match tracker.step(&input) {
            Ok(out) => {
                last_tau = out.tau;
                (out.tau, out.diagnostics, 0)
            }
            Err(e) => {
                failures += 1;
                if failures == 1 {
                    eprintln!(
                        "controller: step failed at t = {} s: {e} (holding the last torques)",
                        r.t
                    );
                }
                (last_tau, Default::default(), flags::STEP_FAILED)
            }
        };
        // Realtime: the command is late when it leaves after the next period's deadline.
        if cfg.mode == Mode::Realtime && monotonic_ns() > r.scheduled_ns + period_ns {
            misses += 1;
            fl |= flags::LATE;
        }
        let (k, t, last_k) = (r.k, r.t, r.last_k);
        if r.scheduled_ns != 0 {
            // Realtime: the next reference is due one period after this one's deadline.
            waker.expect(r.scheduled_ns + period_ns);
        }
        let (rlost, slost) = (references.lost, states.lost);
        commands.publish(|c| {
            c.k = k;
            c.t = t;
            c.joints = n as u32;
            c.flags = fl;
            c.tau = tau;
            c.reference_seq = rstamp.seq;
            c.state_seq = x.seq;
            c.origin_ns = rstamp.published_ns;
            c.received_ns = received_ns;
            c.abscissa = diag.abscissa;
            c.residual = diag.residual;
            c.solve_ns = diag.solve_ns;
            c.cold_start = diag.cold_start as u32;
            c.newton_iterations = diag.newton_iterations;
            c.deadline_misses = misses;
            c.references_lost = rlost;
            c.states_lost = slost;
        })?;
        drop(sample);
        if k >= last_k {
            break;
        }
    }
    drop(guard);
    eprintln!(
        "controller: done: {} commands sent, {} references received ({} lost), {} states lost, {} deadline misses, {} failed steps",
        commands.sent(),
        references.received,
        references.lost,
        states.lost,
        misses,
        failures
    );
    linger(stop, args.linger);
    if failures > 0 {
        return Err(ProcError::Runtime(format!(
            "controller: {failures} steps failed"
        )));
    }
    Ok(())
}
