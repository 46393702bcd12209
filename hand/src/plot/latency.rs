//! The latency figures of a process run: every stage as a percentile distribution on log axes
//! (in the manner of HdrHistogram's: the tail to the last sample in view), and the reference
//! generator's period jitter against time.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::Result;
use plotters::prelude::*;

use super::panels::{draw_line, panels, title_size, Layout, Line};
use super::{color, Table, COLORS, WIDTH};

/// Latencies in µs of the stages the run's CSVs give, each with its name (the summary's).
fn stages(dir: &Path) -> Result<Vec<(&'static str, Vec<f64>)>> {
    let cmd = Table::read(&dir.join("command.csv"))?;
    let st = Table::read(&dir.join("state.csv"))?;
    let us = |a: &[f64], b: &[f64]| -> Vec<f64> {
        a.iter()
            .zip(b)
            .filter(|(a, b)| **a > 0.0 && **b > 0.0)
            .map(|(a, b)| (b - a) / 1e3)
            .collect()
    };
    let (c_pub, c_recv) = (cmd.col("published_ns")?, cmd.col("controller_received_ns")?);
    let published: HashMap<u64, f64> = cmd
        .col("seq")?
        .iter()
        .zip(c_pub)
        .map(|(s, p)| (*s as u64, *p))
        .collect();
    // A state answering a command: its command's publication, matched by sequence number.
    let command_seq = st.col("command_seq")?;
    let answering: Vec<usize> = (0..st.rows).filter(|&i| command_seq[i] >= 0.0).collect();
    let pick = |name: &str| -> Result<Vec<f64>> {
        let c = st.col(name)?;
        Ok(answering.iter().map(|&i| c[i]).collect())
    };
    let (s_recv, s_pub, s_origin) = (
        pick("command_received_ns")?,
        pick("published_ns")?,
        pick("origin_ns")?,
    );
    let c_of_s: Vec<f64> = pick("command_seq")?
        .iter()
        .map(|s| published.get(&(*s as u64)).copied().unwrap_or(0.0))
        .collect();
    // The step's end, as the controller's receipt plus the step (no receipt: none).
    let step_end: Vec<f64> = c_recv
        .iter()
        .zip(cmd.col("solve_ns")?)
        .map(|(r, s)| if *r > 0.0 { r + s } else { 0.0 })
        .collect();
    // The stages on the period's path count from its deadline at the earliest (a reference
    // sent ahead, `ipc.lead`), as the summary's do.
    let due = deadlines(dir)?;
    let from_due = |times: &[f64], periods: &[f64]| -> Vec<f64> {
        times
            .iter()
            .zip(periods)
            .map(|(t, k)| match due.get(&(*k as u64)) {
                Some(d) if *t > 0.0 => t.max(*d),
                _ => *t,
            })
            .collect()
    };
    let c_k = cmd.col("k")?;
    let answered: Vec<f64> = pick("k")?.iter().map(|k| k - 1.0).collect();
    let (c_from, step_from) = (from_due(c_recv, c_k), from_due(&step_end, c_k));
    let s_from = from_due(&s_origin, &answered);
    let mut out = vec![
        ("reference → controller", us(cmd.col("origin_ns")?, c_recv)),
        (
            "controller step",
            cmd.col("solve_ns")?.iter().map(|v| v / 1e3).collect(),
        ),
        ("controller total", us(&c_from, c_pub)),
        ("controller, not the step", us(&step_from, c_pub)),
        ("command → plant", us(&c_of_s, &s_recv)),
        ("plant", us(&s_recv, &s_pub)),
        ("end to end", us(&s_from, &s_pub)),
    ];
    if dir.join("servo.csv").exists() {
        let sv = Table::read(&dir.join("servo.csv"))?;
        out.push((
            "bridge serial write",
            us(sv.col("write_started_ns")?, sv.col("write_done_ns")?),
        ));
    }
    out.retain(|(_, v)| v.iter().any(|x| *x > 0.0));
    Ok(out)
}

/// Each period's deadline (realtime: reference.csv's `scheduled_ns` by `k`; none in lockstep
/// or without the file).
fn deadlines(dir: &Path) -> Result<HashMap<u64, f64>> {
    let path = dir.join("reference.csv");
    if !path.exists() {
        return Ok(HashMap::new());
    }
    let r = Table::read(&path)?;
    Ok(r.col("k")?
        .iter()
        .zip(r.col("scheduled_ns")?)
        .filter(|(_, d)| **d > 0.0)
        .map(|(k, d)| (*k as u64, *d))
        .collect())
}

