//! `hand plot RUN_DIR`: PNG figures of a run, next to it — per joint desired and actual angle,
//! tracking error (scaled to the summary's window, t ≥ 1 s, the start-up beside it) and torque;
//! for process runs also every latency stage's percentile distribution and the reference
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
mod latency;
mod panels;
mod tips;
pub(crate) use chart::{xy, XyMarks};
pub(crate) use panels::{log_panels, Layout, Line};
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

/// A figure of one panel per joint, each with several lines (the built-in font registered).
pub(crate) fn figure(
    path: &Path,
    title: &str,
    y_label: &str,
    joints: &[Vec<Line>],
    layout: &Layout,
) -> Result<()> {
    register_font()?;
    panels::panels(path, title, y_label, joints, layout)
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

const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// A figure of a run to draw: its file's stem, title, y axis, panels' lines and layout.
type Job<'a> = (
    &'a str,
    &'a str,
    &'a str,
    &'a [Vec<Line<'static>>],
    &'a Layout,
);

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
    let per_joint =
        |f: &dyn Fn(usize) -> Result<Vec<Line<'static>>>| -> Result<Vec<Vec<Line<'static>>>> {
            (1..=n).map(f).collect()
        };
    let deg =
        |v: &[f64]| -> Vec<(f64, f64)> { t.iter().zip(v).map(|(t, v)| (*t, v * DEG)).collect() };
    let angles = per_joint(&|j| {
        let z = traj.col(&format!("z{j}"))?;
        let q = traj.col(&format!("q{j}"))?;
        // Desired dashed, drawn above actual: where they agree both show.
        Ok(vec![
            Line::solid("actual q", deg(q), COLORS[1]),
            Line::dashed("desired z", deg(z), COLORS[0]),
        ])
    })?;
    let plain = Layout::default();
    let errors = per_joint(&|j| {
        let z = traj.col(&format!("z{j}"))?;
        let q = traj.col(&format!("q{j}"))?;
        let e: Vec<f64> = z.iter().zip(q).map(|(z, q)| z - q).collect();
        Ok(vec![Line::solid("error z − q", deg(&e), COLORS[1])])
    })?;
    // Scaled to t ≥ 1 s, the window of the summary's errors; the start-up beside it.
    let split = Layout {
        captions: None,
        split_at: Some(crate::summary::ERROR_WINDOW_START_S),
    };
    let torques = per_joint(&|j| {
        let tau = traj.col(&format!("tau{j}"))?;
        let mnm = t.iter().zip(tau).map(|(t, v)| (*t, v * 1e3)).collect();
        Ok(vec![Line::solid("torque τ", mnm, COLORS[2])])
    })?;
    let jobs: [Job; 3] = [
        ("angles", "joint angles", "angle [deg]", &angles, &plain),
        ("errors", "tracking error", "error [deg]", &errors, &split),
        (
            "torques",
            "joint torques",
            "torque [mN m]",
            &torques,
            &plain,
        ),
    ];
    draw_all(dir, &name, &what, &jobs)
}

/// Draw `jobs` and the latency figures of the run in `dir`; their paths, in that order.
fn draw_all(dir: &Path, name: &str, what: &str, jobs: &[Job]) -> Result<Vec<PathBuf>> {
    let figure = |file: &str, title: &str, axis: &str, rows: &[Vec<Line<'static>>], l: &Layout| {
        let p = dir.join(format!("{file}.png"));
        panels::panels(&p, &format!("{name}: {title} — {what}"), axis, rows, l).map(|()| p)
    };
    // Each figure is drawn on a thread of its own (drawing them one after the other was a
    // fifth of the main job's wall time).
    std::thread::scope(|s| {
        // Process runs: latency and jitter from the per-stream stamps.
        let latency = s.spawn(|| latency::latency_and_jitter(dir, name, what));
        let drawn: Vec<_> = jobs
            .iter()
            .map(|&(file, title, axis, rows, l)| {
                s.spawn(move || figure(file, title, axis, rows, l))
            })
            .collect();
        // A drawing that panicked panics here, as it would have drawn on this thread.
        let join = |h: std::thread::ScopedJoinHandle<'_, _>| {
            h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))
        };
        let mut out = Vec::new();
        for h in drawn {
            out.push(join(h)?);
        }
        out.extend(
            latency
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e))?,
        );
        Ok(out)
    })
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
