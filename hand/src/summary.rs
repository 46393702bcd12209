//! The run summary: per joint tracking errors (degrees), final error, peak torque, and the
//! controller's step-time percentiles.

use serde::Serialize;

use crate::inprocess::Row;
use shared::msg::CommandFlags;

/// Tracking figures of one joint; angles in degrees, torque in N m.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct JointSummary {
    pub joint: usize,
    /// RMS of z − q over t ≥ 1 s.
    pub rms_error_deg: f64,
    /// Largest |z − q| over t ≥ 1 s.
    pub max_error_deg: f64,
    /// z − q at tf (signed, as the thesis reports it).
    pub final_error_deg: f64,
    pub peak_torque_nm: f64,
}

/// The whole run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    pub name: String,
    pub finger: String,
    pub reference: String,
    pub variant: String,
    pub periods: usize,
    pub duration_s: f64,
    pub joints: Vec<JointSummary>,
    pub step_time_median_us: f64,
    pub step_time_p99_us: f64,
    pub step_time_max_us: f64,
    /// Largest closed-loop spectral abscissa seen (1/s, negative when stable throughout).
    pub max_closed_loop_real_part: f64,
    /// Largest relative Riccati residual seen.
    pub max_riccati_residual: f64,
    /// Steps that needed the sign function (no usable warm start).
    pub cold_starts: usize,
    /// Steps answered from gains computed ahead (`controller.schedule = "predicted"`), and
    /// steps that had such gains but solved again (state beyond the tolerances).
    pub ahead_used: usize,
    pub recomputed: usize,
    /// The errors above are over t ≥ this (s) to the end: the start-up transient left out.
    pub error_window_start_s: f64,
    /// The unit of every number of this file whose name does not say it.
    pub units: std::collections::BTreeMap<&'static str, &'static str>,
}

/// Where the error figures' window starts (s).
pub const ERROR_WINDOW_START_S: f64 = 1.0;

/// The units `summary.json` documents for its keys whose names carry none.
pub fn units() -> std::collections::BTreeMap<&'static str, &'static str> {
    [
        ("max_closed_loop_real_part", "1/s"),
        (
            "max_riccati_residual",
            "1 (relative to the equation's terms)",
        ),
        ("periods", "periods"),
        ("cold_starts", "steps"),
        ("ahead_used", "steps"),
        ("recomputed", "steps"),
        ("missing_periods", "periods"),
        ("late_samples", "samples"),
        ("recorder_dropped", "samples"),
        ("failed_steps", "steps"),
        ("latency", "µs (the _us keys), samples (count)"),
        ("memory", "KiB (the _kib keys)"),
    ]
    .into_iter()
    .collect()
}

/// What the run is, for the summary's header.
pub struct RunLabel<'a> {
    pub name: &'a str,
    pub finger: &'a str,
    pub reference: &'a str,
    pub variant: &'a str,
}

/// Summarise rows of a run of `joints` joints.
pub fn summarise(label: &RunLabel, rows: &[Row], joints: usize) -> Summary {
    let mut acc = SummaryAcc::new(joints);
    for r in rows {
        acc.push(r);
    }
    acc.finish(label)
}

/// A summary built one row at a time in constant memory (a run of any length): sums for the
/// RMS, running extremes, and the step times in a histogram (3 significant digits).
pub struct SummaryAcc {
    joints: usize,
    late_count: usize,
    sum_sq: Vec<f64>,
    max_err: Vec<f64>,
    peak: Vec<f64>,
    last: Option<Row>,
    periods: usize,
    times: hdrhistogram::Histogram<u64>,
    max_time_ns: u64,
    abscissa: f64,
    residual: f64,
    cold_starts: usize,
    ahead_used: usize,
    recomputed: usize,
}

impl SummaryAcc {
    pub fn new(joints: usize) -> Self {
        SummaryAcc {
            joints,
            late_count: 0,
            sum_sq: vec![0.0; joints],
            max_err: vec![0.0; joints],
            peak: vec![0.0; joints],
            last: None,
            periods: 0,
            // 1 ns to 1 h, 3 significant digits: the bounds are constants that always hold.
            times: hdrhistogram::Histogram::new_with_bounds(1, 3_600_000_000_000, 3)
                .unwrap_or_else(|_| unreachable!("constant histogram bounds")),
            max_time_ns: 0,
            abscissa: f64::NEG_INFINITY,
            residual: 0.0,
            cold_starts: 0,
            ahead_used: 0,
            recomputed: 0,
        }
    }

