//! Run configuration: strict TOML (unknown keys are errors), one module per section with its
//! defaults in its types and its own checks, validated whole before anything starts: every
//! problem of a file is reported at once, each with its key path. Every key is documented in
//! docs/configuration.md; `hand config schema` prints the JSON Schema.

use std::path::{Path, PathBuf};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use thiserror::Error;

mod channels;
pub mod controller;
pub mod finger;
pub mod hand;
pub mod ipc;
mod limits;
mod parse;
pub mod plant;
mod problems;
pub mod reach;
pub mod realtime;
pub mod reference;
pub mod rejection;
pub mod run;
pub mod servo;
pub mod supervise;

pub use controller::{ControllerToml, Prediction, Schedule};
pub use finger::{FingerToml, Preset};
pub use hand::{hand_from_file, Fingers, Hand, HandPreset, MAX_FINGERS};
pub use ipc::{IpcToml, Mode, Wake};
pub use plant::{Perturbation, PlantToml};
pub use problems::{Problem, Problems};
pub use realtime::{Layout, ProcessKind, RealtimeToml};
pub use reference::ReferenceToml;
pub use rejection::{Disturbance, Rejection};
pub use run::RunToml;
pub use servo::{FeedbackSolve, ServoSettings, ServoToml, Silence};
pub use supervise::{Grouping, Restart, SuperviseToml};

use crate::model::Finger;
use crate::reference::Reference;
use crate::sdre::{Variant, Weights};

/// A configuration that cannot be used; the message names the file and key at fault.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The cause is in the message (not chained, so it is printed once).
    #[error("cannot read configuration {path}: {cause}")]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: {key}: {message}")]
    Invalid {
        path: PathBuf,
        key: String,
        message: String,
    },
    /// Several keys at fault, one line each.
    #[error("{}", many(path, problems))]
    Many {
        path: PathBuf,
        problems: Vec<Problem>,
    },
}

impl ConfigError {
    /// The problems this error reports, one per key.
    pub fn into_problems(self) -> Vec<Problem> {
        match self {
            ConfigError::Many { problems, .. } => problems,
            ConfigError::Invalid { key, message, .. } => vec![Problem { key, message }],
            other => vec![Problem {
                key: "(file)".into(),
                message: other.to_string(),
            }],
        }
    }
}

fn many(path: &Path, problems: &[Problem]) -> String {
    let lines: Vec<String> = problems
        .iter()
        .map(|p| format!("{}: {}: {}", path.display(), p.key, p.message))
        .collect();
    format!("{} problems:\n{}", problems.len(), lines.join("\n"))
}

/// The TOML document as written; after validation, with every default filled in.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    /// Run name, a plain file name (default: the file name without extension).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// `hand`: the five-finger hand (instead of `finger`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<HandPreset>,
    /// One `[finger]` (a hand of one) or a list of `[[finger]]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finger: Option<Fingers>,
    /// The controller of every finger without its own.
    #[serde(default)]
    pub controller: ControllerToml,
    /// The reference of every finger without its own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceToml>,
    #[serde(default)]
    pub run: RunToml,
    #[serde(default)]
    pub ipc: IpcToml,
    #[serde(default)]
    pub realtime: RealtimeToml,
    #[serde(default)]
    pub servo: ServoToml,
    #[serde(default)]
    pub supervise: SuperviseToml,
    /// How the simulated finger differs from the controller's model (default: not at all).
    #[serde(default)]
    pub plant: PlantToml,
}

/// A validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    pub name: String,
    pub finger: Finger,
    /// Human-readable finger name (preset name or `custom`).
    pub finger_name: String,
    pub variant: Variant,
    pub weights: Weights,
    pub preview_points: usize,
    pub preview_spacing: f64,
    /// When the SDRE is solved (`controller.schedule`) and the prediction's tolerances.
    pub prediction: Prediction,
    /// The disturbance rejection and the torque limit (`controller.disturbance`, …).
    pub rejection: Rejection,
    pub reference: Reference,
    pub reference_name: String,
    pub period: f64,
    pub duration: f64,
    pub plant_substeps: u32,
    /// How plant-sim's finger differs from `finger` (`[plant]`).
    pub plant: Perturbation,
    pub initial_angles: Vec<f64>,
    pub initial_rates: Vec<f64>,
    pub prefix: String,
    pub mode: Mode,
    pub wake: Wake,
    /// Hybrid wake-up margin (ns).
    pub spin_margin_ns: u64,
    /// Realtime: how long before a period's deadline its references are sent (ns; `ipc.lead`,
    /// or [`ipc::default_lead`] for the wake-up in force).
    pub lead_ns: u64,
    pub peer_timeout: f64,
    /// Subscribers each stream admits.
    pub max_subscribers: usize,
    pub servo: ServoSettings,
    pub supervise: SuperviseToml,
    /// The document it came from with every default filled in (written next to every run).
    pub source: ConfigFile,
}

impl Config {
    /// Number of control periods: rows k = 0..=steps.
    pub fn steps(&self) -> usize {
        (self.duration / self.period).round() as usize
    }
    pub fn joints(&self) -> usize {
        self.finger.joints()
    }
}

