//! Strict configuration parsing and validation: every shipped file is valid, and bad input is an
//! error that names the file and the key.

use std::path::Path;

use shared::config::{self, ConfigError};

fn parse(text: &str) -> Result<config::Config, ConfigError> {
    config::parse(text, Path::new("test.toml"), "test")
}

const BASE: &str = r#"
[finger]
preset = "thumb"
[reference]
kind = "sine"
"#;

fn message(text: &str) -> String {
    parse(text).unwrap_err().to_string()
}

#[test]
fn shipped_configurations_are_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            config::load_hand(&path).unwrap_or_else(|e| panic!("{e}"));
            count += 1;
        }
    }
    assert!(count >= 8);
    let d = config::builtin_default();
    assert_eq!(d.name, "thumb-sine-preview");
    assert_eq!(d.variant, shared::sdre::Variant::Preview);
}

#[test]
fn minimal_file_gets_the_documented_defaults() {
    let c = parse(BASE).unwrap();
    assert_eq!(c.name, "test");
    assert_eq!((c.period, c.duration, c.steps()), (0.001, 10.0, 10_000));
    assert_eq!(c.weights, shared::sdre::Weights::thesis_thumb());
    assert_eq!((c.preview_points, c.preview_spacing), (64, 0.02));
    assert_eq!(c.reference, shared::reference::Reference::thesis_sine());
    // The excitation's defaults: within the thumb's limits, about their middles.
    let c = parse("[finger]\npreset = \"thumb\"\n[reference]\nkind = \"excitation\"\nrange = [[-0.3, 0.9], [-0.2, 0.9]]\n").unwrap();
    assert_eq!(c.reference_name, "excitation");
    for (j, (lo, hi)) in [(-0.3, 0.9), (-0.2, 0.9)].into_iter().enumerate() {
        for i in 0..5000 {
            let (q, qd, _) = c.reference.joint(j, i as f64 * 1e-3);
            assert!(
                q > lo && q < hi && qd.abs() <= 2.0 + 1e-3,
                "joint {j}: {q} {qd}"
            );
        }
    }
}

#[test]
fn unknown_keys_are_errors_naming_the_key() {
    let m = message(&format!("{BASE}\n[run]\nperiod = 0.001\nperoid = 0.002\n"));
    assert!(m.contains("test.toml") && m.contains("peroid"), "{m}");
    let m = message(&format!("colour = \"red\"\n{BASE}"));
    assert!(m.contains("colour"), "{m}");
    let m = message("[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\namplitud = 1.0\n");
    assert!(m.contains("amplitud"), "{m}");
    let m = message("[finger]\npreset = \"pinky\"\n[reference]\nkind = \"sine\"\n");
    assert!(m.contains("pinky"), "{m}");
    let m = message("[finger]\npreset = \"thumb\"\n[reference]\nkind = \"square\"\n");
    assert!(m.contains("square"), "{m}");
}