    pub fn push(&mut self, r: &Row) {
        let deg = 180.0 / std::f64::consts::PI;
        let late = r.t >= ERROR_WINDOW_START_S - 1e-9;
        if late {
            self.late_count += 1;
        }
        for j in 0..self.joints {
            let e = (r.z[j] - r.q[j]) * deg;
            if late {
                self.sum_sq[j] += e * e;
                self.max_err[j] = self.max_err[j].max(e.abs());
            }
            self.peak[j] = self.peak[j].max(r.tau[j].abs());
        }
        self.times.saturating_record(r.diagnostics.solve_ns.max(1));
        self.max_time_ns = self.max_time_ns.max(r.diagnostics.solve_ns);
        self.abscissa = self.abscissa.max(r.diagnostics.abscissa);
        self.residual = self.residual.max(r.diagnostics.residual);
        self.cold_starts += r.diagnostics.cold_start as usize;
        self.ahead_used += r.flags.contains(CommandFlags::AHEAD) as usize;
        self.recomputed += r.flags.contains(CommandFlags::RECOMPUTED) as usize;
        self.periods += 1;
        self.last = Some(*r);
    }

    pub fn finish(&self, label: &RunLabel) -> Summary {
        let deg = 180.0 / std::f64::consts::PI;
        let joints = (0..self.joints)
            .map(|j| JointSummary {
                joint: j + 1,
                rms_error_deg: if self.late_count == 0 {
                    f64::NAN
                } else {
                    (self.sum_sq[j] / self.late_count as f64).sqrt()
                },
                max_error_deg: self.max_err[j],
                final_error_deg: self.last.map_or(f64::NAN, |r| (r.z[j] - r.q[j]) * deg),
                peak_torque_nm: self.peak[j],
            })
            .collect();
        let quantile = |q: f64| {
            if self.periods == 0 {
                f64::NAN
            } else {
                self.times.value_at_quantile(q) as f64 / 1000.0
            }
        };
        Summary {
            name: label.name.to_string(),
            finger: label.finger.to_string(),
            reference: label.reference.to_string(),
            variant: label.variant.to_string(),
            periods: self.periods,
            duration_s: self.last.map_or(0.0, |r| r.t),
            joints,
            step_time_median_us: quantile(0.5),
            step_time_p99_us: quantile(0.99),
            step_time_max_us: if self.periods == 0 {
                f64::NAN
            } else {
                self.max_time_ns as f64 / 1000.0
            },
            max_closed_loop_real_part: self.abscissa,
            max_riccati_residual: self.residual,
            cold_starts: self.cold_starts,
            ahead_used: self.ahead_used,
            recomputed: self.recomputed,
            error_window_start_s: ERROR_WINDOW_START_S,
            units: units(),
        }
    }
}

impl Summary {
    /// The table printed at the end of a run.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} — {} finger, {} reference, variant {}, {} periods over {:.3} s\n",
            self.name, self.finger, self.reference, self.variant, self.periods, self.duration_s
        );
        s += "joint  rms err [deg]  max err [deg]  final err [deg]  peak torque [N m]   (errors over t >= 1 s)\n";
        for j in &self.joints {
            s += &format!(
                "{:>5}  {:>13.4}  {:>13.4}  {:>15.4}  {:>17.5}\n",
                j.joint, j.rms_error_deg, j.max_error_deg, j.final_error_deg, j.peak_torque_nm
            );
        }
        s += &format!(
            "controller step: median {:.2} µs, p99 {:.2} µs, max {:.2} µs; closed loop max Re λ {:.3} 1/s; Riccati residual ≤ {:.1e}; cold starts {}\n",
            self.step_time_median_us,
            self.step_time_p99_us,
            self.step_time_max_us,
            self.max_closed_loop_real_part,
            self.max_riccati_residual,
            self.cold_starts
        );
        if self.ahead_used + self.recomputed > 0 {
            s += &format!(
                "gains computed ahead (predicted schedule): {} steps used them (the step above is then the control law alone), {} solved again (state beyond the prediction's tolerance)\n",
                self.ahead_used, self.recomputed
            );
        }
        s
    }
}
