//! `controller.disturbance`, `controller.observer_bandwidth`, `controller.torque_limit`: how a
//! controller rejects what its model does not explain (`shared::sdre::observer`) and the
//! actuator limit it respects.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::controller::ControllerToml;
use super::problems::Problems;
use crate::sdre::Variant;

/// The disturbance rejection of a controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Disturbance {
    /// The model as it is: nothing estimated.
    None,
    /// A generalized-momentum disturbance observer: the joint torque the model does not
    /// explain, estimated from M, C, G and the torques sent, cancelled in the law.
    Observer,
}

impl Disturbance {
    pub fn name(self) -> &'static str {
        match self {
            Disturbance::None => "none",
            Disturbance::Observer => "observer",
        }
    }

    /// A variant's default: the observer for every tracking variant; none for `thesis` (the
    /// thesis' method as published), `exact` and `regulator` (the references the oracles check).
    pub fn default_for(variant: Variant) -> Self {
        match variant {
            Variant::Thesis | Variant::Exact | Variant::Regulator => Disturbance::None,
            Variant::Preview
            | Variant::Infinite
            | Variant::ComputedTorque
            | Variant::Feedforward
            | Variant::Lqr => Disturbance::Observer,
        }
    }
}

/// The observer's default bandwidth (rad/s).
pub const DEFAULT_BANDWIDTH: f64 = 100.0;
/// The largest bandwidth (rad/s).
pub const MAX_BANDWIDTH: f64 = 10_000.0;
/// The largest torque limit (N m).
pub const MAX_TORQUE_LIMIT: f64 = 100.0;

/// A controller's validated disturbance rejection and torque limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rejection {
    /// `controller.disturbance` as given (`None`: the variant's default).
    pub chosen: Option<Disturbance>,
    /// rad/s.
    pub bandwidth: f64,
    /// N m; `None`: no limit.
    pub torque_limit: Option<f64>,
}

impl Default for Rejection {
    fn default() -> Self {
        Rejection {
            chosen: None,
            bandwidth: DEFAULT_BANDWIDTH,
            torque_limit: None,
        }
    }
}

impl Rejection {
    /// What `variant` runs with (`thesis`: never the observer).
    pub fn disturbance(&self, variant: Variant) -> Disturbance {
        if variant == Variant::Thesis {
            return Disturbance::None;
        }
        self.chosen.unwrap_or(Disturbance::default_for(variant))
    }

    /// The observer's bandwidth when `variant` runs with it.
    pub fn observer(&self, variant: Variant) -> Option<f64> {
        (self.disturbance(variant) == Disturbance::Observer).then_some(self.bandwidth)
    }
}

impl ControllerToml {
    /// The disturbance rejection and the torque limit, checked.
    pub fn rejection(&self, p: &mut Problems) -> Option<Rejection> {
        let thesis_observer =
            self.variant == Variant::Thesis && self.disturbance == Some(Disturbance::Observer);
        if thesis_observer {
            p.add(
                "controller.disturbance",
                "the thesis' method runs as published, without an observer: set it to \"none\", \
                 or choose another variant (e.g. \"preview\")",
            );
        }
        let bandwidth = p.positive(
            "controller.observer_bandwidth",
            self.observer_bandwidth,
            MAX_BANDWIDTH,
            " rad/s",
        );
        let limit = p.range(
            "controller.torque_limit",
            self.torque_limit,
            0.0,
            MAX_TORQUE_LIMIT,
            " N m",
        );
        let (bandwidth, limit) = (bandwidth?, limit?);
        (!thesis_observer).then_some(Rejection {
            chosen: self.disturbance,
            bandwidth,
            torque_limit: (limit > 0.0).then_some(limit),
        })
    }
}
