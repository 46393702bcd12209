//! `hand bench loop`'s table: a row per trial and finger, and the highest clean rates.

use super::chain::{LoopArgs, MaxRate, Trial};
use crate::report::Report;

/// The table of every trial (a row per finger for a hand of several), and the highest clean
/// rate per wake-up when searched.
pub(super) fn print_trials(args: &LoopArgs, trials: &[Trial], max_rates: &[MaxRate]) {
    println!("round  rate [Hz]  wake-up  schedule   controllers  plant threads  layout  lead [µs]  gateway  finger  passed  deadline misses  lost  steal [ms]  end-to-end p50 / p99 / max [µs]  serial write p50 / max [µs]");
    for t in trials {
        let rows: Vec<&Report> = if t.fingers.is_empty() {
            vec![&t.report]
        } else {
            t.fingers.iter().collect()
        };
        for r in rows {
            print_row(args, t, r);
        }
    }
    for m in max_rates {
        match m.max_rate_hz {
            Some(r) => println!(
                "{} wake-up, {} schedule, controllers {}, plant threads {}, layout {}, gateway {}: highest rate with no deadline miss and no loss: {r} Hz",
                m.wake, m.schedule, m.controllers, m.plant_threads, m.layout, m.gateway
            ),
            None => println!(
                "{} wake-up, {} schedule, controllers {}, plant threads {}, layout {}, gateway {}: no rate from {} Hz up passed",
                m.wake, m.schedule, m.controllers, m.plant_threads, m.layout, m.gateway, args.rate
            ),
        }
    }
}

/// One finger's row of a trial: its own misses and losses, the trial's verdict.
fn print_row(args: &LoopArgs, t: &Trial, r: &Report) {
    let stage = |name: &str| {
        r.latency
            .iter()
            .find(|s| s.stage == name)
            .map_or((f64::NAN, f64::NAN, f64::NAN), |s| {
                (s.p50_us, s.p99_us, s.max_us)
            })
    };
    let (p50, p99, max) = stage("end to end");
    let serial = if args.emulated_board {
        let (s50, _, smax) = stage("bridge serial write");
        format!("{s50:.1} / {smax:.1}")
    } else {
        "—".to_string()
    };
    let misses: u64 = r.streams.iter().map(|s| s.deadline_misses).sum();
    let lost: u64 = r.streams.iter().map(|s| s.lost + s.lost_by_consumer).sum();
    println!(
        "{:>5}  {:>9}  {:>7}  {:>9}  {:>11}  {:>13}  {:>6}  {:>9}  {:>7}  {:>6}  {:>6}  {:>15}  {:>4}  {:>10}  {:>31}  {serial}",
        t.round,
        t.rate_hz,
        t.wake,
        t.schedule,
        t.controllers,
        t.plant_threads,
        t.layout,
        format!("{:.0}", t.lead_s * 1e6),
        t.gateway,
        r.summary.finger,
        t.passed,
        misses,
        lost,
        t.host_steal_ms.map_or("—".to_string(), |ms| format!("{ms:.0}")),
        format!("{p50:.1} / {p99:.1} / {max:.1}")
    );
}