#[test]
fn bad_values_name_their_key() {
    let cases = [
        ("[controller]\nq = [1.0, 2.0, 3.0]\n", "controller.q"),
        ("[controller]\nr = [1.0, -2.0]\n", "controller.r"),
        ("[controller]\nf = [1.0, 1.0, 1.0, -1.0]\n", "controller.f"),
        (
            "[controller]\npreview_points = 500\n",
            "controller.preview_points",
        ),
        (
            "[controller]\npreview_spacing = 0.0\n",
            "controller.preview_spacing",
        ),
        (
            "[controller]\npredict_angle_tolerance = 0.0\n",
            "controller.predict_angle_tolerance",
        ),
        (
            "[controller]\npredict_rate_tolerance = 1e3\n",
            "controller.predict_rate_tolerance",
        ),
        ("[controller]\nschedule = \"sometimes\"\n", "schedule"),
        ("[run]\nperiod = -0.001\n", "run.period"),
        ("[run]\nduration = 10.0005\n", "run.duration"),
        ("[run]\nplant_substeps = 0\n", "run.plant_substeps"),
        ("[run]\nduration = 2e7\n", "run.duration"),
        ("[run]\ninitial_angles = [0.0]\n", "run.initial_angles"),
        ("[ipc]\nmax_subscribers = 3\n", "ipc.max_subscribers"),
        ("[plant]\nmass_scale = 0.0\n", "plant.mass_scale"),
        (
            "[plant]\nmass_scale = [1.0, 1.1, 1.2]\n",
            "plant.mass_scale",
        ),
        (
            "[plant]\ninertia_scale = [1.0, 20.0]\n",
            "plant.inertia_scale",
        ),
        (
            "[plant]\nviscous_friction = -0.1\n",
            "plant.viscous_friction",
        ),
        (
            "[plant]\ncoulomb_friction = 2.0\n",
            "plant.coulomb_friction",
        ),
        ("[plant]\ntorque_limit = -1.0\n", "plant.torque_limit"),
        // The thesis' method runs as published: never with the observer.
        (
            "[controller]\nvariant = \"thesis\"\ndisturbance = \"observer\"\n",
            "controller.disturbance",
        ),
        (
            "[controller]\nobserver_bandwidth = 0.0\n",
            "controller.observer_bandwidth",
        ),
        (
            "[controller]\nobserver_bandwidth = 1e5\n",
            "controller.observer_bandwidth",
        ),
        (
            "[controller]\ntorque_limit = -0.5\n",
            "controller.torque_limit",
        ),
        (
            "[controller]\ntorque_limit = 101.0\n",
            "controller.torque_limit",
        ),
        ("[plant]\ndelay_periods = 51\n", "plant.delay_periods"),
        ("[plant]\nangle_noise = 1.0\n", "plant.angle_noise"),
        ("[plant]\nrate_noise = -1.0\n", "plant.rate_noise"),
        // The centre of mass pushed beyond the link's end.
        ("[plant]\ncom_scale = 3.0\n", "plant"),
        ("[plant]\nfriction = 0.1\n", "friction"),
    ];
    for (extra, key) in cases {
        let m = message(&format!("{BASE}{extra}"));
        assert!(m.contains(key) && m.contains("test.toml"), "{key}: {m}");
    }
    let m = message(
        "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\namplitude = [1.0, 2.0, 3.0]\n",
    );
    assert!(m.contains("reference.amplitude"), "{m}");
    // An excitation: its keys in range, and joints with limits to move within.
    let exc = "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"excitation\"\nrange = [[-0.3, 1.2], [-0.2, 1.4]]\n";
    for (extra, key) in [
        ("harmonics = 0\n", "reference.harmonics"),
        ("harmonics = 11\n", "reference.harmonics"),
        ("fill = 0.0\n", "reference.fill"),
        ("fill = 1.5\n", "reference.fill"),
        ("peak_rate = -1.0\n", "reference.peak_rate"),
        ("base_frequency_hz = 20.0\n", "reference.base_frequency_hz"),
    ] {
        let m = message(&format!("{exc}{extra}"));
        assert!(m.contains(key), "{key}: {m}");
    }
    let m = message("[finger]\n[[finger.links]]\nlength = 0.04\nmass = 0.01\ninertia = 1e-6\n[controller]\nq = [1.0, 1.0]\nr = [1.0]\n[reference]\nkind = \"excitation\"\n");
    assert!(
        m.contains("min_angle") && m.contains("reference.range"),
        "{m}"
    );
    let m = message("[finger]\npreset = \"thumb\"\n[reference]\nkind = \"excitation\"\nrange = [[1.0, 0.0], [0.0, 1.0]]\n");
    assert!(m.contains("reference.range"), "{m}");
    let m = message(
        "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"excitation\"\nrange = [[0.0, 1.0]]\n",
    );
    assert!(m.contains("reference.range"), "{m}");
    let m = message("[finger]\n[[finger.links]]\nlength = 0.04\nmass = 0.01\ninertia = 1e-6\ncoulomb = -1.0\n[controller]\nq = [1.0, 1.0]\nr = [1.0]\n");
    assert!(m.contains("coulomb"), "{m}");
    let m = message("[finger]\n[[finger.links]]\nlength = 0.04\nmass = 0.0\ninertia = 1e-6\n[controller]\nq = [1.0, 1.0]\nr = [1.0]\n[reference]\nkind = \"hold\"\npose = 0.1\n");
    assert!(m.contains("finger.links[1].mass"), "{m}");
    let m = message("[finger]\n[[finger.links]]\nlength = 0.04\nmass = 0.01\ninertia = 1e-6\n[reference]\nkind = \"hold\"\npose = 0.1\n");
    assert!(m.contains("controller.q"), "{m}");
    let m = message("[reference]\nkind = \"sine\"\n");
    assert!(m.contains("finger"), "{m}");
}

