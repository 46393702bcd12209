//! The hand (docs/architecture.md §1.2): one `[finger]` (a hand of one), a `[[finger]]` list, or
//! `preset = "hand"` (the five fingers); per finger its model, controller, reference and
//! initial state, with the hand's sections as defaults; one configuration per finger.

use std::path::Path;

use schemars::JsonSchema;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};

use super::finger::{FingerDef, FingerToml, Preset};
use super::problems::Problems;
use super::reference::RefContext;
use super::run::{initial_state, RunDef};
use super::{check_name_into, Config, ConfigError, ConfigFile, Perturbation, ServoSettings};
use crate::reference::recorded::{HandJoints, Tables};

/// Most fingers a hand may have.
pub const MAX_FINGERS: usize = 8;

/// `finger`: one `[finger]` table, or a hand's `[[finger]]` list.
#[derive(Debug, Clone, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum Fingers {
    One(Box<FingerToml>),
    Many(Vec<FingerToml>),
}

/// Deserialised by the shape TOML gives (a table or an array of tables), so a mistake inside
/// a finger is reported as itself, not as "matches no variant".
impl<'de> Deserialize<'de> for Fingers {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Fingers;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a [finger] table or a list of [[finger]] tables")
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Fingers, A::Error> {
                FingerToml::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(|f| Fingers::One(Box::new(f)))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Fingers, A::Error> {
                Vec::<FingerToml>::deserialize(de::value::SeqAccessDeserializer::new(seq))
                    .map(Fingers::Many)
            }
        }
        d.deserialize_any(V)
    }
}

/// Presets of a whole hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum HandPreset {
    /// The thesis' thumb and index, and middle, ring and little fingers scaled from the
    /// index, each with joint limits.
    Hand,
}

/// A validated hand: one configuration per finger, in the file's order (each carries the
/// hand's run, ipc, realtime and supervise settings, and its own servo channels).
#[derive(Debug, Clone)]
pub struct Hand {
    pub name: String,
    pub fingers: Vec<Config>,
    /// The document with every default filled in (fingers listed as `[[finger]]` with their
    /// links, weights and references written out).
    pub source: ConfigFile,
    /// What the configuration allows but a user should hear (channels run clipped).
    pub warnings: Vec<String>,
}

impl From<Config> for Hand {
    /// A hand of one finger.
    fn from(cfg: Config) -> Self {
        Hand {
            name: cfg.name.clone(),
            source: cfg.source.clone(),
            fingers: vec![cfg],
            warnings: Vec::new(),
        }
    }
}

impl Hand {
    /// The finger called `name`.
    pub fn finger(&self, name: &str) -> Option<&Config> {
        self.fingers.iter().find(|c| c.finger_name == name)
    }

    /// Apply the command line's overrides to every finger and to the recorded document.
    pub fn apply(&mut self, o: &super::Overrides, origin: &Path) -> Result<(), ConfigError> {
        for f in &mut self.fingers {
            f.apply(o, origin)?;
        }
        if let Some(first) = self.fingers.first() {
            let mut source = first.source.clone();
            if let Some(Fingers::Many(list)) = source.finger.as_mut() {
                for c in list.iter_mut().filter_map(|f| f.controller.as_mut()) {
                    if let Some(v) = o.variant {
                        c.variant = v;
                    }
                    if let Some(s) = o.schedule {
                        c.schedule = s;
                    }
                }
            }
            self.name = first.name.clone();
            for f in &mut self.fingers {
                f.source = source.clone();
            }
            self.source = source;
        }
        Ok(())
    }

    pub fn names(&self) -> Vec<&str> {
        self.fingers
            .iter()
            .map(|c| c.finger_name.as_str())
            .collect()
    }

