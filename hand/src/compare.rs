//! `hand compare [--config FILE] [--finger F] [--variants a,b,…] [--robustness] [--out DIR]`:
//! every controller variant on the same case in-process, one table (per joint RMS and max error
//! over t ≥ 1 s, final error, peak torque, peak torque rate, step median), written as
//! `compare.json` and `compare.csv` with one error figure and one torque figure, every variant
//! overlaid. `--robustness` also runs each variant on a fixed set of wrong plants
//! ([`PERTURBATIONS`]) and tabulates the worst joint's max error (`robustness.csv`).

use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use clap::Args;
use serde::Serialize;
use shared::config::{self, Config, Hand};
use shared::sdre::Variant;

use crate::base::failure::{runtime, usage, Failure};
use crate::inprocess::{run_in_process, Row};
use crate::summary::{summarise, RunLabel};

#[derive(Debug, Args, Serialize)]
pub struct CompareArgs {
    /// Configuration (default: the built-in thumb-sine-preview).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The finger of a hand to compare on (required when it has several).
    #[arg(long)]
    pub finger: Option<String>,
    /// Variants to compare, comma separated (default: preview, thesis, infinite,
    /// computed-torque, lqr).
    #[arg(long, value_delimiter = ',')]
    pub variants: Vec<Variant>,
    /// Also run every variant on the fixed set of wrong plants and tabulate the errors.
    #[arg(long)]
    pub robustness: bool,
    /// Directory for the table and figures (default: runs/compare-<name>-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an --out directory that exists and is not empty (files of the same names
    /// are replaced); without it such a directory is refused.
    #[arg(long, requires = "out")]
    pub overwrite: bool,
}

const DEFAULT_VARIANTS: [Variant; 5] = [
    Variant::Preview,
    Variant::Thesis,
    Variant::Infinite,
    Variant::ComputedTorque,
    Variant::Lqr,
];

/// The wrong plants of `--robustness`: a name and the `[plant]` keys that make it.
pub const PERTURBATIONS: [(&str, &str); 10] = [
    ("nominal", ""),
    ("mass +20%", "mass_scale = 1.2"),
    ("mass -20%", "mass_scale = 0.8"),
    ("inertia +30%", "inertia_scale = 1.3"),
    ("inertia -30%", "inertia_scale = 0.7"),
    ("viscous 1e-3", "viscous_friction = 0.001"),
    ("coulomb 1e-3", "coulomb_friction = 0.001"),
    ("delay 1", "delay_periods = 1"),
    ("noise", "angle_noise = 1e-4\nrate_noise = 0.01\nseed = 1"),
    (
        "all",
        "mass_scale = 1.2\ninertia_scale = 1.3\ncoulomb_friction = 0.001\ndelay_periods = 1",
    ),
];

/// One variant's line for one joint.
#[derive(Debug, Clone, Serialize)]
pub struct Line {
    pub variant: String,
    pub joint: usize,
    pub rms_error_deg: f64,
    pub max_error_deg: f64,
    pub final_error_deg: f64,
    pub peak_torque_nm: f64,
    /// Largest |τ(k+1) − τ(k)| / period (N m/s).
    pub peak_torque_rate_nm_s: f64,
    pub step_median_us: f64,
}