#[test]
fn custom_links_and_every_reference_kind_parse() {
    let text = r#"
name = "custom-min-jerk"
[finger]
[[finger.links]]
length = 0.05
mass = 0.02
inertia = 4e-6
com = 0.02
friction = 1e-5
[[finger.links]]
length = 0.03
mass = 0.01
inertia = 1e-6
min_angle = -0.2
max_angle = 1.6
[controller]
variant = "exact"
q = [1e15, 1e10, 1e15, 1e10]
r = [1e18, 1e18]
[reference]
kind = "min-jerk"
from = 0.0
to = [0.5, 1.0]
start = 0.5
duration = 2.0
[run]
duration = 3.0
initial_angles = [0.1, 0.0]
"#;
    let c = parse(text).unwrap();
    assert_eq!(
        (c.name.as_str(), c.joints(), c.steps()),
        ("custom-min-jerk", 2, 3000)
    );
    assert!(parse(&BASE.replace("kind = \"sine\"", "kind = \"hold\"\npose = [0.2, 0.1]")).is_ok());
    assert!(parse(&BASE.replace("kind = \"sine\"", "kind = \"cubic\"")).is_ok());
}

#[test]
fn missing_file_names_the_path() {
    let m = config::load(Path::new("/nonexistent/hand.toml"))
        .unwrap_err()
        .to_string();
    assert!(m.contains("/nonexistent/hand.toml"), "{m}");
}

#[test]
fn realtime_and_servo_keys_are_validated() {
    let m = message(&format!("{BASE}[realtime]\npriority = 120\n"));
    assert!(m.contains("realtime.priority"), "{m}");
    let m = message(&format!("{BASE}[realtime.controller]\ncpus = [5000]\n"));
    assert!(m.contains("realtime.controller.cpus"), "{m}");
    let m = message(&format!("{BASE}[servo]\nframe_rate = 0.0\n"));
    assert!(m.contains("servo.frame_rate"), "{m}");
    let m = message(&format!(
        "{BASE}[[servo.channels]]\nchannel = 0\nweights = [1.0]\ngain = 500.0\nneutral = 1500.0\nmin = 1000.0\nmax = 2000.0\n"
    ));
    assert!(
        m.contains("servo.channels[1]") && m.contains("weights"),
        "{m}"
    );
    let c = parse(&format!(
        "{BASE}[servo]\nboard = \"ssc32\"\non_silence = \"park\"\n"
    ))
    .unwrap();
    assert_eq!(
        c.servo.channels.len(),
        2,
        "one Futaba S3114 per joint by default"
    );
    assert_eq!(c.servo.board, shared::config::servo::BoardKind::Ssc32);
}

#[test]
fn servo_channel_numbers_fit_the_board_and_appear_once() {
    let ch = |n: u8| {
        format!("[[servo.channels]]\nchannel = {n}\nweights = [1.0, 0.0]\ngain = 500.0\nneutral = 1500.0\nmin = 1000.0\nmax = 2000.0\n")
    };
    let m = message(&format!("{BASE}{}", ch(24)));
    assert!(
        m.contains("servo.channels[1].channel") && m.contains("0 to 23"),
        "a Maestro has channels 0 to 23: {m}"
    );
    let c = parse(&format!("{BASE}[servo]\nboard = \"ssc32\"\n{}", ch(31))).unwrap();
    assert_eq!(c.servo.channels[0].channel, 31, "an SSC-32 has 32 channels");
    let m = message(&format!("{BASE}{}{}", ch(3), ch(3)));
    assert!(
        m.contains("servo.channels[2].channel") && m.contains("twice"),
        "{m}"
    );
}

