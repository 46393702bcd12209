//! The hand-gateway binary's command line: every option checked before anything is opened
//! (exit code 2, naming the option and what it takes). (`cargo test` builds this package's
//! binary for this test, so the tests of the whole set run the binary the test build made.)

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_hand-gateway");

#[test]
fn bad_options_exit_2_before_anything_is_opened() {
    let o = Command::new(BIN).arg("--version").output().unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("hand-gateway "));
    for (args, expected) in [
        (&["--ros2", "--ros2-domain", "300"][..], "must be 0 to 232"),
        (&["--listen", "bogus"][..], "PROTOCOL/HOST:PORT"),
        (&["--prefix", "a b"][..], "--prefix"),
        (
            &["--zenoh", "/nonexistent/gw.json5"][..],
            "/nonexistent/gw.json5",
        ),
        (&["--config", "x.toml"][..], "--config"),
    ] {
        let o = Command::new(BIN).args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(expected), "{args:?}: {err}");
    }
}
