//! `hand plot RUN_DIR`: PNG figures of a run, next to it — per joint desired and actual angle,
//! tracking error and torque; for process runs also the latency histograms and the reference
//! generator's period jitter.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;

/// Figure size in pixels.
pub const WIDTH: u32 = 1200;
pub const ROW_HEIGHT: u32 = 300;

const DEG: f64 = 180.0 / std::f64::consts::PI;

/// The figures' font, shipped with the program (DejaVu Sans, licence in `hand/assets`): no
/// system font or fontconfig is needed.
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Register the font as `sans-serif` once per process.
mod chart;
mod tips;
pub(crate) use chart::xy;
pub use tips::fingertips;

fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(anyhow!("the built-in font could not be loaded"))
    }
}

/// Lines of a file (one pass over its bytes).
fn count_lines(path: &Path) -> Result<usize> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
    let (mut buf, mut n) = (vec![0u8; 1 << 16], 0);
    loop {
        let got = f
            .read(&mut buf)
            .with_context(|| format!("reading {}", path.display()))?;
        if got == 0 {
            return Ok(n);
        }
        n += buf[..got].iter().filter(|&&b| b == b'\n').count();
    }
}

/// A CSV file as named columns of numbers (empty cells are NaN).
struct Table {
    cols: HashMap<String, Vec<f64>>,
    rows: usize,
}

/// Rows a figure draws at most: longer files are sampled every n-th row.
const MAX_ROWS: usize = 200_000;

impl Table {
    /// Read a CSV, every n-th row of a long one; a short last line (a run cut by a kill) is
    /// left out.
    fn read(path: &Path) -> Result<Table> {
        let lines = count_lines(path)?;
        let every = lines.div_ceil(MAX_ROWS).max(1);
        let mut r = csv::ReaderBuilder::new()
            .flexible(true)
            .from_path(path)
            .with_context(|| format!("reading {}", path.display()))?;
        let headers: Vec<String> = r.headers()?.iter().map(|h| h.to_string()).collect();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); headers.len()];
        let mut rows = 0;
        for (i, rec) in r.records().enumerate() {
            let rec = rec.with_context(|| format!("reading {}", path.display()))?;
            if i % every != 0 || rec.len() != headers.len() {
                continue;
            }
            for (c, v) in rec.iter().enumerate() {
                cols[c].push(v.parse().unwrap_or(f64::NAN));
            }
            rows += 1;
        }
        Ok(Table {
            cols: headers.into_iter().zip(cols).collect(),
            rows,
        })
    }
    fn col(&self, name: &str) -> Result<&[f64]> {
        self.cols
            .get(name)
            .map(|v| v.as_slice())
            .ok_or_else(|| anyhow!("column `{name}` missing"))
    }
    fn has(&self, name: &str) -> bool {
        self.cols.contains_key(name)
    }
}

/// The largest magnitude a figure draws to scale (in its own unit: °, N m, µs, …); beyond it
/// (a diverged run, a corrupted file) a value is drawn at the edge of its panel, and a
/// non-finite one not at all, so that one absurd value neither hides the rest nor hangs the
/// drawing.
pub const ABSURD: f64 = 1e9;

/// Whether a figure draws `v` to scale.
fn sane(v: f64) -> bool {
    v.is_finite() && v.abs() <= ABSURD
}

/// The points of a series within the panel's y range `y0..y1`: finite ones only, the rest
/// clamped to the edge; and how many were not drawn to scale.
fn clamped(points: &[(f64, f64)], (y0, y1): (f64, f64)) -> (Vec<(f64, f64)>, usize) {
    let mut off = 0;
    let out = points
        .iter()
        .filter(|(x, y)| x.is_finite() && !y.is_nan())
        .map(|&(x, y)| {
            off += usize::from(!sane(y));
            (x, y.clamp(y0, y1))
        })
        .collect();
    (out, off + points.iter().filter(|(_, y)| y.is_nan()).count())
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| sane(*v)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

pub(crate) type Series<'a> = (&'a str, Vec<(f64, f64)>, RGBColor);

/// The `i`-th of a set of distinguishable line colours.
pub(crate) fn color(i: usize) -> RGBColor {
    const PALETTE: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    PALETTE[i % PALETTE.len()]
}

/// A figure of one panel per joint, each with several series (the built-in font registered).
pub(crate) fn figure(
    path: &Path,
    title: &str,
    y_label: &str,
    joints: &[Vec<Series>],
) -> Result<()> {
    register_font()?;
    panels(path, title, y_label, joints)
}