#[test]
fn wake_ups_and_the_spin_margin() {
    // Unset: spin in lockstep (the default mode), event in realtime.
    let c = parse(BASE).unwrap();
    assert_eq!(
        (c.mode, c.wake),
        (config::Mode::Lockstep, config::Wake::Spin)
    );
    let c = parse(&format!("{BASE}[ipc]\nmode = \"realtime\"\n")).unwrap();
    assert_eq!(c.wake, config::Wake::Event);
    let mut c = parse(BASE).unwrap();
    let o = config::Overrides {
        mode: Some(config::Mode::Realtime),
        ..Default::default()
    };
    c.apply(&o, std::path::Path::new("test")).unwrap();
    assert_eq!(
        c.wake,
        config::Wake::Event,
        "--mode realtime, ipc.wake unset"
    );
    assert_eq!(
        c.lead_ns, 0,
        "--mode realtime, ipc.lead unset: event's lead"
    );
    let c = parse(&format!("{BASE}[ipc]\nwake = \"event\"\n")).unwrap();
    assert_eq!(c.wake, config::Wake::Event, "set, it is kept in lockstep");
    assert_eq!(c.spin_margin_ns, 300_000, "documented default 0.0003 s");
    let c = parse(&format!(
        "{BASE}[ipc]\nwake = \"hybrid\"\nspin_margin = 0.0005\n"
    ))
    .unwrap();
    assert_eq!((c.wake, c.spin_margin_ns), (config::Wake::Hybrid, 500_000));
    let m = message(&format!("{BASE}[ipc]\nspin_margin = -1.0\n"));
    assert!(m.contains("ipc.spin_margin"), "{m}");
    let m = message(&format!("{BASE}[ipc]\nwake = \"sometimes\"\n"));
    assert!(m.contains("sometimes"), "{m}");
}

#[test]
fn the_lead_is_up_to_a_quarter_period() {
    // Unset: a twentieth of the period for a polling set, 0 with event wake-up.
    let c = parse(BASE).unwrap();
    assert_eq!((c.wake, c.lead_ns), (config::Wake::Spin, 50_000));
    let c = parse(&format!("{BASE}[ipc]\nwake = \"event\"\n")).unwrap();
    assert_eq!(c.lead_ns, 0);
    let c = parse(&format!(
        "{BASE}[run]\nperiod = 0.002\n[ipc]\nwake = \"hybrid\"\n"
    ))
    .unwrap();
    assert_eq!(c.lead_ns, 100_000);
    let c = parse(&format!("{BASE}[ipc]\nlead = 0.00005\n")).unwrap();
    assert_eq!(c.lead_ns, 50_000);
    let c = parse(&format!(
        "{BASE}[run]\nperiod = 0.001\n[ipc]\nlead = 0.00025\n"
    ))
    .unwrap();
    assert_eq!(c.lead_ns, 250_000, "a quarter period is allowed");
    for bad in ["0.0003", "-0.00001", "nan"] {
        let m = message(&format!(
            "{BASE}[run]\nperiod = 0.001\n[ipc]\nlead = {bad}\n"
        ));
        assert!(
            m.contains("ipc.lead") && m.contains("quarter"),
            "{bad}: {m}"
        );
    }
}

#[test]
fn feedback_needs_a_maestro_free_inputs_and_every_joint() {
    let ch = |n: u8, w: &str, input: u8| {
        format!("[[servo.channels]]\nchannel = {n}\nweights = {w}\ngain = 500.0\nneutral = 1500.0\nmin = 1000.0\nmax = 2000.0\nfeedback = {{ input = {input}, at_min = 100.0, at_max = 900.0 }}\n")
    };
    let two = format!("{}{}", ch(0, "[1.0, 0.0]", 6), ch(1, "[0.5, 1.0]", 7));
    // Half the sine: channel 1 follows 0.5 q1 + q2 and reaches ±1 rad.
    let c = parse(&format!("{BASE}amplitude = 0.5\n{two}")).unwrap();
    let fs = c.servo.feedback.expect("feedback configured");
    assert_eq!(fs.channels, [0, 1]);
    // pinv of [[1, 0], [0.5, 1]] is its inverse [[1, 0], [−0.5, 1]].
    let want = [[1.0, 0.0], [-0.5, 1.0]];
    for (row, w) in fs.pinv.iter().zip(want) {
        for (a, b) in row.iter().zip(w) {
            assert!((a - b).abs() < 1e-12, "{:?}", fs.pinv);
        }
    }
    let m = message(&format!("{BASE}[servo]\nboard = \"ssc32\"\n{two}"));
    assert!(
        m.contains("servo.channels[1].feedback") && m.contains("Maestro"),
        "{m}"
    );
    let m = message(&format!(
        "{BASE}{}{}",
        ch(0, "[1.0, 0.0]", 1),
        ch(1, "[0.0, 1.0]", 7)
    ));
    assert!(
        m.contains("servo.channels[1].feedback") && m.contains("input 1"),
        "{m}"
    );
    let m = message(&format!("{BASE}{}", ch(0, "[1.0, 0.0]", 6)));
    assert!(
        m.contains("servo.channels") && m.contains("1 of the 2 joints"),
        "{m}"
    );
    let m = message(&format!("{BASE}{}", ch(0, "[1.0, 0.0]", 12)));
    assert!(m.contains("analog input"), "{m}");
}