    /// The configuration of the hand's only finger, or of `finger`; `origin` names the
    /// document in the message when the choice is missing or wrong.
    pub fn select(self, finger: Option<&str>, origin: &Path) -> Result<Config, ConfigError> {
        let names = self.names().join(", ");
        let count = self.fingers.len();
        let pick = match finger {
            Some(f) => self.fingers.into_iter().find(|c| c.finger_name == f),
            None if count == 1 => self.fingers.into_iter().next(),
            None => {
                return Err(ConfigError::Invalid {
                    path: origin.to_path_buf(),
                    key: "finger".into(),
                    message: format!(
                        "the hand has {count} fingers ({names}): name one with --finger"
                    ),
                })
            }
        };
        pick.ok_or_else(|| ConfigError::Invalid {
            path: origin.to_path_buf(),
            key: "--finger".into(),
            message: format!(
                "the hand has no finger `{}` (it has {names})",
                finger.unwrap_or("")
            ),
        })
    }
}

/// Every finger's definition and its own table (none for `preset = "hand"`), with the scope
/// its keys are reported under.
struct Listed<'a> {
    def: FingerDef,
    own: Option<&'a FingerToml>,
    scope: String,
}

fn list_fingers<'a>(file: &'a ConfigFile, p: &mut Problems) -> Option<Vec<Listed<'a>>> {
    let tables: Vec<(String, &FingerToml)> = match (&file.preset, &file.finger) {
        (Some(HandPreset::Hand), None) => {
            let presets = [
                Preset::Thumb,
                Preset::Index,
                Preset::Middle,
                Preset::Ring,
                Preset::Little,
            ];
            let listed = presets.map(|pr| Listed {
                def: FingerDef::of_hand(pr),
                own: None,
                scope: String::new(),
            });
            return Some(listed.into());
        }
        (Some(_), Some(_)) => {
            p.add("preset", "give `preset = \"hand\"` or `finger`, not both");
            return None;
        }
        (None, None) => {
            p.add(
                "finger",
                "give a [finger] (a hand of one), a list of [[finger]], or preset = \"hand\"",
            );
            return None;
        }
        (None, Some(Fingers::One(f))) => vec![("finger.".into(), &**f)],
        (None, Some(Fingers::Many(v))) => {
            if !(1..=MAX_FINGERS).contains(&v.len()) {
                p.add(
                    "finger",
                    format!("a hand has 1 to {MAX_FINGERS} fingers, got {}", v.len()),
                );
                return None;
            }
            v.iter()
                .enumerate()
                .map(|(i, f)| (format!("finger[{}].", i + 1), f))
                .collect()
        }
    };
    let mut listed = Vec::new();
    for (scope, t) in tables {
        let outer = p.scope(scope.clone());
        let def = t.validate(p);
        if let Some(d) = &def {
            if listed.iter().any(|l: &Listed| l.def.name == d.name) {
                p.add(
                    "name",
                    format!("`{}` names two fingers; give each its own `name`", d.name),
                );
            }
        }
        p.scope(outer);
        listed.extend(def.map(|def| Listed {
            def,
            own: Some(t),
            scope,
        }));
    }
    Some(listed)
}

