//! `hand identify RUN_DIR [--finger F] [--out FILE] [--predict FILE]`: the base parameters of
//! the run's finger from its `state.csv` and `command.csv` (a hand's: finger F's, in its
//! subdirectory), and the run's configuration with the identified links.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use clap::Args;
use shared::config::{self, Config};
use shared::model::Link;

use crate::base::failure::{runtime, usage, Failure};
use crate::identify::fit::{self, Samples};
use crate::identify::regressor::{self, PER_LINK, UNITS};

#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// A run directory (`hand sim` or `hand run` of one finger): its `config.toml`,
    /// `state.csv` and `command.csv`.
    pub run: PathBuf,
    /// The finger of a hand's run (its files are in RUN/F/); required when the hand has several.
    #[arg(long)]
    pub finger: Option<String>,
    /// Where the identified configuration is written (default: RUN/identified.toml). An
    /// existing file is not replaced.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Instead of fitting: how well FILE's finger predicts the run's torques (RMS, N m and %).
    #[arg(long)]
    pub predict: Option<PathBuf>,
}

pub fn identify(args: IdentifyArgs) -> Result<(), Failure> {
    let args = &args;
    let (cfg, hand) = run_config(&args.run.join("config.toml"), args.finger.as_deref())?;
    let files = if hand {
        args.run.join(&cfg.finger_name)
    } else {
        args.run.clone()
    };
    let samples = read_samples(&files, cfg.joints()).map_err(usage)?;
    let lengths: Vec<f64> = cfg.finger.links().iter().map(|l| l.length).collect();
    let (y, b) = fit::stack(&lengths, &samples);
    if let Some(model) = &args.predict {
        let (other, _) = run_config(model, args.finger.as_deref())?;
        if other.joints() != cfg.joints() {
            return Err(usage(anyhow!(
                "{}: {} joints, the run's finger has {}",
                model.display(),
                other.joints(),
                cfg.joints()
            )));
        }
        let e = fit::prediction_rms(&y, &b, &regressor::base_of(other.finger.links()));
        let t = fit::torque_rms(&b);
        // Impulses over a window of WINDOW periods: per period, a torque.
        let dt = fit::WINDOW as f64 * cfg.period;
        println!(
            "{} predicts {}'s torques within {:.3e} N m RMS ({:.2} % of their RMS {:.3e} N m) over {} samples",
            model.display(),
            args.run.display(),
            e / dt,
            100.0 * e / t,
            t / dt,
            samples.t.len()
        );
        return Ok(());
    }
    let model_base = regressor::base_of(cfg.finger.links());
    let found = fit::fit(&y, &b, &fit::scales(&model_base, &y, &b)).map_err(|u| {
        let names: Vec<String> = u.parameters.iter().map(|&i| fit::name(i)).collect();
        usage(anyhow!(
            "{}: the run does not determine {} (condition number {:.1e}); the finger must move \
             through its range at varied rates: record a run with reference.kind = \
             \"excitation\" (docs/controller.md, \"Identification\")",
            args.run.display(),
            names.join(", "),
            u.condition
        ))
    })?;
    report(&cfg, &model_base, &found, samples.t.len());
    let links = regressor::links_from_base(cfg.finger.links(), &found.estimate).map_err(
        |(link, what)| {
            usage(anyhow!(
                "{}: the fitted parameters give link {link} a {what} ≤ 0 with the model's \
                 centre of mass: no finger of these lengths explains the run",
                args.run.display()
            ))
        },
    )?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.run.join("identified.toml"));
    let doc = args.run.join("config.toml");
    write_identified(&doc, &cfg.finger_name, &out, &links).map_err(runtime)?;
    println!("wrote {}", out.display());
    Ok(())
}

/// The configuration of the run's finger (`finger` of a hand), and whether it is a hand of
/// several.
fn run_config(path: &Path, finger: Option<&str>) -> Result<(Config, bool), Failure> {
    let hand = config::load_hand(path).map_err(|e| usage(anyhow!("{e}")))?;
    let several = hand.fingers.len() > 1;
    let cfg = hand
        .select(finger, path)
        .map_err(|e| usage(anyhow!("{e}")))?;
    Ok((cfg, several))
}

/// The table of estimates against the model's values.
fn report(cfg: &Config, model: &[f64], f: &fit::Fit, samples: usize) {
    println!(
        "{}: {} samples ({} equations, one per joint and window of {} periods), condition number {:.1}, residual {:.3e} N m s RMS ({:.2} % of the torque impulses' {:.3e})",
        cfg.name,
        samples,
        f.equations,
        fit::WINDOW,
        f.condition,
        f.residual_rms,
        100.0 * f.residual_rms / f.torque_rms,
        f.torque_rms
    );
    println!(
        "{:<30} {:>13} {:>11} {:>13}",
        "base parameter", "estimate", "std error", "model"
    );
    for (i, (e, s)) in f.estimate.iter().zip(&f.standard_error).enumerate() {
        println!(
            "{:<30} {e:>13.5e} {s:>11.2e} {:>13.5e}",
            format!("{} [{}]", fit::name(i), UNITS[i % PER_LINK]),
            model[i]
        );
    }
    println!(
        "first moment = m l + L Σ(masses beyond), inertia = I + m l² + L² Σ(masses beyond): the \
         masses are not separated from the centres of mass; the links below keep the model's \
         centres of mass (and lengths)"
    );
}

