//! The servo-bridge binary's command line, its thin `main.rs` over `servo_bridge::run`: its own
//! `--port` and `--resume`, and exit code 2 for a state to resume from that is not one.

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_servo-bridge");

#[test]
fn version_its_own_options_and_a_bad_resume() {
    let o = Command::new(BIN).arg("--version").output().unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("servo-bridge "));
    let o = Command::new(BIN).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    for own in ["--port", "--resume", "hybrid"] {
        assert!(help.contains(own), "{own}:\n{help}");
    }
    let thumb = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/thumb-sine.toml");
    for (resume, expected) in [
        ("bogus", "no `=`"),
        ("thumb=1,2/3", "as many rates as angles"),
    ] {
        let o = Command::new(BIN)
            .args(["--config", thumb, "--resume", resume])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{resume}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(resume) && err.contains(expected), "{err}");
    }
}
