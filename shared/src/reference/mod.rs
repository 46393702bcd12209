//! Desired trajectories z(t): joint angles with their exact rates and accelerations, and their
//! sampling into a preview window.

pub mod excitation;
pub mod recorded;
mod shift;

use std::sync::Arc;

use crate::model::MAX_JOINTS;
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
pub use recorded::{Recorded, Unit};
use serde::{Deserialize, Serialize};
pub use shift::shift_window;
use std::f64::consts::TAU;

/// Most points a preview window holds.
pub const MAX_PREVIEW: usize = 128;

/// One reference point: per joint the angle (rad), rate (rad/s) and acceleration (rad/s²).
/// Part of the reference sample, so it is `repr(C)` and pointer-free.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("hand::v3::RefPoint")]
pub struct RefPoint {
    pub q: [f64; MAX_JOINTS],
    pub qd: [f64; MAX_JOINTS],
    pub qdd: [f64; MAX_JOINTS],
}

/// A value given once for every joint or once per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum PerJoint {
    All(f64),
    Each(Vec<f64>),
}

impl PerJoint {
    /// The value for joint k (0-based); `Each` must have been checked to have one entry per joint.
    pub fn get(&self, k: usize) -> f64 {
        match self {
            PerJoint::All(v) => *v,
            PerJoint::Each(v) => v.get(k).copied().unwrap_or(f64::NAN),
        }
    }
    pub fn len_ok(&self, joints: usize) -> bool {
        match self {
            PerJoint::All(_) => true,
            PerJoint::Each(v) => v.len() == joints,
        }
    }
    pub fn all_finite(&self) -> bool {
        match self {
            PerJoint::All(v) => v.is_finite(),
            PerJoint::Each(v) => v.iter().all(|x| x.is_finite()),
        }
    }
}

/// A reference trajectory, applied per joint.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// z = c0 + c1 t + c2 t² + c3 t³ (the thesis: c2 = −0.048, c3 = 0.0058).
    Cubic { c: [PerJoint; 4] },
    /// z = offset + amplitude · sin(2π f t + phase).
    Sine {
        amplitude: PerJoint,
        frequency_hz: PerJoint,
        phase: PerJoint,
        offset: PerJoint,
    },
    /// z = pose (constant).
    Hold { pose: PerJoint },
    /// Minimum-jerk move from `from` to `to` over [start, start + duration]; held outside.
    MinJerk {
        from: PerJoint,
        to: PerJoint,
        start: f64,
        duration: f64,
    },
    /// Samples of a recorded file, interpolated shape-preserving; held outside.
    Recorded(Arc<Recorded>),
    /// A band-limited Fourier series per joint, for identification.
    Excitation(Arc<excitation::Excitation>),
}

impl Reference {
    /// The thesis' sine, z = sin t.
    pub fn thesis_sine() -> Self {
        Reference::Sine {
            amplitude: PerJoint::All(1.0),
            frequency_hz: PerJoint::All(1.0 / TAU),
            phase: PerJoint::All(0.0),
            offset: PerJoint::All(0.0),
        }
    }

    /// The thesis' cubic, z = −0.048 t² + 0.0058 t³.
    pub fn thesis_cubic() -> Self {
        Reference::Cubic {
            c: [
                PerJoint::All(0.0),
                PerJoint::All(0.0),
                PerJoint::All(-0.048),
                PerJoint::All(0.0058),
            ],
        }
    }

