//! What every `summary.json` and bench JSON says about itself: its schema version, the
//! versions of hand and iceoryx2, when the run started, and the settings it ran with.

use serde::Serialize;
use shared::config::Config;

/// Version of the `summary.json` layout (bump with any change of a key's meaning).
pub const SCHEMA_VERSION: u32 = 2;

#[derive(Debug, Clone, Serialize)]
pub struct Meta<S = Settings> {
    pub schema_version: u32,
    pub hand_version: &'static str,
    pub iceoryx2_version: &'static str,
    /// `YYYY-mm-ddTHH:MM:SSZ`.
    pub started_utc: String,
    pub settings: S,
}

/// The settings a run used (the whole configuration is `config.toml` beside it).
#[derive(Debug, Clone, Serialize)]
pub struct Settings {
    pub mode: String,
    pub wake: String,
    pub period_s: f64,
    pub duration_s: f64,
    pub variant: String,
    pub prefix: String,
    pub finger: String,
    pub reference: String,
    pub restart: String,
}

/// What a bench JSON says about itself: a [`Meta`] whose settings are the bench's options as
/// given (defaults filled in), with `bench` (`loop` or `ipc`) among them.
pub type BenchMeta = Meta<serde_json::Value>;

impl BenchMeta {
    /// Started now, with `args`.
    pub fn bench(bench: &'static str, args: &impl Serialize) -> Self {
        let mut settings = serde_json::to_value(args).unwrap_or(serde_json::Value::Null);
        if let Some(map) = settings.as_object_mut() {
            map.insert("bench".into(), bench.into());
        }
        Meta::started(settings)
    }
}

impl<S> Meta<S> {
    /// Started now with `settings`.
    fn started(settings: S) -> Self {
        Meta {
            schema_version: SCHEMA_VERSION,
            hand_version: env!("CARGO_PKG_VERSION"),
            iceoryx2_version: shared::ipc::ICEORYX2_VERSION,
            started_utc: crate::base::run_dir::iso_utc(),
            settings,
        }
    }
}

impl Meta {
    /// A set recorded from outside (`hand record`): only its prefix and finger are known.
    pub fn recorded(prefix: &str, finger: &str) -> Self {
        Self::started(Settings {
            mode: "recorded".into(),
            wake: "unknown".into(),
            period_s: f64::NAN,
            duration_s: f64::NAN,
            variant: "unknown".into(),
            prefix: prefix.to_string(),
            finger: finger.to_string(),
            reference: "external".into(),
            restart: "unknown".into(),
        })
    }

    /// Started now, with `cfg`; `mode` as the run ran (`in-process`, `lockstep`, `realtime`).
    pub fn now(cfg: &Config, mode: &str) -> Self {
        Self::started(Settings {
            mode: mode.to_string(),
            wake: cfg.wake.name().to_string(),
            period_s: cfg.period,
            duration_s: cfg.duration,
            variant: cfg.variant.name().to_string(),
            prefix: cfg.prefix.clone(),
            finger: cfg.finger_name.clone(),
            reference: cfg.reference_name.clone(),
            restart: cfg.supervise.restart.name().to_string(),
        })
    }
}
