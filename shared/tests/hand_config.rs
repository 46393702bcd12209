//! The hand's configuration (docs/architecture.md §1.2): `[[finger]]` lists, `preset = "hand"`, the hand's
//! sections as defaults, one servo table naming fingers; valid and invalid cases.

use std::path::Path;

use shared::config::{self, ConfigError, Hand};

fn hand(text: &str) -> Result<Hand, ConfigError> {
    config::parse_hand(text, Path::new("hand.toml"), "hand")
}

fn message(text: &str) -> String {
    hand(text).unwrap_err().to_string()
}

const SINE: &str = "[reference]\nkind = \"sine\"\n";

#[test]
fn a_list_of_fingers_shares_the_hands_sections() {
    let h = hand(&format!(
        "[[finger]]\npreset = \"thumb\"\n[[finger]]\npreset = \"index\"\n[finger.controller]\nvariant = \"thesis\"\n[finger.reference]\nkind = \"hold\"\npose = 0.2\n{SINE}[run]\nduration = 1.0\n"
    ))
    .unwrap();
    assert_eq!(h.names(), ["thumb", "index"]);
    let (thumb, index) = (h.finger("thumb").unwrap(), h.finger("index").unwrap());
    assert_eq!(thumb.reference_name, "sine");
    assert_eq!(index.reference_name, "hold");
    assert_eq!(thumb.variant.name(), "preview");
    assert_eq!(index.variant.name(), "thesis");
    assert_eq!(index.weights, shared::sdre::Weights::thesis_index());
    assert_eq!((thumb.duration, index.duration), (1.0, 1.0));
    // Default servo channels: consecutive, finger after finger.
    let ch: Vec<u8> = index.servo.channels.iter().map(|c| c.channel).collect();
    assert_eq!(ch, [2, 3, 4]);
    assert_eq!(index.servo.channels[0].finger.as_deref(), Some("index"));
    // The recorded document lists both, and reads back to the same hand.
    let doc = toml::to_string_pretty(&h.source).unwrap();
    let again = hand(&doc).unwrap();
    assert_eq!(again.names(), h.names());
    assert_eq!(again.finger("index").unwrap().weights, index.weights);
    assert_eq!(toml::to_string_pretty(&again.source).unwrap(), doc);
}

#[test]
fn the_five_finger_preset() {
    let h = hand(&format!("preset = \"hand\"\n{SINE}")).unwrap();
    assert_eq!(h.names(), ["thumb", "index", "middle", "ring", "little"]);
    let joints: Vec<usize> = h.fingers.iter().map(|f| f.joints()).collect();
    assert_eq!(joints, [2, 3, 3, 3, 3]);
    for f in &h.fingers {
        assert!(f
            .finger
            .links()
            .iter()
            .all(|l| l.min_angle.is_some() && l.max_angle.is_some()));
    }
    // The thumb and index keep the thesis' links (limits added).
    assert_eq!(h.fingers[1].finger.links()[0].mass, 0.045);
    assert_eq!(h.fingers[0].weights, shared::sdre::Weights::thesis_thumb());
    assert_eq!(h.fingers[4].servo.channels.last().unwrap().channel, 13);
    // Its recorded document is a list of explicit fingers that reads back the same.
    let again = hand(&toml::to_string(&h.source).unwrap()).unwrap();
    assert_eq!(again.fingers[3].finger, h.fingers[3].finger);
}