    /// Angle, rate and acceleration of joint k at time t.
    pub fn joint(&self, k: usize, t: f64) -> (f64, f64, f64) {
        match self {
            Reference::Cubic { c } => {
                let (c0, c1, c2, c3) = (c[0].get(k), c[1].get(k), c[2].get(k), c[3].get(k));
                (
                    c0 + t * (c1 + t * (c2 + t * c3)),
                    c1 + t * (2.0 * c2 + 3.0 * c3 * t),
                    2.0 * c2 + 6.0 * c3 * t,
                )
            }
            Reference::Sine {
                amplitude,
                frequency_hz,
                phase,
                offset,
            } => {
                let a = amplitude.get(k);
                let w = TAU * frequency_hz.get(k);
                let (s, c) = (w * t + phase.get(k)).sin_cos();
                (offset.get(k) + a * s, a * w * c, -a * w * w * s)
            }
            Reference::Hold { pose } => (pose.get(k), 0.0, 0.0),
            Reference::MinJerk {
                from,
                to,
                start,
                duration,
            } => {
                let (q0, q1) = (from.get(k), to.get(k));
                let s = ((t - start) / duration).clamp(0.0, 1.0);
                let inside = t > *start && t < start + duration;
                let d = q1 - q0;
                let pos = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
                let (vel, acc) = if inside {
                    (
                        30.0 * s * s * (1.0 - s) * (1.0 - s) / duration,
                        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (duration * duration),
                    )
                } else {
                    (0.0, 0.0)
                };
                (q0 + d * pos, d * vel, d * acc)
            }
            Reference::Recorded(r) => r.joint(k, t),
            Reference::Excitation(e) => e.joint(k, t),
        }
    }

    /// The reference point of `joints` joints at time t.
    pub fn at(&self, t: f64, joints: usize) -> RefPoint {
        let mut p = RefPoint::default();
        for k in 0..joints.min(MAX_JOINTS) {
            let (q, qd, qdd) = self.joint(k, t);
            p.q[k] = q;
            p.qd[k] = qd;
            p.qdd[k] = qdd;
        }
        p
    }

    /// Fill `out` with the points at t, t + h, t + 2h, …
    pub fn sample(&self, t: f64, h: f64, joints: usize, out: &mut [RefPoint]) {
        for (j, p) in out.iter_mut().enumerate() {
            *p = self.at(t + j as f64 * h, joints);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_rates(r: &Reference) {
        let h = 1e-5;
        for &t in &[0.0, 0.3, 1.0, 2.5, 7.0] {
            let (_, v, a) = r.joint(0, t + 0.1);
            let (p1, v1, _) = r.joint(0, t + 0.1 + h);
            let (p0, v0, _) = r.joint(0, t + 0.1 - h);
            assert!(
                (v - (p1 - p0) / (2.0 * h)).abs() < 1e-6 * (1.0 + v.abs()),
                "{r:?} rate at {t}"
            );
            assert!(
                (a - (v1 - v0) / (2.0 * h)).abs() < 1e-5 * (1.0 + a.abs()),
                "{r:?} acc at {t}"
            );
        }
    }

    #[test]
    fn rates_are_derivatives() {
        check_rates(&Reference::thesis_sine());
        check_rates(&Reference::thesis_cubic());
        check_rates(&Reference::MinJerk {
            from: PerJoint::All(0.1),
            to: PerJoint::All(1.2),
            start: 0.5,
            duration: 2.0,
        });
    }

    #[test]
    fn thesis_values_and_min_jerk_ends() {
        let p = Reference::thesis_cubic().at(2.0, 2);
        assert!((p.q[1] - (-0.048 * 4.0 + 0.0058 * 8.0)).abs() < 1e-15);
        let s = Reference::thesis_sine().at(1.0, 2);
        assert!((s.q[0] - 1f64.sin()).abs() < 1e-15 && (s.qd[0] - 1f64.cos()).abs() < 1e-15);
        let m = Reference::MinJerk {
            from: PerJoint::Each(vec![0.0, 1.0]),
            to: PerJoint::Each(vec![1.0, -1.0]),
            start: 1.0,
            duration: 1.0,
        };
        assert_eq!(m.at(0.5, 2).q[..2], [0.0, 1.0]);
        assert_eq!(m.at(2.5, 2).q[..2], [1.0, -1.0]);
        assert!((m.at(1.5, 2).q[0] - 0.5).abs() < 1e-15);
    }
}
