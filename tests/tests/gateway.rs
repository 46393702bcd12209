//! `hand gateway` on loopback, through the real binaries: a remote recording over Zenoh holds
//! the local recording's samples, decimated; a Python subscriber through the official
//! `eclipse-zenoh` package decodes the documented layout; a `ros2-client` subscriber receives
//! the JointState messages; a killed gateway changes nothing for a lockstep set. Each test's
//! gateway listens on a port of its own.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hand_tests::gw::{free_port, gateway, listen_on, rows_by_seq, sim, stop};
use hand_tests::{bin, config_copy, has_python, python, root, scratch};

#[test]
fn a_remote_recording_holds_the_local_samples_decimated() {
    let dir = scratch("gw-record");
    let port = free_port();
    let prefix = format!("gwr-{}", std::process::id());
    // 30 s: in lockstep about a second of wall time, long against the gateway's attaching (it
    // lists the set's services every 50 ms and subscribes to each in turn).
    let cfg = config_copy(&dir, "thumb-sine-preview", 30.0);
    let listen = listen_on(port);
    let (gw, gw_lines) = gateway(&["--prefix", &prefix, "--listen", &listen]);
    let remote_dir = dir.join("remote");
    let recorder = Command::new(bin("hand"))
        .args(["record", "--prefix", &prefix, "--wait", "60", "--zenoh"])
        .arg(format!("tcp/127.0.0.1:{port}"))
        .arg("--out")
        .arg(&remote_dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let local = dir.join("local");
    sim(&cfg, &prefix, "lockstep", &local);
    let rec = recorder.wait_with_output().unwrap();
    let (gw_ok, gw_log) = stop(gw, &gw_lines);
    let rec_out =
        String::from_utf8_lossy(&rec.stdout).to_string() + &String::from_utf8_lossy(&rec.stderr);
    assert!(rec.status.success(), "hand record --zenoh: {rec_out}");
    assert!(gw_ok, "gateway: {gw_log}");
    // Every stream: each remote row is the local row of the same sequence number, column by
    // column (but `recorded_ns`, which says when each recorder took it), at 100 Hz of a 1 kHz
    // set: every tenth period.
    for stream in ["reference", "state", "command"] {
        let local_rows = rows_by_seq(&local.join(format!("{stream}.csv")));
        let remote_rows = rows_by_seq(&remote_dir.join(format!("{stream}.csv")));
        let expected = local_rows.len() / 10;
        assert!(
            remote_rows.len() * 10 >= expected * 8 && remote_rows.len() <= expected + 1,
            "{stream}: {} remote rows of {} local ({rec_out})",
            remote_rows.len(),
            local_rows.len()
        );
        for (seq, row) in &remote_rows {
            let l = &local_rows[seq];
            for (col, v) in row {
                if col != "recorded_ns" {
                    assert_eq!(&l[col], v, "{stream} seq {seq} column {col}");
                }
            }
            let k: u64 = row["k"].parse().unwrap();
            assert_eq!(k % 10, 0, "{stream}: period {k} is off the 100 Hz grid");
        }
    }
    let summary = hand_tests::summary(&remote_dir);
    assert_eq!(summary["remote"]["decimation_hz"], 100, "{summary}");
    assert_eq!(summary["remote"]["undecodable"], 0);
    // A gateway that attaches while the set runs subscribes to the streams milliseconds
    // apart (in lockstep, a hundred periods and more) and keeps periods from the first one
    // every stream delivered on: every kept period is whole (docs/gateway.md).
    let (missing, periods) = (
        summary["missing_periods"].as_u64().unwrap(),
        summary["periods"].as_u64().unwrap(),
    );
    assert!(
        missing == 0,
        "{missing} of {periods} periods missing: {summary}"
    );
    assert!(gw_log.contains("0 dropped"), "{gw_log}");
}

#[test]
fn a_killed_gateway_changes_nothing_for_a_lockstep_set() {
    let dir = scratch("gw-killed");
    let prefix = format!("gwk-{}", std::process::id());
    let cfg = config_copy(&dir, "thumb-sine-preview", 30.0);
    let listen = listen_on(free_port());
    let alone = dir.join("alone");
    sim(&cfg, &format!("{prefix}-alone"), "lockstep", &alone);
    let (mut gw, lines) = gateway(&["--prefix", &prefix, "--listen", &listen]);
    let mut run = Command::new(bin("hand"))
        .current_dir(root())
        .args([
            "sim", "--mode", "lockstep", "--prefix", &prefix, "--config", &cfg, "--out",
        ])
        .arg(dir.join("with"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Killed once it has subscribed, while the set runs.
    let start = Instant::now();
    while !lines.try_iter().any(|l| l.contains("subscribed to")) {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the gateway never subscribed"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    gw.0.kill().unwrap();
    gw.0.wait().unwrap();
    let status = run.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut run.stderr.take().unwrap(), &mut err).unwrap();
    assert!(
        status.success(),
        "the set did not finish without its gateway: {err}"
    );
    let a = std::fs::read_to_string(alone.join("trajectory.csv")).unwrap();
    let b = std::fs::read_to_string(dir.join("with/trajectory.csv")).unwrap();
    assert_eq!(a.lines().count(), 30_002);
    assert!(
        a == b,
        "the trajectory differs with a gateway killed during the run"
    );
    let s = hand_tests::summary(&dir.join("with"));
    for st in s["streams"].as_array().unwrap() {
        assert_eq!(st["lost"], 0, "{st}");
        assert_eq!(st["lost_by_consumer"], 0, "{st}");
    }
}

#[test]
fn a_python_zenoh_subscriber_decodes_the_documented_layout() {
    if let Err(why) = has_python("zenoh") {
        println!("skipped: {why} (pip install eclipse-zenoh)");
        return;
    }
    let dir = scratch("gw-python");
    let port = free_port();
    let prefix = format!("gwp-{}", std::process::id());
    let cfg = config_copy(&dir, "thumb-sine-preview", 2.0);
    let listen = listen_on(port);
    let (gw, gw_lines) = gateway(&["--prefix", &prefix, "--listen", &listen]);
    let (py, _err) = subscribed(
        Command::new(python())
            .current_dir(root().join("python"))
            .args([
                "subscribe_zenoh.py",
                &format!("tcp/127.0.0.1:{port}"),
                &prefix,
                "thumb",
                "50",
            ]),
    );
    let local = dir.join("local");
    sim(&cfg, &prefix, "lockstep", &local);
    let out = py.wait_with_output().unwrap();
    let _ = stop(gw, &gw_lines);
    assert!(out.status.success(), "python exit {:?}", out.status);
    let states = rows_by_seq(&local.join("state.csv"));
    let decoded: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(decoded.len(), 50);
    for d in &decoded {
        let l = &states[&d["seq"].to_string()];
        for (col, v) in d.as_object().unwrap() {
            if ["recorded_ns", "rate_hz", "sent_before", "commands_rejected"]
                .contains(&col.as_str())
            {
                continue;
            }
            let text = v.as_str().map(str::to_string).unwrap_or(v.to_string());
            let same = text == l[col] || text.parse::<f64>().ok() == l[col].parse::<f64>().ok();
            assert!(
                same,
                "seq {}: {col} decoded {text}, recorded {}",
                d["seq"], l[col]
            );
        }
        assert_eq!(d["rate_hz"], 100);
    }
}

/// A gateway of `prefix` on a free loopback port for Zenoh and on ROS 2 `domain`, with `env`.
fn ros2_gateway(
    prefix: &str,
    domain: u16,
    env: &[(&str, &str)],
) -> (hand_tests::gw::Running, std::sync::mpsc::Receiver<String>) {
    let listen = listen_on(free_port());
    let domain = domain.to_string();
    let args = [
        "--prefix",
        prefix,
        "--listen",
        &listen,
        "--ros2",
        "--ros2-domain",
        &domain,
    ];
    hand_tests::gw::gateway_with(&args, env)
}

/// A Python subscriber started, once it says it subscribed; its standard error after that line.
fn subscribed(cmd: &mut Command) -> (std::process::Child, BufReader<std::process::ChildStderr>) {
    let mut py = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(py.stderr.take().unwrap());
    let mut first = String::new();
    err.read_line(&mut first).unwrap();
    assert!(first.contains("subscribed"), "python: {first}");
    (py, err)
}

/// `std_msgs/Header`, `sensor_msgs/JointState` and `diagnostic_msgs` as a ROS 2 subscriber
/// defines them (here, not taken from hand).
mod ros {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Clone, Serialize, Deserialize)]
    pub struct Header {
        pub stamp: ros2_client::builtin_interfaces::Time,
        pub frame_id: String,
    }

    #[derive(Debug, Clone, Serialize, Deserialize)]
    pub struct KeyValue {
        pub key: String,
        pub value: String,
    }

    #[derive(Debug, Clone, Serialize, Deserialize)]
    pub struct DiagnosticStatus {
        pub level: u8,
        pub name: String,
        pub message: String,
        pub hardware_id: String,
        pub values: Vec<KeyValue>,
    }

    #[derive(Debug, Clone, Serialize, Deserialize)]
    pub struct DiagnosticArray {
        pub header: Header,
        pub status: Vec<DiagnosticStatus>,
    }

    #[derive(Debug, Clone, Serialize, Deserialize)]
    pub struct JointState {
        pub header: Header,
        pub name: Vec<String>,
        pub position: Vec<f64>,
        pub velocity: Vec<f64>,
        pub effort: Vec<f64>,
    }
}

/// Unset, the range is LOCALHOST: the gateway's DDS on loopback only, read by a subscriber on
/// loopback only too (so nothing it receives can have come another way).
#[test]
fn a_ros2_subscriber_on_this_host_receives_the_joint_states_and_diagnostics() {
    ros2_subscriber_receives(None, Sub::Loopback);
}

/// SUBNET, asked for: DDS on every interface, read by a subscriber on every interface.
#[test]
fn a_ros2_subscriber_on_the_network_receives_the_joint_states_and_diagnostics() {
    ros2_subscriber_receives(Some("SUBNET"), Sub::Network);
}

/// The gateway on LOCALHOST (its sockets bound to `lo`) and a ROS 2 node of the same host on
/// the network (SUBNET: it advertises the host's interface addresses): as in ROS 2 Jazzy, the
/// two find each other.
#[test]
fn a_ros2_subscriber_of_this_host_on_the_network_receives_from_a_localhost_gateway() {
    ros2_subscriber_receives(None, Sub::Network);
}

/// LOCALHOST with a static peer on another host (a network namespace joined by a virtual
/// Ethernet pair without multicast) running Eclipse Cyclone DDS with multicast off and no peer
/// of its own: the gateway's multicast stays on this host, so the peer receives only because
/// the gateway sent its announcements to it; every message is a recorded state.
#[test]
fn a_cyclone_dds_static_peer_on_another_host_receives_from_a_localhost_gateway() {
    if let Err(why) = has_python("cyclonedds") {
        println!("skipped: {why} (pip install cyclonedds)");
        return;
    }
    let other = hand_tests::gw::NetNs::new();
    let dir = scratch("gw-ros2-peer");
    let prefix = format!("gwpeer{}", std::process::id());
    let domain = (40 + std::process::id() % 150) as u16 + 7;
    let cfg = config_copy(&dir, "thumb-sine-preview", 4.0);
    let cyclone = dir.join("cyclone.xml");
    std::fs::write(
        &cyclone,
        format!(
            "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface address=\"{}\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex></Discovery></Domain></CycloneDDS>",
            other.peer
        ),
    )
    .unwrap();
    let peer = other.peer.to_string();
    let (gw, gw_lines) = ros2_gateway(&prefix, domain, &[("ROS_STATIC_PEERS", &peer)]);
    check_sockets(gw.0.id(), Confined::HostMulticast(domain));
    let (mut py, err) = subscribed(
        Command::new("ip")
            .args(["netns", "exec", &other.name])
            .arg(python())
            .arg(root().join("python/subscribe_ros2.py"))
            .args([&domain.to_string(), &prefix, "thumb", "actual", "401", "20"])
            .env("CYCLONEDDS_URI", format!("file://{}", cyclone.display())),
    );
    // Read as it prints (a full pipe would stop its reading of the topic).
    let stdout = py.stdout.take().unwrap();
    let printed = std::thread::spawn(move || std::io::read_to_string(stdout).unwrap());
    let errors = std::thread::spawn(move || std::io::read_to_string(err).unwrap());
    // Discovery by the announcements sent to the peer (again every second; the writers of the
    // finger's topics are made as the set starts): a head start, not a bound.
    std::thread::sleep(Duration::from_secs(2));
    let local = dir.join("local");
    hand_tests::gw::sim(&cfg, &prefix, "realtime", &local);
    let status = py.wait().unwrap();
    let (printed, errors) = (printed.join().unwrap(), errors.join().unwrap());
    assert!(status.success(), "python: {status} {errors}");
    let (gw_ok, gw_log) = stop(gw, &gw_lines);
    assert!(gw_ok, "the gateway did not exit 130 on SIGINT: {gw_log}");
    let says = format!("and static peers {peer}, QoS");
    assert!(gw_log.contains(&says), "{says:?} not in {gw_log}");
    assert!(gw_log.contains("sent on to 1 static peer(s)"), "{gw_log}");
    let states = rows_by_seq(&local.join("state.csv"));
    let recorded: std::collections::HashMap<&str, &std::collections::HashMap<String, String>> =
        states.values().map(|r| (r["k"].as_str(), r)).collect();
    let got: Vec<serde_json::Value> = printed
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // From the peer's discovery of the gateway on, the kept periods in order, to the end of the
    // set (k = 4000). (Each one kept is not asserted: on this 2-core machine under the other
    // tests' load the set itself misses periods, and with them a window of the decimation.)
    let ks: Vec<u64> = got.iter().map(|m| m["k"].as_u64().unwrap()).collect();
    assert!(
        ks.len() >= 50,
        "{} messages on the peer ({gw_log})",
        ks.len()
    );
    assert!(
        ks.windows(2).all(|w| w[0] < w[1]) && ks.last() >= Some(&3990),
        "the periods on the peer: {ks:?} ({gw_log})"
    );
    for m in &got {
        let r = recorded[m["k"].to_string().as_str()];
        let values = [
            &m["position"][0],
            &m["position"][1],
            &m["velocity"][0],
            &m["velocity"][1],
        ];
        for (col, v) in ["q1", "q2", "qd1", "qd2"].iter().zip(values) {
            assert_eq!(
                v.as_f64(),
                r[*col].parse::<f64>().ok(),
                "k {}: {col}",
                m["k"]
            );
        }
    }
}

/// How the gateway's DDS sockets are to be found.
#[derive(Clone, Copy, PartialEq)]
enum Confined {
    /// LOCALHOST: all bound to `lo`.
    Loopback,
    /// LOCALHOST with static peers: the domain's multicast receivers bound to `lo`, no other.
    HostMulticast(u16),
    /// SUBNET: none bound to `lo`.
    Nothing,
}

/// The gateway's sockets, as `ss` shows them. On LOCALHOST every one is bound to the device
/// `lo` (`0.0.0.0%lo:<port>`: it receives only what arrives over loopback) and none to an
/// interface's address; with static peers only its multicast receivers are; on SUBNET none is
/// bound to `lo`, and the multicast sender is on each interface's address (where the host has
/// a multicast interface).
fn check_sockets(pid: u32, confined: Confined) {
    let bound = hand_tests::gw::udp_bound(pid);
    let on_interface: Vec<_> = bound
        .iter()
        .filter(|a| !a.ip().is_loopback() && !a.ip().is_unspecified())
        .collect();
    assert!(bound.len() >= 4, "{bound:?}");
    let shown = hand_tests::gw::udp_with_devices(pid);
    assert_eq!(shown.len(), bound.len(), "{shown:?} against {bound:?}");
    let on_lo = shown.iter().filter(|a| a.contains("%lo:")).count();
    match confined {
        Confined::Loopback => {
            assert!(on_interface.is_empty(), "{bound:?}");
            assert_eq!(on_lo, shown.len(), "every socket bound to lo: {shown:?}");
        }
        Confined::HostMulticast(domain) => {
            let multicast = [7400 + 250 * domain, 7401 + 250 * domain].map(|p| format!("%lo:{p}"));
            let receivers = shown
                .iter()
                .filter(|a| multicast.iter().any(|m| a.ends_with(m.as_str())));
            assert_eq!(
                receivers.count(),
                2,
                "the multicast receivers on lo: {shown:?}"
            );
            assert_eq!(on_lo, 2, "only they: {shown:?}");
        }
        Confined::Nothing => {
            assert_eq!(on_lo, 0, "{shown:?}");
            if hand_tests::gw::has_multicast_interface() {
                assert!(!on_interface.is_empty(), "{bound:?}")
            }
        }
    }
}

/// Where the test's subscriber looks for participants.
#[derive(Clone, Copy, PartialEq)]
enum Sub {
    Loopback,
    Network,
}

fn ros2_subscriber_receives(range: Option<&str>, sub: Sub) {
    use ros2_client::dds::rustdds::DomainParticipantBuilder;
    use ros2_client::{Context, MessageTypeName, Name, NodeName, NodeOptions};
    let tag = format!(
        "{}{}",
        range.unwrap_or("lo").to_ascii_lowercase(),
        if sub == Sub::Network { "n" } else { "" }
    );
    let dir = scratch(&format!("gw-ros2-{tag}"));
    let prefix = format!("gwros{}{tag}", std::process::id());
    let domain = (40 + std::process::id() % 150) as u16
        + u16::from(range.is_some())
        + 2 * u16::from(sub == Sub::Network);
    let cfg = config_copy(&dir, "thumb-sine-preview", 4.0);
    let env: Vec<(&str, &str)> = range
        .map(|r| ("ROS_AUTOMATIC_DISCOVERY_RANGE", r))
        .into_iter()
        .collect();
    let (gw, gw_lines) = ros2_gateway(&prefix, domain, &env);
    let confined = match range {
        None => Confined::Loopback,
        Some(_) => Confined::Nothing,
    };
    check_sockets(gw.0.id(), confined);
    let participant = match sub {
        Sub::Loopback => DomainParticipantBuilder::new(domain)
            .with_only_networks([std::net::Ipv4Addr::LOCALHOST])
            .build(),
        Sub::Network => DomainParticipantBuilder::new(domain).build(),
    };
    let ctx = Context::from_domain_participant(participant.unwrap()).unwrap();
    let mut node = ctx
        .new_node(
            NodeName::new("/test", "listener").unwrap(),
            NodeOptions::new(),
        )
        .unwrap();
    let qos = ros2_client::QosProfile::publisher_default();
    let ns = format!("/hand/{prefix}/thumb/joint_states");
    let mut subscribe = |which: &str| {
        let topic = node
            .create_topic(
                &Name::new(&ns, which).unwrap(),
                MessageTypeName::new("sensor_msgs", "JointState"),
                &qos,
            )
            .unwrap();
        node.create_subscription::<ros::JointState>(&topic, None)
            .unwrap()
    };
    let (desired, actual) = (subscribe("desired"), subscribe("actual"));
    let diagnostics = {
        let topic = node
            .create_topic(
                &Name::new("/", "diagnostics").unwrap(),
                MessageTypeName::new("diagnostic_msgs", "DiagnosticArray"),
                &qos,
            )
            .unwrap();
        node.create_subscription::<ros::DiagnosticArray>(&topic, None)
            .unwrap()
    };
    let mut got_diagnostics = Vec::new();
    let local = dir.join("local");
    let run = Command::new(bin("hand"))
        .current_dir(root())
        .args([
            "sim", "--mode", "realtime", "--prefix", &prefix, "--config", &cfg, "--out",
        ])
        .arg(&local)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let (mut got_desired, mut got_actual) = (Vec::new(), Vec::new());
    let start = Instant::now();
    let mut run = run;
    while start.elapsed() < Duration::from_secs(30) {
        while let Ok(Some((m, _))) = desired.take() {
            got_desired.push(m);
        }
        while let Ok(Some((m, _))) = actual.take() {
            got_actual.push(m);
        }
        while let Ok(Some((m, _))) = diagnostics.take() {
            got_diagnostics.push(m);
        }
        if run.try_wait().unwrap().is_some() && !got_actual.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(run.wait().unwrap().success());
    let (gw_ok, gw_log) = stop(gw, &gw_lines);
    assert!(gw_ok, "the gateway did not exit 130 on SIGINT: {gw_log}");
    // Quiet at the default level: the DDS and Zenoh libraries' own lines stay below warnings.
    let stderr: Vec<&str> = gw_log
        .lines()
        .filter(|l| l.starts_with(hand_tests::gw::STDERR))
        .collect();
    assert!(
        stderr.len() <= 3,
        "{} lines on the gateway's standard error: {stderr:#?}",
        stderr.len()
    );
    assert!(
        got_actual.len() >= 50 && got_desired.len() >= 50,
        "{} actual and {} desired JointState messages ({gw_log})",
        got_actual.len(),
        got_desired.len()
    );
    // Once a second, the finger's latency stages on /diagnostics.
    let status: Vec<&ros::DiagnosticStatus> = got_diagnostics
        .iter()
        .flat_map(|a| a.status.iter())
        .filter(|s| s.name == format!("hand/{prefix}/thumb"))
        .collect();
    assert!(!status.is_empty(), "no diagnostics of the thumb ({gw_log})");
    let e2e = status
        .iter()
        .flat_map(|s| s.values.iter())
        .find(|kv| kv.key == "end to end (µs)")
        .map(|kv| kv.value.parse::<f64>().unwrap());
    assert!(e2e.is_some_and(|us| us > 0.0), "{status:?}");
    // The values are the recorded ones: every actual message is a row of state.csv (q, q̇),
    // every desired one a row of reference.csv (z, ż).
    let key = |p: &[f64]| {
        p.iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let table = |file: &str, cols: [&str; 5]| -> std::collections::HashSet<String> {
        rows_by_seq(&local.join(file))
            .values()
            .map(|r| cols.map(|c| r[c].clone()).join(","))
            .collect()
    };
    // Keyed by the period (`frame_id` is `k=<k>`), with the values.
    let states = table("state.csv", ["k", "q1", "q2", "qd1", "qd2"]);
    let refs = table("reference.csv", ["k", "z1", "z2", "zd1", "zd2"]);
    let k_of = |m: &ros::JointState| -> String {
        let k = m.header.frame_id.strip_prefix("k=");
        k.unwrap_or_else(|| panic!("frame_id {:?} is not k=<period>", m.header.frame_id))
            .to_string()
    };
    // The stamp: the publication on the wall clock, within the run's wall-clock span.
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i64;
    let span = (now - 60_000_000_000)..=now;
    for m in &got_actual {
        assert_eq!(m.name, ["thumb_j1", "thumb_j2"]);
        assert_eq!(m.effort.len(), 2);
        assert!(span.contains(&m.header.stamp.to_nanos()), "{:?}", m.header);
        let row = format!(
            "{},{}",
            k_of(m),
            key(&[&m.position[..], &m.velocity[..]].concat())
        );
        assert!(states.contains(&row), "actual {row} is no recorded state");
    }
    for m in &got_desired {
        assert_eq!(m.name, ["thumb_j1", "thumb_j2"]);
        let row = format!(
            "{},{}",
            k_of(m),
            key(&[&m.position[..], &m.velocity[..]].concat())
        );
        assert!(
            refs.contains(&row),
            "desired {row} is no recorded reference"
        );
    }
}

/// What the gateway's DDS stack cannot do is refused before anything opens (exit 2), saying
/// what to set: discovery OFF, a static peer that is no address or host name, IPv6, a bad
/// domain or QoS. (Unset, LOCALHOST, SUBNET and static peers run: above.)
#[test]
fn ros2_refuses_what_its_dds_stack_cannot_do() {
    let run = |env: &[(&str, &str)], extra: &[&str]| {
        let mut c = Command::new(bin("hand-gateway"));
        c.args(["--prefix", "gw-refused", "--ros2"])
            .args(extra)
            .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
            .env_remove("ROS_STATIC_PEERS")
            .env_remove("ROS_DOMAIN_ID");
        let o = c.envs(env.iter().copied()).output().unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (code, err) = run(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")], &[]);
    assert!(
        code == Some(2) && err.contains("ROS_AUTOMATIC_DISCOVERY_RANGE=OFF"),
        "{err}"
    );
    for (peers, says) in [
        ("10.1.2.3;not a host", "`not a host` is neither"),
        ("fe80::1", "IPv6"),
    ] {
        let (code, err) = run(&[("ROS_STATIC_PEERS", peers)], &[]);
        assert!(
            code == Some(2)
                && err.contains(&format!("ROS_STATIC_PEERS={peers}"))
                && err.contains(says),
            "{err}"
        );
    }
    let (code, err) = run(&[("ROS_DOMAIN_ID", "999")], &[]);
    assert!(code == Some(2) && err.contains("ROS_DOMAIN_ID"), "{err}");
    let (code, err) = run(&[], &["--ros2-qos", "fast"]);
    assert_eq!(code, Some(2), "{err}");
}

/// Two gateways on one box, for two prefixes, each on a `--listen` of its own, run side by
/// side; a third on an address in use fails at start (exit 1) naming it and `--listen`.
#[test]
fn two_gateways_run_side_by_side_and_a_taken_port_is_named() {
    let (a, b) = (free_port(), free_port());
    let pid = std::process::id();
    let (pa, pb) = (format!("gwa-{pid}"), format!("gwb-{pid}"));
    let (ga, la) = gateway(&["--prefix", &pa, "--listen", &listen_on(a)]);
    let (gb, lb) = gateway(&["--prefix", &pb, "--listen", &listen_on(b)]);
    let o = Command::new(bin("hand-gateway"))
        .args(["--prefix", "gwc", "--listen", &listen_on(a)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("127.0.0.1:{a}")) && err.contains("--listen"),
        "{err}"
    );
    let (ok_a, log_a) = stop(ga, &la);
    let (ok_b, log_b) = stop(gb, &lb);
    assert!(ok_a && ok_b, "{log_a}\n{log_b}");
}
