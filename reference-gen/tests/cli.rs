//! The reference-gen binary's command line, its thin `main.rs` over `reference_gen::run`:
//! `--version`, only the options every process takes, and exit code 2 naming the file at fault.
//! (`cargo test` builds this package's binary for this test, so the tests of the whole set run
//! the binary the test build made.)

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_reference-gen");

#[test]
fn version_options_and_a_configuration_that_is_not_there() {
    let o = Command::new(BIN).arg("--version").output().unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("reference-gen "));
    let o = Command::new(BIN).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    for own in [
        "--config", "--prefix", "--mode", "--wake", "hybrid", "--linger",
    ] {
        assert!(help.contains(own), "{own}:\n{help}");
    }
    for other in ["--port", "--finger", "--resume"] {
        assert!(!help.contains(other), "{other}:\n{help}");
    }
    let o = Command::new(BIN)
        .args(["--config", "/nonexistent/reference.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/nonexistent/reference.toml"), "{err}");
    // No configuration at all is a usage error too.
    let o = Command::new(BIN).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}
