//! Nothing the project did not make is deleted or overwritten, through the real binaries.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::{bin, root, scratch};

#[test]
fn emulate_board_refuses_a_link_path_that_is_not_its_own_and_leaves_it() {
    let dir = scratch("link-decoy");
    let decoy = dir.join("decoy");
    std::fs::write(&decoy, "precious\n").unwrap();
    let other = dir.join("other-link");
    std::os::unix::fs::symlink(&decoy, &other).unwrap();
    for path in [decoy.as_path(), other.as_path(), dir.as_path()] {
        let o = Command::new(bin("hand"))
            .current_dir(root())
            .args(["emulate-board", "--log"])
            .arg(dir.join("log.csv"))
            .arg("--link")
            .arg(path)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", path.display());
        assert!(
            err.contains("--link") && err.contains("left as it is"),
            "{err}"
        );
    }
    assert_eq!(std::fs::read_to_string(&decoy).unwrap(), "precious\n");
    assert_eq!(std::fs::read_link(&other).unwrap(), decoy);
}

#[test]
fn emulate_board_takes_over_a_stale_link_of_its_own_and_removes_only_its_own() {
    let dir = scratch("link-stale");
    let link = dir.join("board.tty");
    // What a killed board leaves: a symlink to a pseudo-terminal that is gone.
    std::os::unix::fs::symlink("/dev/pts/999999", &link).unwrap();
    let mut board = Command::new(bin("hand"))
        .current_dir(root())
        .args(["emulate-board", "--log"])
        .arg(dir.join("log.csv"))
        .arg("--link")
        .arg(&link)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !std::fs::read_link(&link).is_ok_and(|t| t.as_os_str() != "/dev/pts/999999") {
        assert!(start.elapsed() < Duration::from_secs(20), "no fresh link");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: SIGTERM to the child this test started.
    unsafe { libc::kill(board.id() as i32, libc::SIGTERM) };
    assert!(board.wait().unwrap().success());
    assert!(
        std::fs::symlink_metadata(&link).is_err(),
        "its link is removed"
    );
    assert!(dir.join("log.csv").exists());
}
