//! A reference that drives a servo channel past its pulse limits is refused before anything
//! moves (or, with `servo.allow_clipping`, named in a warning); the worst moment it reports is
//! checked against a brute-force scan of the sine on a grid ten times finer.

use std::path::Path;

use shared::config;

const THUMB: &str = r#"
[finger]
preset = "thumb"
[reference]
kind = "sine"
amplitude = [1.2, 0.5]
[run]
duration = 3.0
"#;

#[test]
fn a_reference_beyond_a_channel_is_refused_naming_channel_joint_time_and_angles() {
    let e = config::parse_hand(THUMB, Path::new("t.toml"), "t").unwrap_err();
    let m = e.to_string();
    assert!(
        m.contains("servo.channels") && m.contains("channel 0 (finger thumb, joint 1)"),
        "{m}"
    );
    assert!(
        !m.contains("channel 1 "),
        "joint 2 swings 0.5 rad, within reach: {m}"
    );
    // Brute force: z = 1.2 sin t on a grid ten times finer than the period; the default
    // channel reaches (2100 − 1520) / 572.96 rad.
    let reach = (2100.0f64 - 1520.0) / (600.0 / 60f64.to_radians());
    let (mut worst_t, mut worst) = (0.0, f64::MIN);
    for i in 0..=30_000 {
        let t = i as f64 * 1e-4;
        let z = 1.2 * f64::sin(t);
        if z > worst {
            (worst_t, worst) = (t, z);
        }
    }
    assert!(worst > reach);
    assert!(
        m.contains(&format!("asks {:.1}°", worst.to_degrees())),
        "{m}"
    );
    assert!(m.contains(&format!("t = {worst_t:.3} s")), "{m}");
    assert!(m.contains(&format!("to {:.1}°", reach.to_degrees())), "{m}");
    assert!(m.contains("servo.allow_clipping"), "{m}");
}

#[test]
fn allow_clipping_turns_the_refusal_into_a_warning() {
    let text = format!("{THUMB}[servo]\nallow_clipping = true\n");
    let hand = config::parse_hand(&text, Path::new("t.toml"), "t").unwrap();
    assert_eq!(hand.warnings.len(), 1, "{:?}", hand.warnings);
    assert!(
        hand.warnings[0].contains("channel 0"),
        "{:?}",
        hand.warnings
    );
    let within = THUMB.replace("1.2, 0.5", "1.0, 0.5");
    let hand = config::parse_hand(&within, Path::new("t.toml"), "t").unwrap();
    assert!(hand.warnings.is_empty());
}

#[test]
fn the_shipped_grasp_reaches_and_the_default_table_does_not() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let grasp = dir.join("hand-grasp.toml");
    let hand = config::load_hand(&grasp).unwrap();
    for f in &hand.fingers {
        assert!(config::reach::overreach(f).is_empty(), "{}", f.finger_name);
    }
    // The same grasp on the default table (neutral at 0°): refused, naming the channels.
    let text = std::fs::read_to_string(&grasp).unwrap();
    let cut = text.find("\n[servo]").unwrap();
    let e = config::parse_hand(&text[..cut], &grasp, "g")
        .unwrap_err()
        .to_string();
    for finger in ["index", "middle", "ring", "little"] {
        assert!(e.contains(&format!("(finger {finger}, joint 2)")), "{e}");
    }
}