#[test]
fn a_file_of_one_finger_is_a_hand_of_one() {
    let h = hand(&format!("[finger]\npreset = \"thumb\"\n{SINE}")).unwrap();
    assert_eq!(h.names(), ["thumb"]);
    let c = h.clone().select(None, Path::new("x")).unwrap();
    assert_eq!(c.finger_name, "thumb");
    let two = hand(&format!(
        "[[finger]]\npreset = \"thumb\"\n[[finger]]\npreset = \"index\"\n{SINE}"
    ))
    .unwrap();
    let m = two
        .clone()
        .select(None, Path::new("x.toml"))
        .unwrap_err()
        .to_string();
    assert!(m.contains("2 fingers") && m.contains("--finger"), "{m}");
    let m = two
        .select(Some("ring"), Path::new("x.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        m.contains("no finger `ring`") && m.contains("thumb, index"),
        "{m}"
    );
}

#[test]
fn bad_hands_name_the_key() {
    let cases = [
        // (document, key, fragment)
        (SINE.to_string(), "finger", "give a [finger]"),
        (format!("preset = \"hand\"\n[finger]\npreset = \"thumb\"\n{SINE}"), "preset", "not both"),
        (format!("[[finger]]\npreset = \"index\"\n[[finger]]\npreset = \"index\"\n{SINE}"), "finger[2].name", "two fingers"),
        ("[[finger]]\npreset = \"index\"\n[[finger]]\npreset = \"thumb\"\n[finger.reference]\nkind = \"hold\"\npose = 0.0\n".to_string(), "reference", "`index` has no reference"),
        (format!("[[finger]]\npreset = \"index\"\n[[finger]]\nlinks = []\n{SINE}"), "finger[2].links", "1 to 4"),
        (format!("[[finger]]\npreset = \"index\"\n[[finger]]\npreset = \"thumb\"\nname = \"a/b\"\n{SINE}"), "finger[2].name", "letters"),
        (format!("[[finger]]\npreset = \"index\"\n[finger.controller]\nq = [1.0]\n{SINE}"), "finger[1].controller.q", "expected 6"),
        (format!("[[finger]]\npreset = \"index\"\n[[finger]]\npreset = \"thumb\"\n{SINE}[run]\ninitial_angles = [0.0, 0.0]\n"), "run.initial_angles", "its own"),
        (format!("[[finger]]\npreset = \"index\"\ninitial_angles = [0.0]\n{SINE}"), "finger[1].initial_angles", "expected 3"),
        (format!("[[finger]]\npreset = \"index\"\n[[finger]]\npreset = \"thumb\"\n{SINE}[[servo.channels]]\nchannel = 0\nweights = [1.0, 0.0]\ngain = 500.0\nneutral = 1500.0\nmin = 1000.0\nmax = 2000.0\n"), "servo.channels[1].finger", "name the finger"),
        (format!("[finger]\npreset = \"index\"\n{SINE}[[servo.channels]]\nchannel = 0\nfinger = \"ring\"\nweights = [1.0, 0.0, 0.0]\ngain = 500.0\nneutral = 1500.0\nmin = 1000.0\nmax = 2000.0\n"), "servo.channels[1].finger", "no finger `ring`"),
        (format!("[[finger]]\npreset = \"hand\"\n{SINE}"), "line 2", "unknown variant `hand`"),
        (format!("[[finger]]\npreset = \"index\"\ncolour = 1\n{SINE}"), "line 3", "unknown field `colour`"),
    ];
    for (doc, key, fragment) in cases {
        let m = message(&doc);
        assert!(
            m.contains(key) && m.contains(fragment),
            "{key}: {m}\n---\n{doc}"
        );
    }
    let nine: String = (0..9)
        .map(|i| format!("[[finger]]\npreset = \"index\"\nname = \"f{i}\"\n"))
        .collect();
    let m = message(&format!("{nine}{SINE}"));
    assert!(m.contains("1 to 8 fingers"), "{m}");
}

/// References and initial angles within bounds: an absurd amplitude, a hold pose or initial
/// angles outside a joint's limits are refused, naming the key (and the finger and joint).
#[test]
fn references_and_initial_angles_stay_within_bounds() {
    let cases = [
        (
            "preset = \"hand\"\n[reference]\nkind = \"sine\"\namplitude = 1e308\n".to_string(),
            "reference.amplitude: 1e308 is outside ±10 rad",
        ),
        (
            "preset = \"hand\"\n[reference]\nkind = \"hold\"\npose = -1.5\n".to_string(),
            "reference.pose: thumb joint 1: -1.5 rad is outside its limits",
        ),
        (
            format!(
                "[finger]\nname = \"f\"\n[[finger.links]]\nlength = 0.05\nmass = 0.02\ninertia = 4e-6\n\
                 min_angle = -0.2\nmax_angle = 1.6\n{SINE}[run]\ninitial_angles = [3.0]\n"
            ),
            "run.initial_angles: f joint 1: 3 rad is outside its limits [-0.2000, 1.6000] rad",
        ),
    ];
    for (text, says) in cases {
        let m = message(&text);
        assert!(m.contains(says), "{says}: {m}");
    }
    // Within the limits: accepted.
    hand("preset = \"hand\"\n[reference]\nkind = \"hold\"\npose = 0.2\n").unwrap();
}