/// Validate a document into a hand: every section checked, every problem collected.
pub fn hand_from_file(
    file: ConfigFile,
    path: &Path,
    default_name: &str,
) -> Result<Hand, ConfigError> {
    let mut p = Problems::new(path);
    let name = match &file.name {
        Some(n) => check_name_into(&mut p, "name", n),
        None => Some(default_name.to_string()),
    };
    file.ipc.validate(&mut p);
    file.realtime.validate(&mut p);
    file.supervise.validate(&mut p);
    let run = file.run.validate(&mut p);
    file.ipc
        .validate_lead(run.as_ref().map(|r| r.period), &mut p);
    let Some(listed) = list_fingers(&file, &mut p) else {
        return p.finish(None);
    };
    let shape: Vec<(&str, usize)> = listed
        .iter()
        .map(|l| (l.def.name.as_str(), l.def.finger.joints()))
        .collect();
    let servo = file
        .servo
        .validate(&shape, run.as_ref().map(|r| r.period), &mut p);
    // Every finger's sections are checked even when the run or servo sections failed, so that
    // a file is reported whole; only a valid file is built.
    let servo: Vec<Option<ServoSettings>> = match servo {
        Some(s) => s.into_iter().map(Some).collect(),
        None => vec![None; listed.len()],
    };
    let hand_joints = HandJoints {
        fingers: listed
            .iter()
            .map(|l| (l.def.name.as_str(), super::limits::of(&l.def)))
            .collect(),
    };
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tables = Tables::default();
    let mut fingers = Vec::new();
    let mut resolved = Vec::new();
    let shared = (name.as_deref(), run.as_ref());
    for (l, servo) in listed.iter().zip(servo) {
        let ctx = RefContext {
            finger: &l.def.name,
            hand: &hand_joints,
            dir,
            tables: &tables,
        };
        let one = listed.len() == 1;
        if let Some((cfg, table)) = finger_config(&file, l, (shared, servo), one, &ctx, &mut p) {
            fingers.push(cfg);
            resolved.push(table);
        }
    }
    let Some(name) = name else {
        return p.finish(None);
    };
    if !p.is_empty() || fingers.len() != listed.len() {
        return p.finish(None);
    }
    let warnings = super::reach::check_hand(&fingers, &mut p);
    if !p.is_empty() {
        return p.finish(None);
    }
    let source = resolve(file, &name, &fingers, resolved);
    for f in &mut fingers {
        f.source = source.clone();
    }
    Ok(Hand {
        name,
        fingers,
        source,
        warnings,
    })
}

/// One finger's configuration, and its table as resolved (every default written out).
fn finger_config(
    file: &ConfigFile,
    l: &Listed,
    ((name, run), servo): ((Option<&str>, Option<&RunDef>), Option<ServoSettings>),
    one: bool,
    ctx: &RefContext,
    p: &mut Problems,
) -> Option<(Config, FingerToml)> {
    let own = l.own.cloned().unwrap_or_default();
    let n = l.def.finger.joints();
    let outer = p.scope("");
    let (controller, c_scope) = match &own.controller {
        Some(c) => (c.clone(), l.scope.clone()),
        None => (file.controller.clone(), String::new()),
    };
    p.scope(c_scope);
    let weights = controller.weights(&l.def, p);
    let window = controller.window(p);
    let prediction = controller.prediction(p);
    let rejection = controller.rejection(p);
    let Some(reference_toml) = finger_reference(file, l, &own, p) else {
        p.scope(outer);
        return None;
    };
    let validated = reference_toml.validate(n, ctx, p);
    let initial = finger_initial(file, l, &own, one, p);
    let plant = finger_plant(file, l, p);
    p.scope(outer);
    let (weights, (points, spacing), reference, (angles, rates), plant) =
        (weights?, window?, validated?, initial?, plant?);
    let (prediction, rejection) = (prediction?, rejection?);
    // Built only from a file whose shared sections passed too.
    let (name, run, servo) = (name?, run?, servo?);
    let mut resolved_controller = controller.clone();
    resolved_controller.q = Some(weights.q.clone());
    resolved_controller.r = Some(weights.r.clone());
    resolved_controller.f = Some(weights.f.clone());
    let table = FingerToml {
        preset: None,
        links: Some(l.def.finger.links().to_vec()),
        name: Some(l.def.name.clone()),
        controller: Some(resolved_controller),
        reference: Some(reference_toml.resolved(ctx.dir)),
        initial_angles: Some(angles.clone()),
        initial_rates: Some(rates.clone()),
    };
    let ipc = &file.ipc;
    let (wake, lead_ns) = ipc.wake_and_lead_ns(run.period);
    let cfg = Config {
        name: name.to_string(),
        finger: l.def.finger.clone(),
        finger_name: l.def.name.clone(),
        variant: controller.variant,
        weights,
        preview_points: points,
        preview_spacing: spacing,
        prediction,
        rejection,
        reference: reference.0,
        reference_name: reference.1.to_string(),
        period: run.period,
        duration: run.duration,
        plant_substeps: run.plant_substeps,
        plant,
        initial_angles: angles,
        initial_rates: rates,
        prefix: ipc.prefix.clone(),
        mode: ipc.mode,
        wake,
        spin_margin_ns: (ipc.spin_margin * 1e9).round() as u64,
        lead_ns,
        peer_timeout: ipc.peer_timeout,
        max_subscribers: ipc.max_subscribers as usize,
        servo,
        supervise: file.supervise.clone(),
        source: file.clone(),
    };
    Some((cfg, table))
}

