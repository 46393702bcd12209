//! The finite-horizon SDRE tracker of docs/architecture.md §5.

pub mod horizon;
pub mod observer;
pub mod parts;
pub mod preview;
pub mod tracker;

pub use horizon::Horizon;
pub use observer::{AnyObserver, MomentumObserver};
pub use parts::{Laps, NoLaps, Part, PartClock};
pub use tracker::{AnyTracker, Diagnostics, StepInput, StepOutput, Tracker, Weights};

use crate::linalg::CareError;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How the tracking vector g (and P) are formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// The thesis: P(t) finite-horizon, g = Φᵀ(F z_f − gss) + gss with the sign of gss corrected.
    Thesis,
    /// Exact g for the frozen model with the reference held at z(t).
    Exact,
    /// Exact g over the reference's preview window (tail held).
    Preview,
    /// Infinite-horizon SDRE: P = Pss, g = gss.
    Infinite,
    /// Finite-horizon regulator: z = 0, g = 0.
    Regulator,
    /// Baseline: the model's inverse dynamics with PD on the error (no Riccati equation).
    #[serde(rename = "computed-torque")]
    ComputedTorque,
    /// Baseline: the model's inverse dynamics along the reference with PD on the error.
    Feedforward,
    /// Baseline: one LQ gain from the model at the reference's start, never recomputed.
    Lqr,
}

impl Variant {
    pub const ALL: [Variant; 8] = [
        Variant::Thesis,
        Variant::Exact,
        Variant::Preview,
        Variant::Infinite,
        Variant::Regulator,
        Variant::ComputedTorque,
        Variant::Feedforward,
        Variant::Lqr,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Variant::Thesis => "thesis",
            Variant::Exact => "exact",
            Variant::Preview => "preview",
            Variant::Infinite => "infinite",
            Variant::Regulator => "regulator",
            Variant::ComputedTorque => "computed-torque",
            Variant::Feedforward => "feedforward",
            Variant::Lqr => "lqr",
        }
    }
}

impl std::str::FromStr for Variant {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Variant::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Variant::ALL.iter().map(|v| v.name()).collect();
                format!(
                    "unknown variant `{s}`; expected one of {}",
                    names.join(", ")
                )
            })
    }
}

/// Why a controller step failed.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum SdreError {
    #[error("{0} is not finite")]
    NotFinite(&'static str),
    #[error("inertia matrix is singular")]
    SingularInertia,
    #[error(transparent)]
    Riccati(#[from] CareError),
    #[error("closed loop A − E Pss is not Hurwitz (largest real part {0:.3e})")]
    Unstable(f64),
    #[error("Lyapunov equation Acl D + D Aclᵀ = E is singular")]
    Lyapunov,
    #[error("finite-horizon solution is singular (I + (F − Pss) G not invertible)")]
    Horizon,
    #[error("preview window needs at least two points and a positive spacing")]
    Preview,
}
