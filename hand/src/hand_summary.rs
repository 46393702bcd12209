//! The summary of a hand of several fingers: one line per finger and the hand's total, written
//! as the run directory's `summary.json` (each finger's full report is in its subdirectory).

use std::path::Path;

use serde::Serialize;
use shared::config::Hand;

use crate::base::failure::Failure;
use crate::report::Report;

/// One finger's line.
#[derive(Debug, Clone, Serialize)]
pub struct FingerLine {
    pub finger: String,
    pub joints: usize,
    pub reference: String,
    pub variant: String,
    /// Largest RMS and max |z − q| over its joints, t ≥ 1 s (°).
    pub rms_error_deg: f64,
    pub max_error_deg: f64,
    pub peak_torque_nm: f64,
    pub step_time_median_us: f64,
    pub step_time_p99_us: f64,
    /// End-to-end latency (reference published until the state answering it), µs.
    pub e2e_p50_us: Option<f64>,
    pub e2e_p99_us: Option<f64>,
    pub e2e_max_us: Option<f64>,
    pub samples_lost: u64,
    /// Deadline misses of the finger's streams' producers, summed (as `hand bench loop`).
    pub deadline_misses: u64,
    pub missing_periods: usize,
    pub failed_steps: usize,
}

/// The hand's total.
#[derive(Debug, Clone, Serialize)]
pub struct HandSummary {
    pub schema_version: u32,
    pub name: String,
    pub mode: String,
    pub fingers: Vec<FingerLine>,
    /// The worst finger's tracking error and latency, and the sums of losses and failures.
    pub max_error_deg: f64,
    pub e2e_p99_us_worst: Option<f64>,
    pub samples_lost: u64,
    pub missing_periods: usize,
    pub failed_steps: usize,
}

fn line(report: &Report) -> FingerLine {
    let s = &report.summary;
    let worst =
        |f: fn(&crate::summary::JointSummary) -> f64| s.joints.iter().map(f).fold(0.0, f64::max);
    let e2e = report.latency.iter().find(|l| l.stage == "end to end");
    let valid = e2e.filter(|l| l.count > 0);
    FingerLine {
        finger: s.finger.clone(),
        joints: s.joints.len(),
        reference: s.reference.clone(),
        variant: s.variant.clone(),
        rms_error_deg: worst(|j| j.rms_error_deg),
        max_error_deg: worst(|j| j.max_error_deg),
        peak_torque_nm: worst(|j| j.peak_torque_nm),
        step_time_median_us: s.step_time_median_us,
        step_time_p99_us: s.step_time_p99_us,
        e2e_p50_us: valid.map(|l| l.p50_us),
        e2e_p99_us: valid.map(|l| l.p99_us),
        e2e_max_us: valid.map(|l| l.max_us),
        samples_lost: report
            .streams
            .iter()
            .map(|st| st.lost + st.lost_by_consumer)
            .sum(),
        deadline_misses: report.streams.iter().map(|st| st.deadline_misses).sum(),
        missing_periods: report.missing_periods,
        failed_steps: report.failed_steps,
    }
}

impl HandSummary {
    pub fn of(hand: &Hand, reports: &[Report]) -> Self {
        let fingers: Vec<FingerLine> = reports.iter().map(line).collect();
        HandSummary {
            schema_version: 2,
            name: hand.name.clone(),
            mode: reports.first().map_or(String::new(), |r| r.mode.clone()),
            max_error_deg: fingers.iter().map(|f| f.max_error_deg).fold(0.0, f64::max),
            e2e_p99_us_worst: fingers.iter().filter_map(|f| f.e2e_p99_us).reduce(f64::max),
            samples_lost: fingers.iter().map(|f| f.samples_lost).sum(),
            missing_periods: fingers.iter().map(|f| f.missing_periods).sum(),
            failed_steps: fingers.iter().map(|f| f.failed_steps).sum(),
            fingers,
        }
    }

    pub fn print(&self) {
        println!(
            "— hand {} ({} fingers, {}) —",
            self.name,
            self.fingers.len(),
            self.mode
        );
        println!("finger   joints  rms err °  max err °  peak τ N m  step p50 µs  e2e p50/p99/max µs    lost  misses");
        let us = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.1}"));
        for f in &self.fingers {
            println!(
                "{:<8} {:>6} {:>10.4} {:>10.4} {:>11.2e} {:>12.1}  {:>7}/{}/{} {:>7} {:>7}",
                f.finger,
                f.joints,
                f.rms_error_deg,
                f.max_error_deg,
                f.peak_torque_nm,
                f.step_time_median_us,
                us(f.e2e_p50_us),
                us(f.e2e_p99_us),
                us(f.e2e_max_us),
                f.samples_lost,
                f.deadline_misses
            );
        }
        println!(
            "hand: max error {:.4}°, worst e2e p99 {} µs, {} samples lost, {} periods missing, {} failed steps",
            self.max_error_deg,
            us(self.e2e_p99_us_worst),
            self.samples_lost,
            self.missing_periods,
            self.failed_steps
        );
    }

    pub fn write(&self, out: &Path) -> Result<(), Failure> {
        crate::base::run_dir::write_json(&out.join("summary.json"), self)
    }
}