/// The worst joint's max error of a variant on a wrong plant.
#[derive(Debug, Clone, Serialize)]
pub struct Robust {
    pub perturbation: String,
    pub plant: String,
    pub variant: String,
    /// `None` when the run failed (the controller or the plant gave up).
    pub max_error_deg: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct CompareReport {
    #[serde(flatten)]
    pub meta: crate::meta::BenchMeta,
    pub case: String,
    pub lines: Vec<Line>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub robustness: Vec<Robust>,
}

pub fn compare(args: &CompareArgs) -> Result<(), Failure> {
    let meta = crate::meta::BenchMeta::bench("compare", args);
    let mut cfg = case(args)?;
    // Every variant solves on the period's measured state, so that the step column is the
    // whole solve of each (gains computed ahead would leave only the law to time).
    cfg.prediction.schedule = config::Schedule::Measured;
    let variants = if args.variants.is_empty() {
        DEFAULT_VARIANTS.to_vec()
    } else {
        args.variants.clone()
    };
    let name = format!("compare-{}", cfg.name);
    let out = crate::base::run_dir::claim(args.out.as_deref(), args.overwrite, &name)?;
    crate::base::run_dir::create(&out)?;
    let mut lines = Vec::new();
    let mut runs = Vec::new();
    for v in &variants {
        let mut c = cfg.clone();
        c.variant = *v;
        let rows = run_in_process(&c, |_, _| {}).map_err(runtime)?;
        lines.extend(lines_of(&c, &rows));
        runs.push((v.name(), rows));
    }
    print!("{}", table(&cfg, &lines));
    let robustness = if args.robustness {
        robustness(&cfg, &variants)?
    } else {
        Vec::new()
    };
    let report = CompareReport {
        meta,
        case: cfg.name.clone(),
        lines,
        robustness,
    };
    write_files(&out, &report, &runs, cfg.joints(), cfg.period).map_err(runtime)?;
    println!(
        "wrote {}/{{compare.json,compare.csv,errors.png,torques.png}}",
        out.display()
    );
    Ok(())
}

/// The configuration of the case (one finger).
fn case(args: &CompareArgs) -> Result<Config, Failure> {
    let (hand, origin) = match &args.config {
        Some(p) => (config::load_hand(p).map_err(usage)?, p.clone()),
        None => (
            Hand::from(config::builtin_default()),
            "the built-in default".into(),
        ),
    };
    hand.select(args.finger.as_deref(), &origin).map_err(usage)
}

fn lines_of(cfg: &Config, rows: &[Row]) -> Vec<Line> {
    let label = RunLabel {
        name: &cfg.name,
        finger: &cfg.finger_name,
        reference: &cfg.reference_name,
        variant: cfg.variant.name(),
    };
    let s = summarise(&label, rows, cfg.joints());
    s.joints
        .iter()
        .map(|j| {
            let k = j.joint - 1;
            let rate = rows
                .windows(2)
                .map(|w| (w[1].tau[k] - w[0].tau[k]).abs() / cfg.period)
                .fold(0.0, f64::max);
            Line {
                variant: cfg.variant.name().to_string(),
                joint: j.joint,
                rms_error_deg: j.rms_error_deg,
                max_error_deg: j.max_error_deg,
                final_error_deg: j.final_error_deg,
                peak_torque_nm: j.peak_torque_nm,
                peak_torque_rate_nm_s: rate,
                step_median_us: s.step_time_median_us,
            }
        })
        .collect()
}

fn table(cfg: &Config, lines: &[Line]) -> String {
    let mut s = format!(
        "{}: {} finger, {} reference, errors over t >= 1 s\n{:<16} {:>5} {:>10} {:>10} {:>10} {:>11} {:>13} {:>9}\n",
        cfg.name, cfg.finger_name, cfg.reference_name, "variant", "joint", "rms [deg]", "max [deg]",
        "final [deg]", "peak τ [N m]", "peak τ̇ [N m/s]", "step [µs]"
    );
    for l in lines {
        s += &format!(
            "{:<16} {:>5} {:>10.4} {:>10.4} {:>10.4} {:>11.5} {:>13.3} {:>9.2}\n",
            l.variant,
            l.joint,
            l.rms_error_deg,
            l.max_error_deg,
            l.final_error_deg,
            l.peak_torque_nm,
            l.peak_torque_rate_nm_s,
            l.step_median_us
        );
    }
    s
}

/// Every variant on every wrong plant: the worst joint's max error.
fn robustness(cfg: &Config, variants: &[Variant]) -> Result<Vec<Robust>, Failure> {
    let mut out = Vec::new();
    for (name, keys) in PERTURBATIONS {
        let plant = perturbed(cfg, keys)?;
        for v in variants {
            let mut c = plant.clone();
            c.variant = *v;
            let worst = run_in_process(&c, |_, _| {}).ok().map(|rows| {
                lines_of(&c, &rows)
                    .iter()
                    .map(|l| l.max_error_deg)
                    .fold(0.0, f64::max)
            });
            out.push(Robust {
                perturbation: name.to_string(),
                plant: keys.replace('\n', "; "),
                variant: v.name().to_string(),
                max_error_deg: worst,
            });
        }
    }
    print!("{}", robustness_table(&out, variants));
    Ok(out)
}

/// `cfg` with the `[plant]` keys (validated like a file's).
pub fn perturbed(cfg: &Config, keys: &str) -> Result<Config, Failure> {
    let table: config::PlantToml = toml::from_str(keys)
        .map_err(|e| anyhow!("perturbation `{keys}`: {e}"))
        .map_err(runtime)?;
    let mut p = config::Problems::new(Path::new("the robustness set"));
    let pert = table.validate(cfg.joints(), &mut p);
    let pert = p.finish(pert).map_err(runtime)?;
    let mut c = cfg.clone();
    c.plant = pert;
    Ok(c)
}

fn robustness_table(rows: &[Robust], variants: &[Variant]) -> String {
    let mut s = format!(
        "\nrobustness: worst joint's max error [deg] over t >= 1 s\n{:<14}",
        "plant"
    );
    for v in variants {
        s += &format!(" {:>16}", v.name());
    }
    s.push('\n');
    for chunk in rows.chunks(variants.len()) {
        s += &format!("{:<14}", chunk[0].perturbation);
        for r in chunk {
            s += &match r.max_error_deg {
                Some(e) => format!(" {e:>16.4}"),
                None => format!(" {:>16}", "failed"),
            };
        }
        s.push('\n');
    }
    s
}

/// `compare.json`, `compare.csv`, `robustness.csv` (with `--robustness`) and the figures.
fn write_files(
    out: &Path,
    report: &CompareReport,
    runs: &[(&str, Vec<Row>)],
    joints: usize,
    period: f64,
) -> anyhow::Result<()> {
    let json = out.join("compare.json");
    std::fs::write(&json, serde_json::to_string_pretty(report)? + "\n")
        .with_context(|| format!("writing {}", json.display()))?;
    write_csv(&out.join("compare.csv"), &report.lines)?;
    if !report.robustness.is_empty() {
        write_csv(&out.join("robustness.csv"), &report.robustness)?;
    }
    let deg = 180.0 / std::f64::consts::PI;
    let series = |f: &dyn Fn(&Row, usize) -> f64| -> Vec<Vec<crate::plot::Line>> {
        (0..joints)
            .map(|j| {
                runs.iter()
                    .enumerate()
                    .map(|(i, (name, rows))| {
                        let pts = rows.iter().map(|r| (r.t, f(r, j))).collect();
                        crate::plot::Line::solid(name, pts, crate::plot::color(i))
                    })
                    .collect()
            })
            .collect()
    };
    let title = format!("{}: every variant", report.case);
    // |error| on a log axis: a diverging variant (the thesis' own to 190°) and one tracking to
    // 1e-3° are both read off the same figure.
    crate::plot::log_panels(
        &out.join("errors.png"),
        &format!("{title}, tracking error |z − q|"),
        "|z − q| [deg]",
        &series(&|r, j| (r.z[j] - r.q[j]) * deg),
        1e-6,
    )?;
    crate::plot::figure(
        &out.join("torques.png"),
        &format!("{title}, torque (period {period} s)"),
        "τ [N m]",
        &series(&|r, j| r.tau[j]),
        &crate::plot::Layout::default(),
    )?;
    Ok(())
}

fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> anyhow::Result<()> {
    let mut w =
        ::csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    for r in rows {
        w.serialize(r)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))
}
