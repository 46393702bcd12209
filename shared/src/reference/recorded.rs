//! Recorded references: joint angles sampled from a person (a data glove's CSV export, a motion
//! capture), interpolated by a shape-preserving piecewise cubic Hermite interpolant (PCHIP:
//! Fritsch & Carlson, "Monotone piecewise cubic interpolation", SIAM J. Numer. Anal. 17(2),
//! 1980, with the Fritsch–Butland weighted harmonic-mean slopes and the three-point end slopes
//! of MATLAB's `pchip`). Between two samples the curve never leaves their range (no overshoot),
//! it is C¹, and its rates and accelerations come from the same cubic. Before the first sample
//! it holds the first, after the last it holds the last (rate and acceleration 0).
//!
//! The file: a header `t,<finger>.<joint>,…` (joints numbered from 1, e.g. `index.2`), then
//! one row per sample, time in seconds strictly increasing, angles in the configured unit.
//! Lines starting with `#` are comments.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The unit of a recorded file's angles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    Rad,
    Deg,
}

impl Unit {
    fn to_rad(self, v: f64) -> f64 {
        match self {
            Unit::Rad => v,
            Unit::Deg => v.to_radians(),
        }
    }
}

/// A recorded file that cannot be used: the line at fault (1 is the header) and why.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{}{message}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
pub struct RecordedError {
    pub line: Option<u64>,
    pub message: String,
}

fn fail<T>(line: Option<u64>, message: impl Into<String>) -> Result<T, RecordedError> {
    Err(RecordedError {
        line,
        message: message.into(),
    })
}

/// A file's columns as read: the times, and per named column its values and the line of
/// each row.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub t: Vec<f64>,
    pub lines: Vec<u64>,
    pub columns: Vec<(String, Vec<f64>)>,
}

/// Most rows a recorded file may have (10 000 s at 1 kHz).
pub const MAX_ROWS: usize = 10_000_000;

impl Table {
    /// Read a recorded file: every value finite, time strictly increasing, at least two rows.
    pub fn read(path: &Path) -> Result<Table, RecordedError> {
        let text = crate::files::read_text(path, crate::files::MAX_RECORDED_BYTES)
            .or_else(|e| fail(None, format!("cannot read it: {e}")))?;
        Table::parse(&text)
    }

    /// [`Table::read`] on the text of a file.
    pub fn parse(text: &str) -> Result<Table, RecordedError> {
        let mut reader = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header = reader
            .headers()
            .or_else(|e| fail(Some(1), e.to_string()))?
            .clone();
        let names: Vec<String> = header.iter().map(str::to_string).collect();
        if names.first().map(String::as_str) != Some("t") {
            return fail(
                Some(1),
                "the first column must be `t` (time in s), then one column per joint",
            );
        }
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return fail(Some(1), format!("column `{n}` appears twice"));
            }
        }
        let mut table = Table {
            t: Vec::new(),
            lines: Vec::new(),
            columns: names[1..].iter().map(|n| (n.clone(), Vec::new())).collect(),
        };
        for record in reader.records() {
            let record = record.or_else(|e| {
                let line = e.position().map(|p| p.line());
                match e.kind() {
                    csv::ErrorKind::UnequalLengths {
                        expected_len, len, ..
                    } => fail(line, format!("{len} fields; the header has {expected_len}")),
                    _ => fail(line, e.to_string()),
                }
            })?;
            let line = record.position().map_or(0, |p| p.line());
            table.push_row(&record, &names, line)?;
        }
        if table.t.len() < 2 {
            let line = table.lines.last().copied().unwrap_or(1);
            return fail(
                Some(line),
                format!("needs at least two samples, has {}", table.t.len()),
            );
        }
        Ok(table)
    }

    fn push_row(
        &mut self,
        record: &csv::StringRecord,
        names: &[String],
        line: u64,
    ) -> Result<(), RecordedError> {
        if self.t.len() >= MAX_ROWS {
            return fail(Some(line), format!("more than {MAX_ROWS} samples"));
        }
        let mut values = record
            .iter()
            .zip(names)
            .map(|(field, name)| match field.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => fail(
                    Some(line),
                    format!("`{name}` is `{field}`, not a finite number"),
                ),
            });
        let t = values
            .next()
            .unwrap_or_else(|| fail(Some(line), "empty row"))?;
        if let Some(&last) = self.t.last() {
            if t <= last {
                return fail(
                    Some(line),
                    format!("time {t} s is not after the previous sample's {last} s"),
                );
            }
        }
        for (column, v) in self.columns.iter_mut().zip(values) {
            column.1.push(v?);
        }
        self.t.push(t);
        self.lines.push(line);
        Ok(())
    }
}

