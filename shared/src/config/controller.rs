//! `[controller]`: the SDRE variant, its weights and the preview window (docs/architecture.md §5).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::finger::{FingerDef, Preset};
use super::problems::Problems;
use crate::reference::MAX_PREVIEW;
use crate::sdre::{Variant, Weights};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerToml {
    /// thesis | exact | preview | infinite | regulator.
    pub variant: Variant,
    /// diag(Q), state order [q1, q̇1, q2, q̇2, …], ≥ 0 (default: the thesis' for the preset).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<f64>>,
    /// diag(R) in SI torque units (N m)⁻², > 0 (default: the thesis' for the preset).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r: Option<Vec<f64>>,
    /// diag(F), terminal weight, state order, ≥ 0 (default 1 each: the thesis' F = I).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub f: Option<Vec<f64>>,
    /// Points in the preview window, 2 to 128.
    pub preview_points: usize,
    /// Spacing of the preview points (s), up to 1.
    pub preview_spacing: f64,
    /// measured | predicted: when the SDRE is solved (see [`Schedule`]).
    pub schedule: Schedule,
    /// With `predicted`: the largest angle difference (rad) between the measured state and the
    /// prediction for which the gains computed ahead are used; beyond it the step solves again.
    /// Above 0, up to 1.
    pub predict_angle_tolerance: f64,
    /// With `predicted`: the same for the rates (rad/s). Above 0, up to 100.
    pub predict_rate_tolerance: f64,
    /// none | observer: the disturbance rejection (default: observer for preview, infinite,
    /// computed-torque, feedforward and lqr; none for thesis, exact and regulator; thesis
    /// never takes the observer).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<super::Disturbance>,
    /// The observer's bandwidth K (rad/s), above 0, up to 10000: the estimate follows the
    /// disturbance with the time constant 1/K.
    pub observer_bandwidth: f64,
    /// The actuator's torque limit (N m), 0 to 100; 0: none. The controller's torques
    /// saturate there, and the observer is fed the saturated torques (no windup).
    pub torque_limit: f64,
}

/// When the controller solves the SDRE of a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Schedule {
    /// When the period's state has arrived, at that state (the thesis' controller).
    Measured,
    /// In the period before, at the state the model predicts under the torque just sent and
    /// the reference one period on; when the state arrives only the control law remains. The
    /// baselines (computed-torque, feedforward, lqr) always step on the measured state.
    Predicted,
}

impl Schedule {
    pub fn name(self) -> &'static str {
        match self {
            Schedule::Measured => "measured",
            Schedule::Predicted => "predicted",
        }
    }
}

impl std::str::FromStr for Schedule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "measured" => Ok(Schedule::Measured),
            "predicted" => Ok(Schedule::Predicted),
            _ => Err(format!(
                "unknown schedule `{s}`; expected measured or predicted"
            )),
        }
    }
}

/// The prediction tolerances of the `predicted` schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    pub schedule: Schedule,
    /// rad.
    pub angle_tolerance: f64,
    /// rad/s.
    pub rate_tolerance: f64,
}

impl Default for ControllerToml {
    fn default() -> Self {
        ControllerToml {
            variant: Variant::Preview,
            q: None,
            r: None,
            f: None,
            preview_points: 64,
            preview_spacing: 0.02,
            schedule: Schedule::Predicted,
            predict_angle_tolerance: 1e-3,
            predict_rate_tolerance: 0.1,
            disturbance: None,
            observer_bandwidth: super::rejection::DEFAULT_BANDWIDTH,
            torque_limit: 0.0,
        }
    }
}

impl ControllerToml {
    /// The weights for `finger` (the thesis' for a preset where none are given).
    pub fn weights(&self, finger: &FingerDef, p: &mut Problems) -> Option<Weights> {
        let n = finger.finger.joints();
        let defaults = match finger.preset {
            Some(Preset::Thumb) => Some(Weights::thesis_thumb()),
            // The scaled fingers are the index's kin: its weights.
            Some(Preset::Index | Preset::Middle | Preset::Ring | Preset::Little) => {
                Some(Weights::thesis_index())
            }
            None => None,
        };
        let mut need = |key: &str, given: bool| {
            if defaults.is_none() && !given {
                p.add(
                    key,
                    "required for custom links (the thesis' weights only apply to the presets)",
                );
            }
        };
        need("controller.q", self.q.is_some());
        need("controller.r", self.r.is_some());
        let (dq, dr) = defaults.map_or((vec![], vec![]), |w| (w.q, w.r));
        let pair = "two per joint: angle, rate; or one pair for every joint";
        // One pair (or one R) stands for every joint: a hand's fingers of any length.
        let every = |v: Option<&Vec<f64>>, unit: usize| {
            v.map(|v| {
                if v.len() == unit && n > 1 {
                    v.repeat(n)
                } else {
                    v.clone()
                }
            })
        };
        let q = p.vector(
            "controller.q",
            every(self.q.as_ref(), 2).as_ref(),
            dq,
            2 * n,
            pair,
        );
        let r = p.vector(
            "controller.r",
            every(self.r.as_ref(), 1).as_ref(),
            dr,
            n,
            "one per joint, or one for every joint",
        );
        let f = p.vector(
            "controller.f",
            every(self.f.as_ref(), 2).as_ref(),
            vec![1.0; 2 * n],
            2 * n,
            pair,
        );
        let (q, r, f) = (q?, r?, f?);
        let mut ok = true;
        if q.iter().any(|v| *v < 0.0) {
            p.add("controller.q", "weights must be ≥ 0");
            ok = false;
        } else if q.iter().all(|v| *v == 0.0) {
            p.add("controller.q", "at least one weight must be positive");
            ok = false;
        }
        if r.iter().any(|v| *v <= 0.0) {
            p.add("controller.r", "weights must be > 0");
            ok = false;
        }
        if f.iter().any(|v| *v < 0.0) {
            p.add("controller.f", "weights must be ≥ 0");
            ok = false;
        }
        ok.then_some(Weights { q, r, f })
    }

    /// The preview window: points and spacing.
    pub fn window(&self, p: &mut Problems) -> Option<(usize, f64)> {
        let points = self.preview_points;
        let points_ok = (2..=MAX_PREVIEW).contains(&points);
        if !points_ok {
            p.add(
                "controller.preview_points",
                format!("must be 2 to {MAX_PREVIEW}, got {points}"),
            );
        }
        let spacing = p.positive(
            "controller.preview_spacing",
            self.preview_spacing,
            1.0,
            " s",
        );
        Some((points_ok.then_some(points)?, spacing?))
    }

    /// The schedule and its tolerances.
    pub fn prediction(&self, p: &mut Problems) -> Option<Prediction> {
        let angle = p.positive(
            "controller.predict_angle_tolerance",
            self.predict_angle_tolerance,
            1.0,
            " rad",
        );
        let rate = p.positive(
            "controller.predict_rate_tolerance",
            self.predict_rate_tolerance,
            100.0,
            " rad/s",
        );
        Some(Prediction {
            schedule: self.schedule,
            angle_tolerance: angle?,
            rate_tolerance: rate?,
        })
    }
}
