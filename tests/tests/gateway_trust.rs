//! Remote views take only what the gateway publishes: a second Zenoh session that puts forged
//! samples and declares liveliness tokens through the gateway reaches no viewer, and with no
//! gateway running a replayed run is refused, never recorded.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::gw::{free_port, gateway, listen_on, rows_by_seq, sim, stop};
use hand_tests::{bin, config_copy, scratch};
use zenoh::Wait;

fn session(mode: &str, endpoints: &str, port: u16) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", &format!("\"{mode}\"")).unwrap();
    c.insert_json5(endpoints, &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    zenoh::open(c).wait().unwrap()
}

/// A forged copy of a real message: a later `sent_before` and the last column overwritten.
fn forge(real: &[u8], sent_before: u64, last: f64) -> Vec<u8> {
    let mut b = real.to_vec();
    b[16..24].copy_from_slice(&sent_before.to_le_bytes());
    let n = b.len();
    b[n - 8..].copy_from_slice(&last.to_le_bytes());
    b
}

fn record(port: u16, prefix: &str, out: &std::path::Path, wait: &str) -> std::process::Child {
    Command::new(bin("hand"))
        .args(["record", "--prefix", prefix, "--wait", wait, "--zenoh"])
        .arg(format!("tcp/127.0.0.1:{port}"))
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(format!("{}.stderr", out.display())).unwrap())
        .spawn()
        .unwrap()
}

#[test]
fn forged_samples_and_tokens_never_reach_a_viewer() {
    let dir = scratch("gw-forge");
    let port = free_port();
    let prefix = format!("gwf-{}", std::process::id());
    let cfg = config_copy(&dir, "thumb-sine-preview", 3.0);
    let (gw, gw_lines) = gateway(&["--prefix", &prefix, "--listen", &listen_on(port)]);
    let remote = dir.join("remote");
    let recorder = record(port, &prefix, &remote, "60");
    // The forger: two clients of the same gateway, one that copies every state it sees, one
    // that puts them forged (a session's own puts reach its own subscribers).
    let spy = session("client", "connect/endpoints", port);
    let forger = session("client", "connect/endpoints", port);
    // Tokens the access-control list refuses: their declarations may never complete, so they
    // are made on a thread of their own, held until the test ends.
    let (hold, held) = std::sync::mpsc::channel::<()>();
    {
        let (forger, prefix) = (forger.clone(), prefix.clone());
        std::thread::spawn(move || {
            let _tokens: Vec<_> = [
                format!("hand/{prefix}/fake/alive/controller"),
                format!("hand/{prefix}/gateway"),
            ]
            .into_iter()
            .filter_map(|k| forger.liveliness().declare_token(k).wait().ok())
            .collect();
            let _ = held.recv();
        });
    }
    let key = format!("hand/{prefix}/thumb/state");
    let states = spy.declare_subscriber(&key).wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let set = {
        let (cfg, prefix, out) = (cfg.clone(), prefix.clone(), dir.join("local"));
        std::thread::spawn(move || sim(&cfg, &prefix, "lockstep", &out))
    };
    let (mut real, mut forged) = (Vec::new(), 0u64);
    let start = Instant::now();
    while !set.is_finished() && start.elapsed() < Duration::from_secs(60) {
        let Ok(Some(s)) = states.try_recv() else {
            std::thread::sleep(Duration::from_millis(2));
            continue;
        };
        {
            let bytes = s.payload().to_bytes().to_vec();
            let sent = u64::from_le_bytes(bytes[16..24].try_into().unwrap());
            for (i, v) in [1e3, f64::NAN].into_iter().enumerate() {
                let b = forge(&bytes, sent + 1 + i as u64, v);
                forger.put(&key, b).wait().unwrap();
                forged += 1;
            }
            real.push(bytes);
        }
    }
    set.join().unwrap();
    // A second viewer sees the gateway's tokens only.
    let viewer = session("client", "connect/endpoints", port);
    let alive = viewer
        .liveliness()
        .declare_subscriber(format!("hand/{prefix}/**"))
        .history(true)
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut tokens = Vec::new();
    while let Ok(Some(s)) = alive.try_recv() {
        tokens.push(s.key_expr().to_string());
    }
    let rec = recorder.wait_with_output().unwrap();
    let (_, gw_log) = stop(gw, &gw_lines);
    let rec_out = std::fs::read_to_string(dir.join("remote.stderr")).unwrap_or_default();
    assert!(rec.status.success(), "{rec_out}\n{gw_log}");
    assert!(
        forged > 50 && real.len() > 25,
        "{forged} forged of {}",
        real.len()
    );
    assert!(
        !tokens.iter().any(|t| t.contains("/fake/")),
        "a forged token reached a viewer: {tokens:?}"
    );
    // Every recorded state is the set's own, column by column.
    let local = rows_by_seq(&dir.join("local/state.csv"));
    let remote_rows = rows_by_seq(&remote.join("state.csv"));
    assert!(
        remote_rows.len() * 10 >= real.len() * 8,
        "{}",
        remote_rows.len()
    );
    for (seq, row) in &remote_rows {
        for (col, v) in row {
            if col != "recorded_ns" {
                assert_eq!(&local[seq][col], v, "state seq {seq} column {col}");
            }
        }
    }
    drop(hold);
    replayed_without_a_gateway_is_refused(&dir, &prefix, &real);
}

/// The states of a finished run put again by a session that listens where a gateway would:
/// no gateway token, so `hand record --zenoh` records nothing and says why.
fn replayed_without_a_gateway_is_refused(dir: &std::path::Path, prefix: &str, real: &[Vec<u8>]) {
    let port = free_port();
    let replayer = session("peer", "listen/endpoints", port);
    let out = dir.join("replayed");
    let recorder = record(port, prefix, &out, "3");
    let key = format!("hand/{prefix}/thumb/state");
    let start = Instant::now();
    let mut sent = 0u64;
    while start.elapsed() < Duration::from_secs(5) {
        for b in real {
            let mut b = b.clone();
            b[16..24].copy_from_slice(&sent.to_le_bytes());
            sent += 1;
            replayer.put(&key, b).wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let rec = recorder.wait_with_output().unwrap();
    let err = std::fs::read_to_string(dir.join("replayed.stderr")).unwrap_or_default();
    assert_eq!(rec.status.code(), Some(1), "{err}");
    assert!(
        err.contains("refused as untrusted") && err.contains("no gateway"),
        "{err}"
    );
    assert!(!out.exists(), "a refused recording left {}", out.display());
}
