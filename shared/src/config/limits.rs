//! Joint limits in the configuration: the initial angles and a hold pose must lie within them.

use super::finger::FingerDef;
use super::problems::Problems;

/// Each joint's (min, max) angle (rad; ±∞ where the link has none).
pub(crate) fn of(def: &FingerDef) -> Vec<(f64, f64)> {
    def.finger
        .links()
        .iter()
        .map(|l| {
            (
                l.min_angle.unwrap_or(f64::NEG_INFINITY),
                l.max_angle.unwrap_or(f64::INFINITY),
            )
        })
        .collect()
}

/// The initial angles if each is within its joint's limits, else a problem naming the joint.
pub(crate) fn within(
    def: &FingerDef,
    state: Option<(Vec<f64>, Vec<f64>)>,
    key: &str,
    p: &mut Problems,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let (q, _) = state.as_ref()?;
    check_pose(p, key, &def.name, q, &of(def)).then_some(state?)
}

/// Whether each of `q` (one per joint of `finger`) lies within `limits`; a problem naming the
/// first joint that does not.
pub(crate) fn check_pose(
    p: &mut Problems,
    key: &str,
    finger: &str,
    q: &[f64],
    limits: &[(f64, f64)],
) -> bool {
    for (j, (v, (lo, hi))) in q.iter().zip(limits).enumerate() {
        if !(*lo..=*hi).contains(v) {
            p.add(
                key,
                format!(
                    "{finger} joint {}: {v} rad is outside its limits [{lo:.4}, {hi:.4}] rad",
                    j + 1
                ),
            );
            return false;
        }
    }
    true
}