/// Recorded files read once for a whole hand: every finger takes its columns from the same
/// file, which is read and checked the first time a finger names it.
#[derive(Default)]
pub struct Tables(RefCell<Vec<(PathBuf, Read)>>);

/// A file as read: its table, or why it cannot be used.
type Read = Result<Rc<Table>, RecordedError>;

impl Tables {
    /// The table of `path`, read on first use.
    pub fn read(&self, path: &Path) -> Read {
        if let Some((_, r)) = self.0.borrow().iter().find(|(p, _)| p == path) {
            return r.clone();
        }
        let r = Table::read(path).map(Rc::new);
        self.0.borrow_mut().push((path.to_path_buf(), r.clone()));
        r
    }
}

/// One finger's recorded reference: the sample times and, per joint, the angles (rad) and the
/// interpolant's slopes at the samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    t: Vec<f64>,
    q: Vec<Vec<f64>>,
    slope: Vec<Vec<f64>>,
}

/// The fingers of a hand as a recorded file names them: name, joint limits (rad) per joint.
pub struct HandJoints<'a> {
    pub fingers: Vec<(&'a str, Vec<(f64, f64)>)>,
}

impl Recorded {
    /// From per-joint angles (rad) at strictly increasing times `t` (at least two).
    pub fn new(t: Vec<f64>, q: Vec<Vec<f64>>) -> Recorded {
        let slope = q.iter().map(|y| pchip_slopes(&t, y)).collect();
        Recorded { t, q, slope }
    }

    /// The columns of `finger` in `table`, in `unit`, checked against the hand: every column
    /// names a joint of one of its fingers, every joint of `finger` has its column, and every
    /// angle is within its joint's limits.
    pub fn from_table(
        table: &Table,
        finger: &str,
        unit: Unit,
        hand: &HandJoints,
    ) -> Result<Recorded, RecordedError> {
        for (name, _) in &table.columns {
            let known = name.split_once('.').is_some_and(|(f, j)| {
                hand.fingers.iter().any(|(n, limits)| {
                    *n == f
                        && j.parse::<usize>()
                            .is_ok_and(|j| (1..=limits.len()).contains(&j))
                })
            });
            if !known {
                return fail(Some(1), format!("column `{name}` names no joint of the hand's fingers ({}); columns are `<finger>.<joint>`, joints from 1", finger_list(hand)));
            }
        }
        let Some((_, limits)) = hand.fingers.iter().find(|(n, _)| *n == finger) else {
            return fail(None, format!("the hand has no finger `{finger}`"));
        };
        let mut q = Vec::with_capacity(limits.len());
        for (j, &(min, max)) in limits.iter().enumerate() {
            let name = format!("{finger}.{}", j + 1);
            let Some((_, values)) = table.columns.iter().find(|(n, _)| *n == name) else {
                return fail(
                    Some(1),
                    format!("no column `{name}` (every joint of `{finger}` needs one)"),
                );
            };
            let rad: Vec<f64> = values.iter().map(|&v| unit.to_rad(v)).collect();
            if let Some(i) = rad.iter().position(|&v| !(min..=max).contains(&v)) {
                return fail(
                    Some(table.lines[i]),
                    format!(
                        "`{name}` = {} is outside the joint's limits [{}, {}] {}",
                        values[i],
                        unit_of(min, unit),
                        unit_of(max, unit),
                        if unit == Unit::Deg { "°" } else { "rad" }
                    ),
                );
            }
            q.push(rad);
        }
        Ok(Recorded::new(table.t.clone(), q))
    }

