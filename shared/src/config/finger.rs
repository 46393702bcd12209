//! A finger of the hand (`[finger]`, or one `[[finger]]` of several): a preset or explicit
//! links (docs/architecture.md §4), its name, and optionally its own controller, reference and initial
//! state (else the hand's `[controller]`, `[reference]` and `[run]` apply).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::check_name_into;
use super::controller::ControllerToml;
use super::problems::Problems;
use super::reference::ReferenceToml;
use crate::model::{Finger, Link, ModelError};

/// The fingers a preset names: the thesis' thumb and index, and middle, ring and little
/// fingers scaled from the index (with joint limits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    Thumb,
    Index,
    Middle,
    Ring,
    Little,
}

impl Preset {
    pub fn name(self) -> &'static str {
        match self {
            Preset::Thumb => "thumb",
            Preset::Index => "index",
            Preset::Middle => "middle",
            Preset::Ring => "ring",
            Preset::Little => "little",
        }
    }

    /// The preset's finger: the thesis' own for the thumb and index, scaled for the others.
    pub fn finger(self) -> Finger {
        match self {
            Preset::Thumb => Finger::thumb(),
            Preset::Index => Finger::index(),
            other => Finger::of_hand(other.name()).unwrap_or_else(Finger::index),
        }
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FingerToml {
    /// `thumb`, `index`, `middle`, `ring` or `little` (the thesis' parameters for the thumb
    /// and index, scaled ones for the others; and their default weights).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
    /// Explicit links, proximal first, 1 to 4 (instead of a preset).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub links: Option<Vec<Link>>,
    /// Name used in service names and reference columns (default: the preset's name, or
    /// `finger`); unique within the hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// This finger's controller (default: the hand's `[controller]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerToml>,
    /// This finger's reference (default: the hand's `[reference]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceToml>,
    /// Initial joint angles (rad), default `run.initial_angles` for a hand of one, else 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_angles: Option<Vec<f64>>,
    /// Initial joint rates (rad/s), default `run.initial_rates` for a hand of one, else 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_rates: Option<Vec<f64>>,
}

/// The validated finger.
pub struct FingerDef {
    pub finger: Finger,
    pub name: String,
    /// Whose default weights apply.
    pub preset: Option<Preset>,
}

impl FingerDef {
    /// A finger of `preset = "hand"`: the preset's finger with the hand's joint limits.
    pub fn of_hand(preset: Preset) -> FingerDef {
        let name = preset.name();
        FingerDef {
            finger: crate::model::Finger::of_hand(name).unwrap_or_else(|| preset.finger()),
            name: name.to_string(),
            preset: Some(preset),
        }
    }
}

impl FingerToml {
    /// Check the model and the name; keys are relative to the finger's scope.
    pub fn validate(&self, p: &mut Problems) -> Option<FingerDef> {
        let (finger, name, preset) = match (&self.preset, &self.links) {
            (Some(_), Some(_)) => {
                p.add("", "give either `preset` or `links`, not both");
                return None;
            }
            (None, None) => {
                p.add(
                    "",
                    "give `preset = \"thumb\"` (or index, middle, ring, little), or a list of `links`",
                );
                return None;
            }
            (Some(pr), None) => (pr.finger(), pr.name(), Some(*pr)),
            (None, Some(links)) => match Finger::new(links.clone()) {
                Ok(f) => (f, "finger", None),
                Err(e) => {
                    p.add(link_key(&e), e.to_string());
                    return None;
                }
            },
        };
        let name = match &self.name {
            Some(n) => check_name_into(p, "name", n)?,
            None => name.to_string(),
        };
        Some(FingerDef {
            finger,
            name,
            preset,
        })
    }
}

/// The key of a link parameter a model error names.
fn link_key(e: &ModelError) -> String {
    match e {
        ModelError::JointCount(_) => "links".to_string(),
        ModelError::NotPositive { link, what, .. } => format!("links[{link}].{what}"),
        ModelError::ComOutside { link, .. } => format!("links[{link}].com"),
        ModelError::Friction { link, .. } => format!("links[{link}].friction"),
        ModelError::Limits { link, .. } => format!("links[{link}].min_angle/max_angle"),
    }
}