/// The percentile distribution of `values`: (1 / (1 − p), value) at log-spaced p to the
/// largest, 0 and non-finite values left out (a log axis cannot show them).
pub(crate) fn distribution(values: &[f64]) -> Vec<(f64, f64)> {
    let mut v: Vec<f64> = values
        .iter()
        .copied()
        .filter(|x| x.is_finite() && *x > 0.0)
        .collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    let mut i = 0.0f64;
    loop {
        // p = 1 − 10^(−i/40): 40 points a decade of the tail.
        let x = 10f64.powf(i / 40.0);
        let p = 1.0 - 1.0 / x;
        let rank = ((p * n as f64) as usize).min(n - 1);
        out.push((x, v[rank]));
        if rank == n - 1 {
            return out;
        }
        i += 1.0;
    }
}

/// A percentile axis label: 1 → 0 %, 10 → 90 %, 100 → 99 %, 1000 → 99.9 %.
fn percentile_label(x: &f64) -> String {
    let p = (1.0 - 1.0 / x.max(1.0)) * 100.0;
    let digits = (x.log10().round() as usize).saturating_sub(2);
    format!("{p:.digits$} %")
}

/// `latency.png`: every stage's percentile distribution on log axes; false when the run has
/// no latency at all.
fn percentile_figure(path: &Path, title: &str, stages: &[(&str, Vec<f64>)]) -> Result<bool> {
    let lines: Vec<Line> = stages
        .iter()
        .enumerate()
        .map(|(i, (name, v))| Line::solid(name, distribution(v), color(i)))
        .filter(|l| !l.points.is_empty())
        .collect();
    if lines.is_empty() {
        return Ok(false);
    }
    let all = || lines.iter().flat_map(|l| l.points.iter());
    let x1 = all().map(|p| p.0).fold(10.0, f64::max);
    let y0 = all().map(|p| p.1).fold(f64::INFINITY, f64::min) * 0.8;
    let y1 = all().map(|p| p.1).fold(0.0, f64::max) * 1.25;
    let root = BitMapBackend::new(path, (WIDTH, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", title_size(title, WIDTH)))?;
    let mut chart = ChartBuilder::on(&root)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d((1.0..x1).log_scale(), (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("percentile (log scale of 1 / (1 − p): each step right is ten times rarer)")
        .y_desc("latency [µs] (log scale)")
        .x_label_formatter(&percentile_label)
        .label_style(("sans-serif", 14))
        .draw()?;
    for l in &lines {
        draw_line(&mut chart, l, l.points.clone())?;
    }
    super::panels::legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
    root.present()?;
    Ok(true)
}

/// The latency figure (process runs) and the jitter figure (realtime runs), where the run
/// directory has their streams.
pub(crate) fn latency_and_jitter(dir: &Path, name: &str, what: &str) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    if dir.join("command.csv").exists() && dir.join("state.csv").exists() {
        let p = dir.join("latency.png");
        let title = format!("{name}: latency per stage, percentile distribution — {what}");
        if percentile_figure(&p, &title, &stages(dir)?)? {
            out.push(p);
        }
    }
    if dir.join("reference.csv").exists() {
        let r = Table::read(&dir.join("reference.csv"))?;
        let (pubs, sched, rt) = (r.col("published_ns")?, r.col("scheduled_ns")?, r.col("t")?);
        let jitter: Vec<(f64, f64)> = rt
            .iter()
            .zip(pubs.iter().zip(sched))
            .filter(|(_, (_, s))| **s > 0.0)
            .map(|(t, (p, s))| (*t, (p - s) / 1e3))
            .collect();
        if !jitter.is_empty() {
            let p = dir.join("jitter.png");
            let layout = Layout {
                captions: Some(vec![
                    "each period's reference published against its deadline (before it by ipc.lead, when the set leads)".into()
                ]),
                split_at: None,
            };
            panels(
                &p,
                &format!("{name}: reference-gen period jitter — {what}"),
                "published − deadline [µs]",
                &[vec![Line::thin("jitter", jitter, COLORS[0])]],
                &layout,
            )?;
            out.push(p);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_distribution_reaches_the_largest_value_at_log_spaced_percentiles() {
        let v: Vec<f64> = (1..=1000).map(f64::from).collect();
        let d = distribution(&v);
        assert_eq!(d.first(), Some(&(1.0, 1.0)), "p = 0: the smallest");
        assert_eq!(d.last().map(|p| p.1), Some(1000.0), "ends at the largest");
        // p = 0.99 (x = 100): the 991st value of 1..=1000.
        let at99 = d.iter().find(|p| (p.0 - 100.0).abs() < 1e-9).unwrap();
        assert_eq!(at99.1, 991.0);
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1 <= w[1].1));
        assert!(distribution(&[0.0, f64::NAN]).is_empty());
        assert_eq!(percentile_label(&1.0), "0 %");
        assert_eq!(percentile_label(&100.0), "99 %");
        assert_eq!(percentile_label(&10_000.0), "99.99 %");
    }
}
