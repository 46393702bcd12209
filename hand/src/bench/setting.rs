//! What each trial of `hand bench loop` runs with besides its rate: every combination of the
//! wake-ups, schedules, groupings, layouts and gateways asked for, the configuration's by
//! default.

use shared::config::{Grouping, Hand, Layout, Mode, Schedule, Wake};

use super::beside::GatewayMode;
use super::chain::LoopArgs;

/// What a trial runs with besides its rate.
#[derive(Debug, Clone, Copy)]
pub(super) struct Setting {
    pub wake: Wake,
    pub schedule: Schedule,
    pub controllers: Grouping,
    pub plant_threads: Grouping,
    pub layout: Layout,
    /// `ipc.lead` (s), and what it is unset for this wake-up at this rate.
    pub lead: f64,
    pub default_lead: f64,
    pub gateway: GatewayMode,
}

impl Setting {
    /// The trial's name: the wake-up, then `-measured` for that schedule (`predicted` is the
    /// default), `-per-finger` for a controller process per finger, `-plant-threads` for a
    /// plant-sim thread per finger, `-plant-one` for one loop (the defaults: one controller
    /// process, plant-sim in two loops), `-free` for the free layout (`split` is the default),
    /// `-lead<µs>us` for a lead other than the wake-up's default, then `-gw-<mode>` with a
    /// gateway.
    pub fn name(&self) -> String {
        let mut n = self.wake.name().to_string();
        if self.schedule == Schedule::Measured {
            n += "-measured";
        }
        if self.controllers == Grouping::PerFinger {
            n += "-per-finger";
        }
        match self.plant_threads {
            Grouping::PerFinger => n += "-plant-threads",
            Grouping::One => n += "-plant-one",
            Grouping::Two => {}
        }
        if self.layout == Layout::Free {
            n += "-free";
        }
        if self.lead != self.default_lead {
            n += &format!("-lead{}us", (self.lead * 1e6).round());
        }
        if self.gateway != GatewayMode::Off {
            n += &format!("-gw-{}", self.gateway.name());
        }
        n
    }
}

/// The settings as used in place of the options as typed: the configuration (a file or the
/// built-in), its fingers, and every wake-up, schedule, grouping, layout and gateway run,
/// defaults resolved.
pub(super) fn resolved(
    meta: &mut crate::meta::BenchMeta,
    settings: &[Setting],
    base: &Hand,
    args: &LoopArgs,
) {
    let Some(map) = meta.settings.as_object_mut() else {
        return;
    };
    let names = |f: &dyn Fn(&Setting) -> &'static str| {
        let mut v: Vec<&str> = Vec::new();
        for s in settings {
            if !v.contains(&f(s)) {
                v.push(f(s));
            }
        }
        serde_json::json!(v)
    };
    map.insert("wake".into(), names(&|s| s.wake.name()));
    map.insert("schedule".into(), names(&|s| s.schedule.name()));
    map.insert("controllers".into(), names(&|s| s.controllers.name()));
    map.insert("plant_threads".into(), names(&|s| s.plant_threads.name()));
    map.insert("layout".into(), names(&|s| s.layout.name()));
    map.insert("gateway".into(), names(&|s| s.gateway.name()));
    let mut leads: Vec<f64> = Vec::new();
    for s in settings {
        if !leads.contains(&s.lead) {
            leads.push(s.lead);
        }
    }
    map.insert("lead_s".into(), serde_json::json!(leads));
    let config = match &args.config {
        Some(p) => p.display().to_string(),
        None => "built-in thumb-sine-preview".into(),
    };
    map.insert("config".into(), config.into());
    let fingers: Vec<&str> = base
        .fingers
        .iter()
        .map(|f| f.finger_name.as_str())
        .collect();
    map.insert("fingers".into(), serde_json::json!(fingers));
    map.insert("period_s".into(), (1.0 / args.rate).into());
}

/// `list`, or `default` alone when it is empty.
fn or<T: Clone>(list: &[T], default: T) -> Vec<T> {
    if list.is_empty() {
        vec![default]
    } else {
        list.to_vec()
    }
}

/// Every combination of the wake-ups, schedules, groupings, layouts and gateways asked for
/// (the configuration's, and no gateway, by default).
pub(super) fn settings(base: &Hand, args: &LoopArgs) -> Vec<Setting> {
    let first = &base.fingers[0];
    // The bench runs realtime: the configuration's wake-up if it sets one, else realtime's.
    let wake = first
        .source
        .ipc
        .wake
        .unwrap_or(Wake::default_for(Mode::Realtime));
    let wakes = or(&args.wake, wake);
    let schedules = or(&args.schedule, first.prediction.schedule);
    let controllers = or(&args.controllers, first.supervise.controllers);
    let plants = or(&args.plant_threads, first.supervise.plant_threads);
    let layouts = or(
        &args.layout,
        first.source.realtime.layout.unwrap_or_default(),
    );
    let gateways = or(&args.gateway, GatewayMode::Off);
    let lead = first.source.ipc.lead;
    let mut settings = Vec::new();
    for wake in wakes {
        for &schedule in &schedules {
            for (&controllers, &plant_threads) in pairs(&controllers, &plants) {
                for (&layout, &lead) in pairs(&layouts, &leads(args, lead, wake)) {
                    for &gateway in &gateways {
                        settings.push(Setting {
                            wake,
                            schedule,
                            controllers,
                            plant_threads,
                            layout,
                            lead,
                            default_lead: shared::config::ipc::default_lead(wake, 1.0 / args.rate),
                            gateway,
                        });
                    }
                }
            }
        }
    }
    settings
}

/// The leads asked for, else the configuration's (unset: the wake-up's default).
fn leads(args: &LoopArgs, lead: Option<f64>, wake: Wake) -> Vec<f64> {
    let default = lead.unwrap_or(shared::config::ipc::default_lead(wake, 1.0 / args.rate));
    or(&args.lead, default)
}

/// Every pair of `a` and `b`.
fn pairs<'a, A, B>(a: &'a [A], b: &'a [B]) -> impl Iterator<Item = (&'a A, &'a B)> {
    a.iter().flat_map(move |x| b.iter().map(move |y| (x, y)))
}
