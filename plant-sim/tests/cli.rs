//! The plant-sim binary's command line, its thin `main.rs` over `plant_sim::run`: `--version`,
//! the options every process takes, and exit code 2 for a bad value, naming the values it takes.
//! (`cargo test` builds this package's binary for this test, so the tests of the whole set run
//! the binary the test build made.)

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_plant-sim");

#[test]
fn version_options_and_bad_values() {
    let o = Command::new(BIN).arg("--version").output().unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("plant-sim "));
    let o = Command::new(BIN).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(
        help.contains("hybrid") && !help.contains("--port"),
        "{help}"
    );
    let thumb = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/thumb-sine.toml");
    for (flag, value, expected) in [
        ("--mode", "sometimes", "lockstep"),
        ("--wake", "never", "hybrid"),
        ("--linger", "soon", "--linger"),
    ] {
        let o = Command::new(BIN)
            .args(["--config", thumb, flag, value])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(value) && err.contains(expected), "{err}");
    }
}
