//! The controller binary's command line, its thin `main.rs` over `controller::run`: its own
//! `--finger`, and exit code 2 for a configuration at fault, naming the file, the key and the
//! line, or the finger the hand does not have. (`cargo test` builds this package's binary for
//! this test, so the tests of the whole set run the binary the test build made.)

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_controller");

#[test]
fn version_and_its_own_options() {
    let o = Command::new(BIN).arg("--version").output().unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("controller "));
    let o = Command::new(BIN).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(
        help.contains("--finger") && help.contains("hybrid"),
        "{help}"
    );
    assert!(!help.contains("--port"), "{help}");
}

#[test]
fn a_configuration_at_fault_exits_2_naming_what_to_fix() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("controller-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[finger]\npreset = \"thumb\"\n\n[plant]\nbogus = 1\n").unwrap();
    let o = Command::new(BIN)
        .arg("--config")
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("plant.bogus") && err.contains("line 5"),
        "{err}"
    );
    let grasp = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/hand-grasp.toml");
    let o = Command::new(BIN)
        .args(["--config", grasp, "--finger", "sixth"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no finger `sixth`") && err.contains("thumb, index, middle, ring, little"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