/// One panel per joint, each with several series.
fn panels(path: &Path, title: &str, y_label: &str, joints: &[Vec<Series>]) -> Result<()> {
    let height = ROW_HEIGHT * joints.len() as u32 + 60;
    let root = BitMapBackend::new(path, (WIDTH, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 26))?;
    let areas = root.split_evenly((joints.len(), 1));
    for (j, (area, series)) in areas.iter().zip(joints).enumerate() {
        let (x0, x1) = range(series.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
        let (y0, y1) = range(series.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
        let drawn: Vec<_> = series.iter().map(|s| clamped(&s.1, (y0, y1))).collect();
        let off: usize = drawn.iter().map(|d| d.1).sum();
        if off > 0 {
            tracing::warn!(
                "{}: joint {}: {off} value(s) beyond ±{ABSURD:e} or not finite, drawn at the edge",
                path.display(),
                j + 1
            );
        }
        let caption = if off > 0 {
            format!(
                "joint {} ({off} values beyond ±{ABSURD:e} or not finite, at the edge)",
                j + 1
            )
        } else {
            format!("joint {}", j + 1)
        };
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .caption(caption, ("sans-serif", 18))
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(y_label)
            .label_style(("sans-serif", 14))
            .draw()?;
        for ((name, _, color), (points, _)) in series.iter().zip(drawn) {
            let c = *color;
            chart
                .draw_series(LineSeries::new(points, c.stroke_width(2)))?
                .label(*name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Labels of a run from its summary (finger, reference, variant).
fn labels(dir: &Path) -> (String, String) {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap_or_default();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap_or(serde_json::Value::Null);
    let s = |k: &str| v[k].as_str().unwrap_or("?").to_string();
    (
        s("name"),
        format!(
            "{} finger, {} reference, variant {}",
            s("finger"),
            s("reference"),
            s("variant")
        ),
    )
}

/// The 99.9th percentile of non-negative finite values.
fn p999(values: &mut Vec<f64>) -> f64 {
    values.retain(|v| v.is_finite() && *v >= 0.0);
    values.sort_by(f64::total_cmp);
    if values.is_empty() {
        return 0.0;
    }
    values[((values.len() as f64 * 0.999) as usize).min(values.len() - 1)]
}

/// Histogram of (sorted) latencies in µs as a polyline over `bins` bins of [0, hi].
fn histogram(values: &[f64], hi: f64, bins: usize) -> Vec<(f64, f64)> {
    if values.is_empty() {
        return Vec::new();
    }
    let w = hi.max(1e-3) / bins as f64;
    let mut counts = vec![0usize; bins];
    for v in values.iter().filter(|v| **v <= hi) {
        counts[((v / w) as usize).min(bins - 1)] += 1;
    }
    counts
        .iter()
        .enumerate()
        .map(|(b, c)| ((b as f64 + 0.5) * w, *c as f64))
        .collect()
}

fn latency_figure(
    path: &Path,
    title: &str,
    series: Vec<(&str, Vec<f64>, RGBColor)>,
) -> Result<bool> {
    // Common bins for every stage, up to the largest 99.9th percentile.
    let mut series = series;
    let hi = series
        .iter_mut()
        .map(|(_, v, _)| p999(v))
        .fold(0.0, f64::max);
    let mut hists: Vec<Series> = Vec::new();
    for (name, v, c) in &series {
        let h = histogram(v, hi, 100);
        if !h.is_empty() {
            hists.push((name, h, *c));
        }
    }
    if hists.is_empty() {
        return Ok(false);
    }
    let root = BitMapBackend::new(path, (WIDTH, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 26))?;
    let (_, x1) = range(hists.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
    let (_, y1) = range(hists.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(&root)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x1, 0.0..y1)?;
    chart
        .configure_mesh()
        .x_desc("latency [µs] (up to the largest 99.9th percentile)")
        .y_desc("samples per bin")
        .label_style(("sans-serif", 14))
        .draw()?;
    for (name, points, color) in &hists {
        let c = *color;
        chart
            .draw_series(LineSeries::new(points.iter().copied(), c.stroke_width(2)))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(true)
}

const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Draw every figure the run directory has data for; returns their paths.
pub fn plot_run(dir: &Path) -> Result<Vec<PathBuf>> {
    register_font()?;
    let traj = Table::read(&dir.join("trajectory.csv"))?;
    let n = (1..=4).take_while(|j| traj.has(&format!("q{j}"))).count();
    if n == 0 {
        return Err(anyhow!(
            "{}: trajectory.csv has no joint columns (q1, …)",
            dir.display()
        ));
    }
    if traj.rows == 0 {
        return Err(anyhow!("{}: trajectory.csv has no rows", dir.display()));
    }
    let (name, what) = labels(dir);
    let t = traj.col("t")?;
    let mut out = Vec::new();
    let figure = |file: &str, title: &str, axis: &str, series: &[Vec<Series<'static>>]| {
        let p = dir.join(format!("{file}.png"));
        panels(&p, &format!("{name}: {title} — {what}"), axis, series).map(|()| p)
    };
    let per_joint =
        |f: &dyn Fn(usize) -> Result<Vec<Series<'static>>>| -> Result<Vec<Vec<Series<'static>>>> {
            (1..=n).map(f).collect()
        };
    let angles = per_joint(&|j| {
        let z = traj.col(&format!("z{j}"))?;
        let q = traj.col(&format!("q{j}"))?;
        Ok(vec![
            (
                "desired z",
                t.iter().zip(z).map(|(t, v)| (*t, v * DEG)).collect(),
                COLORS[0],
            ),
            (
                "actual q",
                t.iter().zip(q).map(|(t, v)| (*t, v * DEG)).collect(),
                COLORS[1],
            ),
        ])
    })?;
    out.push(figure("angles", "joint angles", "angle [deg]", &angles)?);
    let errors = per_joint(&|j| {
        let z = traj.col(&format!("z{j}"))?;
        let q = traj.col(&format!("q{j}"))?;
        Ok(vec![(
            "error z − q",
            t.iter()
                .zip(z.iter().zip(q))
                .map(|(t, (z, q))| (*t, (z - q) * DEG))
                .collect(),
            COLORS[1],
        )])
    })?;
    out.push(figure("errors", "tracking error", "error [deg]", &errors)?);
    let torques = per_joint(&|j| {
        let tau = traj.col(&format!("tau{j}"))?;
        Ok(vec![(
            "torque τ",
            t.iter().zip(tau).map(|(t, v)| (*t, v * 1e3)).collect(),
            COLORS[2],
        )])
    })?;
    out.push(figure(
        "torques",
        "joint torques",
        "torque [mN m]",
        &torques,
    )?);
    // Process runs: latency and jitter from the per-stream stamps.
    out.extend(latency_and_jitter(dir, &name, &what)?);
    Ok(out)
}

/// The latency figure (process runs) and the jitter figure (realtime runs), where the run
/// directory has their streams.
fn latency_and_jitter(dir: &Path, name: &str, what: &str) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    if dir.join("command.csv").exists() && dir.join("state.csv").exists() {
        let cmd = Table::read(&dir.join("command.csv"))?;
        let st = Table::read(&dir.join("state.csv"))?;
        let us = |a: &[f64], b: &[f64]| -> Vec<f64> {
            a.iter()
                .zip(b)
                .filter(|(a, b)| **a > 0.0 && **b > 0.0)
                .map(|(a, b)| (b - a) / 1e3)
                .collect()
        };
        let mut series = vec![
            (
                "reference → controller",
                us(cmd.col("origin_ns")?, cmd.col("controller_received_ns")?),
                COLORS[0],
            ),
            (
                "controller step",
                cmd.col("solve_ns")?.iter().map(|v| v / 1e3).collect(),
                COLORS[2],
            ),
            (
                "end to end",
                us(st.col("origin_ns")?, st.col("published_ns")?),
                COLORS[1],
            ),
        ];
        if st.has("command_received_ns") {
            series.push((
                "plant",
                us(st.col("command_received_ns")?, st.col("published_ns")?),
                COLORS[3],
            ));
        }
        let p = dir.join("latency.png");
        if latency_figure(&p, &format!("{name}: latency per stage — {what}"), series)? {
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
            panels(
                &p,
                &format!("{name}: reference-gen period jitter (published − deadline) — {what}"),
                "jitter [µs]",
                &[vec![("jitter", jitter, COLORS[0])]],
            )?;
            out.push(p);
        }
    }
    Ok(out)
}

/// Figures of whatever was recorded, also after a failed run: per finger, and the fingertip
/// paths of a hand of several.
pub fn plot_fingers(hand: &shared::config::Hand, out: &std::path::Path) {
    let dirs: Vec<std::path::PathBuf> = hand
        .fingers
        .iter()
        .map(|cfg| crate::base::run_dir::finger_dir(hand, cfg, out))
        .collect();
    let mut all = true;
    for dir in &dirs {
        if !dir.join("trajectory.csv").exists() {
            all = false;
            continue;
        }
        match plot_run(dir) {
            Ok(paths) => {
                for p in paths {
                    println!("figure {}", p.display());
                }
            }
            Err(e) => eprintln!(
                "hand: warning: could not draw the figures of {}: {e:#}",
                dir.display()
            ),
        }
    }
    if all && hand.fingers.len() > 1 {
        match fingertips(out, &hand.name, &hand.fingers, &dirs) {
            Ok(p) => println!("figure {}", p.display()),
            Err(e) => eprintln!("hand: warning: could not draw the fingertip paths: {e:#}"),
        }
    }
}