/// The samples of `dir`'s `state.csv` and `command.csv` at the periods both have, in order.
fn read_samples(dir: &Path, joints: usize) -> anyhow::Result<Samples> {
    let states = read_rows(&dir.join("state.csv"), &["t"], &["q", "qd"], joints)?;
    let commands = read_rows(&dir.join("command.csv"), &[], &["tau"], joints)?;
    let mut s = Samples::default();
    for (k, st) in &states {
        let Some(c) = commands.get(k) else { continue };
        s.k.push(*k);
        s.t.push(st[0]);
        s.q.push(st[1..1 + joints].to_vec());
        s.qd.push(st[1 + joints..1 + 2 * joints].to_vec());
        s.tau.push(c[..joints].to_vec());
    }
    if s.t.len() < 2 * fit::WINDOW {
        return Err(anyhow!(
            "{}: {} periods with both a state and a command; identification needs at least {}",
            dir.display(),
            s.t.len(),
            2 * fit::WINDOW
        ));
    }
    Ok(s)
}

/// Per period k: the `scalars`, then `<prefix><j>` for j = 1 … `joints` of every prefix.
fn read_rows(
    path: &Path,
    scalars: &[&str],
    prefixes: &[&str],
    joints: usize,
) -> anyhow::Result<BTreeMap<u64, Vec<f64>>> {
    let text = shared::files::read_text(path, shared::files::MAX_RECORDED_BYTES)
        .with_context(|| format!("reading {}", path.display()))?;
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header = r
        .headers()
        .with_context(|| path.display().to_string())?
        .clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| anyhow!("{}: no column `{name}`", path.display()))
    };
    let k_col = col("k")?;
    let mut cols: Vec<usize> = scalars.iter().map(|n| col(n)).collect::<Result<_, _>>()?;
    for p in prefixes {
        for j in 1..=joints {
            cols.push(col(&format!("{p}{j}"))?);
        }
    }
    let mut out = BTreeMap::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.with_context(|| format!("{} row {}", path.display(), line + 2))?;
        let num = |c: usize| -> anyhow::Result<f64> {
            let v: f64 = rec.get(c).unwrap_or("").trim().parse().map_err(|_| {
                anyhow!(
                    "{} row {}: `{}` is not a number",
                    path.display(),
                    line + 2,
                    rec.get(c).unwrap_or("")
                )
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(anyhow!(
                    "{} row {}: a non-finite value",
                    path.display(),
                    line + 2
                ))
            }
        };
        let k = num(k_col)? as u64;
        out.insert(
            k,
            cols.iter()
                .map(|&c| num(c))
                .collect::<anyhow::Result<_>>()?,
        );
    }
    Ok(out)
}

/// The run's configuration with finger `name`'s links replaced by `links` (its preset dropped)
/// and no `[plant]` (the identified model is the finger now), written to `out` (never over an
/// existing file).
fn write_identified(
    run_config: &Path,
    name: &str,
    out: &Path,
    links: &[Link],
) -> anyhow::Result<()> {
    let text = shared::files::read_text(run_config, shared::files::MAX_CONFIG_BYTES)?;
    let mut doc: toml::Table = toml::from_str(&text)?;
    doc.remove("plant");
    let set = |t: &mut toml::Table| -> anyhow::Result<()> {
        t.remove("preset");
        t.insert("links".into(), toml::Value::try_from(links)?);
        Ok(())
    };
    let missing = || anyhow!("{}: no [finger] `{name}`", run_config.display());
    match doc.get_mut("finger") {
        Some(toml::Value::Table(t)) => set(t)?,
        Some(toml::Value::Array(fingers)) => {
            let t = fingers
                .iter_mut()
                .filter_map(|f| f.as_table_mut())
                .find(|f| f.get("name").and_then(|n| n.as_str()) == Some(name))
                .ok_or_else(missing)?;
            set(t)?
        }
        _ => return Err(missing()),
    }
    let body = format!(
        "# Finger `{name}` identified by `hand identify` from {}.\n{}",
        run_config.parent().unwrap_or(Path::new(".")).display(),
        toml::to_string(&doc)?
    );
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(out)
        .with_context(|| {
            format!(
                "{}: not written (an existing file is never replaced)",
                out.display()
            )
        })?;
    std::io::Write::write_all(&mut file, body.as_bytes()).with_context(|| out.display().to_string())
}