#[test]
fn every_problem_of_a_file_is_reported_at_once() {
    let m = message(&format!(
        "{BASE}[run]\nperiod = -1.0\nplant_substeps = 0\n[ipc]\npeer_timeout = 1e300\n[servo]\nbaud = 0\n"
    ));
    for key in [
        "run.period",
        "run.plant_substeps",
        "ipc.peer_timeout",
        "servo.baud",
    ] {
        assert!(m.contains(&format!("test.toml: {key}:")), "{key}: {m}");
    }
    assert!(m.contains("4 problems"), "{m}");
}

#[test]
fn values_accepted_silently_before_are_refused_with_their_key() {
    let cases = [
        ("[servo]\ntimeout_periods = 0\n", "servo.timeout_periods"),
        ("[servo]\nbaud = 0\n", "servo.baud"),
        ("[servo]\nbaud = 7\n", "servo.baud"),
        ("[servo]\nboard = \"ssc32\"\nbaud = 57600\n", "servo.baud"),
        ("[servo]\nframe_rate = 1e9\n", "servo.frame_rate"),
        ("[servo]\nframe_rate = 1e-300\n", "servo.frame_rate"),
        // 300 frames a second of two channels do not fit on a 9600 baud line.
        (
            "[servo]\nbaud = 9600\nframe_rate = 300.0\n",
            "servo.frame_rate",
        ),
        ("[realtime]\ncpus = [100000]\n", "realtime.cpus"),
        (
            "[realtime.controller]\ncpus = [4096]\n",
            "realtime.controller.cpus",
        ),
        ("[realtime]\npriority = 200\n", "realtime.priority"),
        ("[ipc]\npeer_timeout = 1e300\n", "ipc.peer_timeout"),
        ("[run]\nperiod = 1e-9\n", "run.period"),
        // Two loops are plant-sim's alone.
        (
            "[supervise]\ncontrollers = \"two\"\n",
            "supervise.controllers",
        ),
    ];
    for (extra, key) in cases {
        let m = message(&format!("{BASE}{extra}"));
        assert!(m.contains(&format!("{key}:")), "{key}: {m}");
    }
    for bad in ["../../../escaped", "/tmp/abs", "..", ".hidden", "a/b"] {
        let m = message(&format!("name = \"{bad}\"\n{BASE}"));
        assert!(m.contains("name:"), "{bad}: {m}");
    }
    // A frame that fits: two Maestro channels at 50 Hz on 9600 baud.
    parse(&format!("{BASE}[servo]\nbaud = 9600\n")).unwrap();
}

#[test]
fn the_resolved_form_has_every_default_and_parses_to_the_same_configuration() {
    let c = parse(BASE).unwrap();
    let text = toml::to_string_pretty(&c.source).unwrap();
    for key in [
        "name = \"test\"",
        "period = 0.001",
        "prefix = \"hand\"",
        "variant = \"preview\"",
        "timeout_periods = 5",
        "[[servo.channels]]",
        "initial_angles",
    ] {
        assert!(text.contains(key), "{key} missing:\n{text}");
    }
    let again = parse(&text).unwrap();
    assert_eq!(again.weights, c.weights);
    assert_eq!(again.servo.channels, c.servo.channels);
    assert_eq!((again.period, again.duration), (c.period, c.duration));
    assert_eq!(toml::to_string_pretty(&again.source).unwrap(), text);
}

