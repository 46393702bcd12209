//! The shipped TLS set-up works as documented: certificates made with the commands of
//! docs/gateway.md, the gateway on `configs/zenoh-gateway-tls.json5` and a recorder on
//! `configs/zenoh-viewer-tls.json5` (paths and addresses changed only), over loopback. A viewer
//! without a certificate is refused. Skipped, saying so, where `openssl` is missing.

use std::path::Path;
use std::process::Command;

use hand_tests::gw::{free_port, gateway, rows_by_seq, sim, stop};
use hand_tests::{bin, config_copy, root, scratch};

fn openssl(dir: &Path, args: &[&str]) {
    let o = Command::new("openssl")
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A CA and two certificates it signed (docs/gateway.md, "Security").
fn certificates(dir: &Path) {
    openssl(
        dir,
        &[
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-keyout",
            "ca-key.pem",
            "-out",
            "ca.pem",
            "-days",
            "30",
            "-subj",
            "/CN=hand-lab-ca",
        ],
    );
    std::fs::write(
        dir.join("san.ext"),
        "subjectAltName=DNS:localhost,IP:127.0.0.1\n",
    )
    .unwrap();
    for who in ["gateway", "viewer"] {
        let (key, csr, pem) = (
            format!("{who}-key.pem"),
            format!("{who}.csr"),
            format!("{who}.pem"),
        );
        openssl(
            dir,
            &[
                "req",
                "-newkey",
                "rsa:2048",
                "-nodes",
                "-keyout",
                &key,
                "-out",
                &csr,
                "-subj",
                &format!("/CN={who}"),
            ],
        );
        openssl(
            dir,
            &[
                "x509",
                "-req",
                "-in",
                &csr,
                "-CA",
                "ca.pem",
                "-CAkey",
                "ca-key.pem",
                "-CAcreateserial",
                "-out",
                &pem,
                "-days",
                "30",
                "-extfile",
                "san.ext",
            ],
        );
    }
}

/// A shipped configuration with the certificates of `dir` and the address changed.
fn shipped(name: &str, dir: &Path, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(root().join("configs").join(name))
        .unwrap()
        .replace("/etc/hand/zenoh/", &format!("{}/", dir.display()))
        .replace(from, to);
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn the_shipped_tls_configuration_carries_a_recording_and_refuses_a_stranger() {
    if Command::new("openssl").arg("version").output().is_err() {
        println!("skipped: no openssl to make the certificates");
        return;
    }
    let dir = scratch("gw-tls");
    certificates(&dir);
    let port = free_port();
    let gw_cfg = shipped(
        "zenoh-gateway-tls.json5",
        &dir,
        "tls/0.0.0.0:7447",
        &format!("tls/127.0.0.1:{port}"),
    );
    let viewer = shipped(
        "zenoh-viewer-tls.json5",
        &dir,
        "tls/controller-box.lab:7447",
        &format!("tls/localhost:{port}"),
    );
    let prefix = format!("gwt-{}", std::process::id());
    let (gw, lines) = gateway(&["--prefix", &prefix, "--zenoh", &gw_cfg]);
    // Without a certificate of the lab's CA, no connection.
    let stranger = Command::new(bin("hand"))
        .args([
            "record",
            "--prefix",
            &prefix,
            "--wait",
            "3",
            "--zenoh",
            &format!("tls/localhost:{port}"),
        ])
        .output()
        .unwrap();
    assert_eq!(
        stranger.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&stranger.stderr)
    );
    let remote = dir.join("remote");
    // 30 s: in lockstep well under a second of wall time, long against the gateway's attaching
    // (it lists the set's services every 50 ms and subscribes to each in turn) and the TLS
    // handshake; 3 s ran in less time than those once the controller's step got faster.
    let cfg = config_copy(&dir, "thumb-sine-preview", 30.0);
    let recorder = {
        // Started before the set, waited for after it.
        let child = Command::new(bin("hand"))
            .args([
                "record", "--prefix", &prefix, "--wait", "60", "--zenoh", &viewer, "--out",
            ])
            .arg(&remote)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(800));
        sim(&cfg, &prefix, "lockstep", &dir.join("local"));
        child.wait_with_output().unwrap()
    };
    let (_, log) = stop(gw, &lines);
    assert!(
        recorder.status.success(),
        "recording over TLS: {}{} (gateway: {log})",
        String::from_utf8_lossy(&recorder.stdout),
        String::from_utf8_lossy(&recorder.stderr)
    );
    let states = rows_by_seq(&remote.join("state.csv"));
    assert!(states.len() >= 150, "{} states over TLS", states.len());
}
