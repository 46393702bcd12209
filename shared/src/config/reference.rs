//! `[reference]`: the desired trajectory z(t), applied per joint.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::problems::Problems;
use crate::reference::excitation::{Excitation, ExcitationSpec, MAX_HARMONICS};
use crate::reference::recorded::{HandJoints, Recorded, Tables, Unit};
use crate::reference::{PerJoint, Reference};

/// What a reference is checked against: the finger, the hand it belongs to (a recorded file
/// names the joints of every finger), and the directory relative file names start from.
pub struct RefContext<'a> {
    pub finger: &'a str,
    pub hand: &'a HandJoints<'a>,
    pub dir: &'a Path,
    /// The recorded files already read for this hand.
    pub tables: &'a Tables,
}

fn zero() -> PerJoint {
    PerJoint::All(0.0)
}
fn one() -> PerJoint {
    PerJoint::All(1.0)
}
fn thesis_frequency() -> PerJoint {
    PerJoint::All(1.0 / std::f64::consts::TAU)
}
fn excitation_frequency() -> f64 {
    0.2
}
fn excitation_harmonics() -> usize {
    5
}
fn excitation_rate() -> f64 {
    2.0
}
fn excitation_fill() -> f64 {
    0.8
}
fn excitation_seed() -> u64 {
    1
}
fn thesis_cubic() -> [PerJoint; 4] {
    [
        PerJoint::All(0.0),
        PerJoint::All(0.0),
        PerJoint::All(-0.048),
        PerJoint::All(0.0058),
    ]
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ReferenceToml {
    /// z = c0 + c1 t + c2 t² + c3 t³ per joint; default the thesis' [0, 0, −0.048, 0.0058].
    Cubic {
        #[serde(default = "thesis_cubic")]
        coefficients: [PerJoint; 4],
    },
    /// z = offset + amplitude sin(2π frequency_hz t + phase); defaults: the thesis' sin t.
    Sine {
        #[serde(default = "one")]
        amplitude: PerJoint,
        #[serde(default = "thesis_frequency")]
        frequency_hz: PerJoint,
        #[serde(default = "zero")]
        phase: PerJoint,
        #[serde(default = "zero")]
        offset: PerJoint,
    },
    /// Constant pose (rad).
    Hold { pose: PerJoint },
    /// Minimum-jerk move from `from` to `to` (rad) starting at `start` (s) for `duration` (s).
    MinJerk {
        from: PerJoint,
        to: PerJoint,
        #[serde(default)]
        start: f64,
        duration: f64,
    },
    /// Angles recorded from a person: a CSV file (`t`, then `<finger>.<joint>` columns),
    /// interpolated shape-preserving, held at the last sample after its end.
    Recorded {
        /// The CSV file, relative to the configuration file's directory.
        file: PathBuf,
        /// `rad` or `deg`: the unit of the file's angles.
        unit: Unit,
    },
    /// For identification: per joint a band-limited Fourier series about the middle of the
    /// joint's range (`shared::reference::excitation`).
    Excitation {
        /// f₀ (Hz), above 0, up to 10: the series repeats every 1/f₀ s.
        #[serde(default = "excitation_frequency")]
        base_frequency_hz: f64,
        /// H, 1 to 10: harmonics f₀ … H f₀.
        #[serde(default = "excitation_harmonics")]
        harmonics: usize,
        /// The largest joint rate (rad/s), above 0, up to 50.
        #[serde(default = "excitation_rate")]
        peak_rate: f64,
        /// The share of each joint's half range the motion covers, above 0, up to 1.
        #[serde(default = "excitation_fill")]
        fill: f64,
        /// The coefficients' seed (another seed, another motion).
        #[serde(default = "excitation_seed")]
        seed: u64,
        /// Each joint's [min, max] (rad) to move within (default: the joints' limits; required
        /// for a joint without).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        range: Option<Vec<[f64; 2]>>,
    },
}

/// Largest |angle| a reference may name (rad): 10 rad, about 573°, beyond any finger joint
/// (a larger one is a typo, and plotting it would be absurd).
pub const MAX_ANGLE: f64 = 10.0;
/// A sine's frequency and phase are only finite: a huge frequency gives non-finite rates,
/// which the controller refuses period by period (a failed step, tested), not a bad figure.
const UNBOUNDED: f64 = f64::INFINITY;
/// Largest |coefficient| of a cubic reference.
pub const MAX_COEFFICIENT: f64 = 1e6;

/// One number for all joints or one per joint, each finite with |v| ≤ `max` (`unit` in the
/// message).
fn per_joint(p: &mut Problems, key: &str, v: &PerJoint, joints: usize, max: f64, unit: &str) {
    if !v.len_ok(joints) {
        p.add(
            key,
            format!("give one number for all joints or a list of {joints}"),
        );
    } else if !v.all_finite() {
        p.add(key, "entries must be finite");
    } else if let Some(bad) = (0..joints).map(|k| v.get(k)).find(|x| x.abs() > max) {
        let bad = if bad.abs() < 1e6 {
            bad.to_string()
        } else {
            format!("{bad:e}")
        };
        p.add(key, format!("{bad} is outside ±{max}{unit}"));
    }
}

/// A hold pose within the joint limits of the context's finger.
fn check_pose(p: &mut Problems, n: usize, ctx: &RefContext, pose: &PerJoint) {
    let q: Vec<f64> = (0..n).map(|k| pose.get(k)).collect();
    if let Some((_, limits)) = ctx.hand.fingers.iter().find(|(f, _)| *f == ctx.finger) {
        super::limits::check_pose(p, "reference.pose", ctx.finger, &q, limits);
    }
}

/// A recorded reference of `n` joints from `file` (relative to the context's directory).
fn recorded(
    file: &Path,
    unit: Unit,
    n: usize,
    ctx: &RefContext,
    p: &mut Problems,
) -> Option<Reference> {
    let path = ctx.dir.join(file);
    let loaded = ctx
        .tables
        .read(&path)
        .and_then(|t| Recorded::from_table(&t, ctx.finger, unit, ctx.hand));
    match loaded {
        Ok(r) if r.joints() == n => Some(Reference::Recorded(Arc::new(r))),
        Ok(_) => None,
        Err(e) => {
            p.add("reference.file", format!("{}: {e}", path.display()));
            None
        }
    }
}

impl ReferenceToml {
    /// The excitation of the context's finger (`self` is one), its keys and its joints'
    /// ranges checked.
    fn excitation(&self, n: usize, ctx: &RefContext, p: &mut Problems) -> Option<Reference> {
        let ReferenceToml::Excitation {
            base_frequency_hz,
            harmonics,
            peak_rate,
            fill,
            seed,
            range,
        } = self
        else {
            return None;
        };
        let spec = ExcitationSpec {
            base_frequency_hz: *base_frequency_hz,
            harmonics: *harmonics,
            peak_rate: *peak_rate,
            fill: *fill,
            seed: *seed,
        };
        excitation(&spec, range.as_deref(), n, ctx, p)
    }
}

/// The excitation of the context's finger, its keys and its joints' limits checked.
fn excitation(
    spec: &ExcitationSpec,
    range: Option<&[[f64; 2]]>,
    n: usize,
    ctx: &RefContext,
    p: &mut Problems,
) -> Option<Reference> {
    let f = p.positive(
        "reference.base_frequency_hz",
        spec.base_frequency_hz,
        10.0,
        " Hz",
    );
    let r = p.positive("reference.peak_rate", spec.peak_rate, 50.0, " rad/s");
    let fill = p.positive("reference.fill", spec.fill, 1.0, "");
    if !(1..=MAX_HARMONICS).contains(&spec.harmonics) {
        p.add(
            "reference.harmonics",
            format!("must be 1 to {MAX_HARMONICS}, got {}", spec.harmonics),
        );
    }
    let limits: Vec<(f64, f64)> = match range {
        Some(r) if r.len() == n => r.iter().map(|[lo, hi]| (*lo, *hi)).collect(),
        Some(r) => {
            let m = format!("give one [min, max] per joint ({n}), got {}", r.len());
            p.add("reference.range", m);
            return None;
        }
        None => ctx
            .hand
            .fingers
            .iter()
            .find(|(f, _)| *f == ctx.finger)
            .map(|(_, l)| l.to_vec())?,
    };
    let bad = |(lo, hi): &(f64, f64)| !(lo.is_finite() && hi.is_finite() && lo < hi);
    if let Some(j) = limits.iter().take(n).position(bad) {
        let why = if range.is_some() {
            "must be finite with min < max, within ±10 rad"
        } else {
            "has no limits: give min_angle and max_angle, or reference.range"
        };
        p.add(
            if range.is_some() {
                "reference.range"
            } else {
                "reference.kind"
            },
            format!(
                "an excitation moves within each joint's range: {} joint {} {why}",
                ctx.finger,
                j + 1
            ),
        );
        return None;
    }
    if limits
        .iter()
        .any(|(lo, hi)| lo.abs() > MAX_ANGLE || hi.abs() > MAX_ANGLE)
    {
        p.add(
            "reference.range",
            format!("entries must be within ±{MAX_ANGLE} rad"),
        );
        return None;
    }
    let _ = (f?, r?, fill?);
    Some(Reference::Excitation(Arc::new(Excitation::new(
        spec,
        &limits[..n],
    ))))
}

impl ReferenceToml {
    /// The file a recorded reference names, relative to `dir` unless absolute.
    pub fn file(&self, dir: &Path) -> Option<PathBuf> {
        match self {
            ReferenceToml::Recorded { file, .. } => Some(dir.join(file)),
            _ => None,
        }
    }

    /// The same reference with its file named absolutely (for the document a run records).
    pub fn resolved(&self, dir: &Path) -> ReferenceToml {
        let mut r = self.clone();
        if let ReferenceToml::Recorded { file, .. } = &mut r {
            let path = dir.join(&*file);
            *file = std::fs::canonicalize(&path).unwrap_or(path);
        }
        r
    }

    /// The reference for a finger of `n` joints, and its kind's name.
    pub fn validate(
        &self,
        n: usize,
        ctx: &RefContext,
        p: &mut Problems,
    ) -> Option<(Reference, &'static str)> {
        let before = p.count();
        const RAD: &str = " rad";
        let r = match self {
            ReferenceToml::Cubic { coefficients } => {
                for (i, v) in coefficients.iter().enumerate() {
                    let key = format!("reference.coefficients[{i}]");
                    per_joint(p, &key, v, n, MAX_COEFFICIENT, "");
                }
                let c = coefficients.clone();
                (Reference::Cubic { c }, "cubic")
            }
            ReferenceToml::Sine {
                amplitude,
                frequency_hz,
                phase,
                offset,
            } => {
                per_joint(p, "reference.amplitude", amplitude, n, MAX_ANGLE, RAD);
                let f = frequency_hz;
                per_joint(p, "reference.frequency_hz", f, n, UNBOUNDED, " Hz");
                per_joint(p, "reference.phase", phase, n, UNBOUNDED, RAD);
                per_joint(p, "reference.offset", offset, n, MAX_ANGLE, RAD);
                let r = Reference::Sine {
                    amplitude: amplitude.clone(),
                    frequency_hz: frequency_hz.clone(),
                    phase: phase.clone(),
                    offset: offset.clone(),
                };
                (r, "sine")
            }
            ReferenceToml::Hold { pose } => {
                per_joint(p, "reference.pose", pose, n, MAX_ANGLE, RAD);
                check_pose(p, n, ctx, pose);
                (Reference::Hold { pose: pose.clone() }, "hold")
            }
            ReferenceToml::MinJerk {
                from,
                to,
                start,
                duration,
            } => {
                per_joint(p, "reference.from", from, n, MAX_ANGLE, RAD);
                per_joint(p, "reference.to", to, n, MAX_ANGLE, RAD);
                p.range("reference.start", *start, -1e6, 1e6, " s");
                p.positive("reference.duration", *duration, 1e6, " s");
                let r = Reference::MinJerk {
                    from: from.clone(),
                    to: to.clone(),
                    start: *start,
                    duration: *duration,
                };
                (r, "min-jerk")
            }
            ReferenceToml::Excitation { .. } => (self.excitation(n, ctx, p)?, "excitation"),
            ReferenceToml::Recorded { file, unit } => {
                (recorded(file, *unit, n, ctx, p)?, "recorded")
            }
        };
        // Only this section's own problems decide.
        (p.count() == before).then_some(r)
    }
}