/// A finger's own reference, else the hand's (in its scope); a problem when neither exists.
fn finger_reference(
    file: &ConfigFile,
    l: &Listed,
    own: &FingerToml,
    p: &mut Problems,
) -> Option<super::ReferenceToml> {
    let (reference, r_scope) = match &own.reference {
        Some(r) => (Some(r.clone()), l.scope.clone()),
        None => (file.reference.clone(), String::new()),
    };
    p.scope(r_scope);
    if reference.is_none() {
        p.add(
            "reference",
            format!(
                "finger `{}` has no reference: give the hand a [reference] or the finger its own",
                l.def.name
            ),
        );
    }
    reference
}

/// The hand's `[plant]` for one finger, checked to give a finger.
fn finger_plant(file: &ConfigFile, l: &Listed, p: &mut Problems) -> Option<Perturbation> {
    p.scope("");
    let pl = file.plant.validate(l.def.finger.joints(), p)?;
    match pl.finger(&l.def.finger) {
        Ok(_) => Some(pl),
        Err(e) => {
            p.add(
                "plant",
                format!("finger `{}` perturbed is not a finger: {e}", l.def.name),
            );
            None
        }
    }
}

/// A finger's initial state: `[run]`'s for a hand of one (unless the finger has its own),
/// else the finger's own.
fn finger_initial(
    file: &ConfigFile,
    l: &Listed,
    own: &FingerToml,
    one: bool,
    p: &mut Problems,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = l.def.finger.joints();
    if one && own.initial_angles.is_none() && own.initial_rates.is_none() {
        p.scope("");
        let state = initial_state(
            p,
            ("run.initial_angles", "run.initial_rates"),
            (
                file.run.initial_angles.as_ref(),
                file.run.initial_rates.as_ref(),
            ),
            n,
        );
        return super::limits::within(&l.def, state, "run.initial_angles", p);
    }
    if !one && (file.run.initial_angles.is_some() || file.run.initial_rates.is_some()) {
        p.scope("");
        p.add(
            "run.initial_angles",
            "a hand of several fingers gives each finger its own initial_angles and initial_rates",
        );
    }
    p.scope(l.scope.clone());
    let state = initial_state(
        p,
        ("initial_angles", "initial_rates"),
        (own.initial_angles.as_ref(), own.initial_rates.as_ref()),
        n,
    );
    super::limits::within(&l.def, state, "initial_angles", p)
}

/// The document a run records: a hand of one keeps the single-finger form (its finger,
/// controller, reference and initial state at the top); a hand of several lists its fingers.
fn resolve(
    mut file: ConfigFile,
    name: &str,
    fingers: &[Config],
    mut tables: Vec<FingerToml>,
) -> ConfigFile {
    file.name = Some(name.to_string());
    file.preset = None;
    file.servo.channels = Some(
        fingers
            .iter()
            .flat_map(|f| f.servo.channels.clone())
            .collect(),
    );
    if tables.len() == 1 {
        let mut t = tables.remove(0);
        file.controller = t.controller.take().unwrap_or_default();
        file.reference = t.reference.take();
        file.run.initial_angles = t.initial_angles.take();
        file.run.initial_rates = t.initial_rates.take();
        // A preset stays a preset.
        if let Some(Fingers::One(f)) = &file.finger {
            if f.preset.is_some() {
                t.links = None;
                t.preset = f.preset;
            }
        }
        file.finger = Some(Fingers::One(Box::new(t)));
    } else {
        file.reference = None;
        file.run.initial_angles = None;
        file.run.initial_rates = None;
        file.finger = Some(Fingers::Many(tables));
    }
    file
}