/// What a command line may override, applied in one place to the configuration and to the
/// document recorded with the run.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub prefix: Option<String>,
    pub mode: Option<Mode>,
    pub wake: Option<Wake>,
    /// Another controller variant (the run's name says which).
    pub variant: Option<Variant>,
    /// Another controller schedule.
    pub schedule: Option<Schedule>,
}

impl Config {
    /// Apply `o`; `origin` names where the overrides came from in messages.
    pub fn apply(&mut self, o: &Overrides, origin: &Path) -> Result<(), ConfigError> {
        if let Some(p) = &o.prefix {
            check_name(origin, "--prefix", p)?;
            self.prefix = p.clone();
            self.source.ipc.prefix = p.clone();
        }
        if let Some(m) = o.mode {
            self.mode = m;
            self.source.ipc.mode = m;
            if self.source.ipc.wake.is_none() {
                self.wake = Wake::default_for(m);
            }
        }
        if let Some(w) = o.wake {
            self.wake = w;
            self.source.ipc.wake = Some(w);
        }
        if self.source.ipc.lead.is_none() {
            let lead = ipc::default_lead(self.wake, self.period);
            self.lead_ns = (lead * 1e9).round() as u64;
        }
        if let Some(v) = o.variant {
            self.variant = v;
            self.name = format!("{}-{}", self.name.trim_end_matches("-preview"), v.name());
            self.source.controller.variant = v;
            self.source.name = Some(self.name.clone());
        }
        if let Some(s) = o.schedule {
            self.prediction.schedule = s;
            self.source.controller.schedule = s;
        }
        Ok(())
    }
}

/// Read, parse and validate a configuration file of one finger (a hand of several is an
/// error that says to pick a finger).
pub fn load(path: &Path) -> Result<Config, ConfigError> {
    load_hand(path)?.select(None, path)
}

/// Read, parse and validate a hand's configuration file.
pub fn load_hand(path: &Path) -> Result<Hand, ConfigError> {
    let text = crate::files::read_text(path, crate::files::MAX_CONFIG_BYTES).map_err(|cause| {
        ConfigError::Read {
            path: path.to_path_buf(),
            cause,
        }
    })?;
    let default_name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    parse_hand(&text, path, &default_name)
}

/// Parse and validate the TOML text of one finger; `path` names it in messages (and relative
/// file names in it start from its directory).
pub fn parse(text: &str, path: &Path, default_name: &str) -> Result<Config, ConfigError> {
    parse_hand(text, path, default_name)?.select(None, path)
}

/// Parse and validate the TOML text of a hand: every problem at once, the parse errors first,
/// then those of the sections the rest of the file holds.
pub fn parse_hand(text: &str, path: &Path, default_name: &str) -> Result<Hand, ConfigError> {
    let parsed = parse::parse_all(text);
    let mut problems = parsed.problems;
    let Some(file) = parsed.file else {
        return Problems::from_list(path, problems).finish(None);
    };
    match hand_from_file(file, path, default_name) {
        Ok(hand) if problems.is_empty() => Ok(hand),
        Ok(_) => Problems::from_list(path, problems).finish(None),
        Err(e) => {
            problems.extend(e.into_problems());
            Problems::from_list(path, problems).finish(None)
        }
    }
}

/// The built-in default: the thesis' thumb tracking sin t with the `preview` variant.
pub fn builtin_default() -> Config {
    let text = include_str!("../../../configs/thumb-sine-preview.toml");
    match parse(
        text,
        Path::new("<built-in thumb-sine-preview>"),
        "thumb-sine-preview",
    ) {
        Ok(c) => c,
        // The file is part of the crate and covered by a test.
        Err(e) => panic!("built-in configuration is invalid: {e}"),
    }
}

/// Validate a document of one finger (parsed, or changed by a command); `path` names it in
/// messages.
pub fn from_file(file: ConfigFile, path: &Path, default_name: &str) -> Result<Config, ConfigError> {
    hand_from_file(file, path, default_name)?.select(None, path)
}

/// Whether `name` is a plain name: letters, digits, `-`, `_`, `.`; 1 to 64 long; not starting
/// with `.` (so never `..` or a hidden file, never a path).
fn plain_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 64
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

fn name_message(name: &str) -> String {
    format!("`{name}` must be 1 to 64 letters, digits, '-', '_' or '.', not starting with '.'")
}

/// Names that end up in iceoryx2 service names and file names.
pub fn check_name(path: &Path, key: &str, name: &str) -> Result<(), ConfigError> {
    if plain_name(name) {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            path: path.to_path_buf(),
            key: key.to_string(),
            message: name_message(name),
        })
    }
}

/// [`check_name`] into a file's problems: the name when it is plain.
pub(crate) fn check_name_into(p: &mut Problems, key: &str, name: &str) -> Option<String> {
    if plain_name(name) {
        Some(name.to_string())
    } else {
        p.add(key, name_message(name));
        None
    }
}

/// The JSON Schema of a configuration file, derived from the types.
pub fn schema() -> schemars::schema::RootSchema {
    schemars::schema_for!(ConfigFile)
}
