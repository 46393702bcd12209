//! `hand bench loop --rounds N`: each setting and finger over its rounds, the medians and the
//! spread of its end-to-end figures and the sum of its misses and losses.

use serde::Serialize;

use super::chain::Trial;
use crate::report::Report;

/// One setting (its trial name) and finger over the rounds.
#[derive(Debug, Clone, Serialize)]
pub struct OverRounds {
    /// The setting: `<rate>hz-<wake-up>[-measured][-per-finger]…` as the run directories.
    pub setting: String,
    pub finger: String,
    pub rounds: usize,
    /// Rounds whose trial passed (no deadline miss, no sample lost, no period missing).
    pub passed: usize,
    pub deadline_misses: u64,
    pub lost: u64,
    /// The host's steal over the rounds' runs, summed (None where it is not counted).
    pub host_steal_ms: Option<f64>,
    /// End to end over the rounds: the median, smallest and largest of the rounds' p50.
    pub p50_us: Spread,
    /// The same of the rounds' p99.
    pub p99_us: Spread,
}

/// The median, smallest and largest of a figure over the rounds.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Spread {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    /// Of the finite values (NaN for none): the median of an even count is the mean of the
    /// middle two.
    fn of(values: &[f64]) -> Spread {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let Some((&min, &max)) = v.first().zip(v.last()) else {
            let nan = f64::NAN;
            return Spread {
                median: nan,
                min: nan,
                max: nan,
            };
        };
        let n = v.len();
        let median = match n % 2 {
            1 => v[n / 2],
            _ => (v[n / 2 - 1] + v[n / 2]) / 2.0,
        };
        Spread { median, min, max }
    }
}

/// A finger's report of a trial: its end-to-end p50 and p99, misses and losses.
fn figures(r: &Report) -> (f64, f64, u64, u64) {
    let e2e = r.latency.iter().find(|s| s.stage == "end to end");
    let (p50, p99) = e2e.map_or((f64::NAN, f64::NAN), |s| (s.p50_us, s.p99_us));
    let misses = r.streams.iter().map(|s| s.deadline_misses).sum();
    let lost = r.streams.iter().map(|s| s.lost + s.lost_by_consumer).sum();
    (p50, p99, misses, lost)
}

/// Every setting and finger of `trials` in the order first run, over its rounds.
pub(super) fn over_rounds(trials: &[Trial]) -> Vec<OverRounds> {
    // Each row with the rounds' p50 and p99, taken into its spreads at the end.
    let mut rows: Vec<(OverRounds, Vec<f64>, Vec<f64>)> = Vec::new();
    for t in trials {
        let reports: Vec<&Report> = match t.fingers.is_empty() {
            true => vec![&t.report],
            false => t.fingers.iter().collect(),
        };
        for r in reports {
            let finger = &r.summary.finger;
            let at = rows
                .iter()
                .position(|(o, _, _)| o.setting == t.setting && o.finger == *finger);
            let i = at.unwrap_or_else(|| {
                let row = OverRounds {
                    setting: t.setting.clone(),
                    finger: finger.clone(),
                    rounds: 0,
                    passed: 0,
                    deadline_misses: 0,
                    lost: 0,
                    host_steal_ms: Some(0.0),
                    p50_us: Spread::of(&[]),
                    p99_us: Spread::of(&[]),
                };
                rows.push((row, Vec::new(), Vec::new()));
                rows.len() - 1
            });
            let (p50, p99, misses, lost) = figures(r);
            let (row, p50s, p99s) = &mut rows[i];
            p50s.push(p50);
            p99s.push(p99);
            row.rounds += 1;
            row.passed += t.passed as usize;
            row.deadline_misses += misses;
            row.lost += lost;
            row.host_steal_ms = row.host_steal_ms.zip(t.host_steal_ms).map(|(a, b)| a + b);
        }
    }
    rows.into_iter()
        .map(|(mut row, p50s, p99s)| {
            row.p50_us = Spread::of(&p50s);
            row.p99_us = Spread::of(&p99s);
            row
        })
        .collect()
}

/// The table over the rounds (nothing for one round).
pub(super) fn print(rows: &[OverRounds]) {
    if rows.is_empty() {
        return;
    }
    println!("over the rounds: end to end median [smallest – largest] of the rounds' figure [µs]");
    println!("setting                        finger  passed  deadline misses  lost  steal [ms]  p50                      p99");
    let spread = |s: &Spread| format!("{:.1} [{:.1} – {:.1}]", s.median, s.min, s.max);
    for r in rows {
        println!(
            "{:<29}  {:>6}  {:>6}  {:>15}  {:>4}  {:>10}  {:<23}  {}",
            r.setting,
            r.finger,
            format!("{}/{}", r.passed, r.rounds),
            r.deadline_misses,
            r.lost,
            r.host_steal_ms
                .map_or("—".to_string(), |ms| format!("{ms:.0}")),
            spread(&r.p50_us),
            spread(&r.p99_us)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_is_the_middle_of_the_finite_values() {
        let s = Spread::of(&[3.0, f64::NAN, 1.0, 2.0]);
        assert_eq!((s.median, s.min, s.max), (2.0, 1.0, 3.0));
        let s = Spread::of(&[4.0, 1.0, 3.0, 2.0]);
        assert_eq!((s.median, s.min, s.max), (2.5, 1.0, 4.0));
        assert!(Spread::of(&[f64::NAN]).median.is_nan());
    }
}