/// Every key path of the schema: `section.key`, array items as `[]`, the reference's kinds
/// merged.
fn schema_keys() -> std::collections::BTreeSet<String> {
    let schema = serde_json::to_value(config::schema()).unwrap();
    let defs = &schema["definitions"];
    fn resolve<'a>(v: &'a serde_json::Value, defs: &'a serde_json::Value) -> &'a serde_json::Value {
        let r = v
            .get("$ref")
            .or_else(|| v.get("allOf").and_then(|a| a[0].get("$ref")))
            .and_then(|r| r.as_str());
        match r {
            Some(r) => resolve(&defs[r.trim_start_matches("#/definitions/")], defs),
            None => v,
        }
    }
    // Alternatives merge (nested too); a list of tables (`[[finger]]` beside `[finger]`) has
    // the keys of its tables.
    fn alternatives<'a>(
        v: &'a serde_json::Value,
        defs: &'a serde_json::Value,
        out: &mut Vec<&'a serde_json::Value>,
    ) {
        out.push(v);
        for k in ["oneOf", "anyOf"] {
            for a in v.get(k).and_then(|a| a.as_array()).into_iter().flatten() {
                let a = resolve(a, defs);
                alternatives(a.get("items").map_or(a, |i| resolve(i, defs)), defs, out);
            }
        }
    }
    fn walk(
        v: &serde_json::Value,
        defs: &serde_json::Value,
        at: &str,
        out: &mut std::collections::BTreeSet<String>,
    ) {
        let v = resolve(v, defs);
        let v = if let Some(items) = v.get("items") {
            let item = resolve(items, defs);
            if item.get("properties").is_none() {
                return;
            }
            walk(item, defs, &format!("{at}[]"), out);
            return;
        } else {
            v
        };
        let mut objects = vec![];
        alternatives(v, defs, &mut objects);
        for o in objects {
            if let Some(props) = o.get("properties").and_then(|p| p.as_object()) {
                for (k, p) in props {
                    let key = if at.is_empty() {
                        k.clone()
                    } else {
                        format!("{at}.{k}")
                    };
                    out.insert(key.clone());
                    walk(p, defs, &key, out);
                }
            }
        }
    }
    let mut out = Default::default();
    walk(&schema, defs, "", &mut out);
    out
}

#[test]
fn the_configuration_reference_documents_every_key_of_the_schema_and_no_other() {
    let page = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/configuration.md");
    let section = &std::fs::read_to_string(page).unwrap();
    // First column of the table: `a.b`, `.c` (a sibling of the key before it).
    let mut documented = std::collections::BTreeSet::new();
    for row in section.lines().filter(|l| l.starts_with("| `")) {
        let first = row.split(" | ").next().unwrap().trim_start_matches("| ");
        let mut parent = String::new();
        for tok in first.split(',').map(|t| t.trim().trim_matches('`')) {
            let key = if let Some(rest) = tok.strip_prefix('.') {
                format!("{parent}.{rest}")
            } else {
                tok.to_string()
            };
            parent = key
                .rsplit_once('.')
                .map_or(String::new(), |(p, _)| p.to_string());
            documented.insert(key);
        }
    }
    let schema = schema_keys();
    for key in &documented {
        assert!(
            schema.contains(key),
            "docs/configuration.md documents `{key}`, which the schema lacks"
        );
    }
    // Sections and tables (keys with keys below them) are documented by their keys.
    let parents: std::collections::BTreeSet<String> = schema
        .iter()
        .filter_map(|k| {
            k.rsplit_once('.')
                .map(|(p, _)| p.trim_end_matches("[]").to_string())
        })
        .collect();
    for key in schema.iter().filter(|k| !parents.contains(*k)) {
        let last = key.rsplit('.').next().unwrap();
        assert!(
            documented.contains(key)
                || section.contains(&format!("`{last}`"))
                || documented.iter().any(|d| d.ends_with(&format!(".{last}"))),
            "the schema's `{key}` is not in docs/configuration.md's table"
        );
    }
}