    pub fn joints(&self) -> usize {
        self.q.len()
    }

    /// Time of the last sample (s).
    pub fn end(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// Angle, rate and acceleration of joint `k` at time `time`.
    pub fn joint(&self, k: usize, time: f64) -> (f64, f64, f64) {
        let Some(y) = self.q.get(k) else {
            return (f64::NAN, f64::NAN, f64::NAN);
        };
        let i = self.t.partition_point(|&x| x <= time);
        if i == 0 {
            return (y[0], 0.0, 0.0);
        }
        if i == self.t.len() {
            return (y[i - 1], 0.0, 0.0);
        }
        let d = &self.slope[k];
        hermite(
            (self.t[i - 1], self.t[i]),
            (y[i - 1], y[i]),
            (d[i - 1], d[i]),
            time,
        )
    }
}

fn finger_list(hand: &HandJoints) -> String {
    let names: Vec<String> = hand
        .fingers
        .iter()
        .map(|(n, l)| format!("{n}: {} joints", l.len()))
        .collect();
    names.join(", ")
}

fn unit_of(rad: f64, unit: Unit) -> String {
    let v = match unit {
        Unit::Rad => rad,
        Unit::Deg => rad.to_degrees(),
    };
    format!("{v:.4}")
}

/// The cubic Hermite segment on [t0, t1] through (y0, y1) with slopes (d0, d1): value, first
/// and second derivative at `time`.
fn hermite(t: (f64, f64), y: (f64, f64), d: (f64, f64), time: f64) -> (f64, f64, f64) {
    let h = t.1 - t.0;
    let s = (time - t.0) / h;
    let (s2, s3) = (s * s, s * s * s);
    let q = (2.0 * s3 - 3.0 * s2 + 1.0) * y.0
        + (s3 - 2.0 * s2 + s) * h * d.0
        + (-2.0 * s3 + 3.0 * s2) * y.1
        + (s3 - s2) * h * d.1;
    let qd = (6.0 * s2 - 6.0 * s) * (y.0 - y.1) / h
        + (3.0 * s2 - 4.0 * s + 1.0) * d.0
        + (3.0 * s2 - 2.0 * s) * d.1;
    let qdd = (12.0 * s - 6.0) * (y.0 - y.1) / (h * h)
        + ((6.0 * s - 4.0) * d.0 + (6.0 * s - 2.0) * d.1) / h;
    (q, qd, qdd)
}

/// PCHIP slopes at the samples: zero at a local extremum or a flat piece, else the weighted
/// harmonic mean of the neighbouring secants; at the ends a three-point estimate kept of the
/// secant's sign and within three secants (so no end segment overshoots).
pub fn pchip_slopes(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len();
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    if n == 2 {
        return vec![delta[0], delta[0]];
    }
    let mut d = vec![0.0; n];
    for k in 1..n - 1 {
        let (a, b) = (delta[k - 1], delta[k]);
        if a * b > 0.0 {
            let w1 = 2.0 * h[k] + h[k - 1];
            let w2 = h[k] + 2.0 * h[k - 1];
            d[k] = (w1 + w2) / (w1 / a + w2 / b);
        }
    }
    d[0] = end_slope(h[0], h[1], delta[0], delta[1]);
    d[n - 1] = end_slope(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
    d
}

/// The shape-preserving three-point end slope (Moler, Numerical Computing with MATLAB, §3.4).
fn end_slope(h0: f64, h1: f64, del0: f64, del1: f64) -> f64 {
    let d = ((2.0 * h0 + h1) * del0 - h0 * del1) / (h0 + h1);
    if d.signum() != del0.signum() || del0 == 0.0 {
        0.0
    } else if del0.signum() != del1.signum() && d.abs() > 3.0 * del0.abs() {
        3.0 * del0
    } else {
        d
    }
}
