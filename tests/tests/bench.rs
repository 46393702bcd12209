//! `hand bench`: the commands run end to end and report what they promise (no assertion on the
//! figures themselves: they are measurements).

use hand_tests::scratch;

fn hand(args: &[&str]) -> std::process::Output {
    hand_tests::hand_output(args)
}

#[test]
fn bench_ipc_measures_every_transport_and_wake_up() {
    let dir = scratch("bench-ipc");
    let json = dir.join("ipc.json");
    let o = hand(&[
        "bench",
        "ipc",
        "--samples",
        "2000",
        "--warmup",
        "100",
        "--floor",
        "--rounds",
        "2",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("machine:") && out.contains("real-time:"),
        "{out}"
    );
    assert!(out.contains("unix-socket / iceoryx2 one-way"), "{out}");
    assert!(out.contains("iceoryx2-bare (the floor) one-way"), "{out}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_bench_meta(&v, "ipc");
    assert_eq!(v["settings"]["samples"], 2000);
    let cases = v["cases"].as_array().unwrap();
    // The floor in alternation with the project's transport, twice per wake-up, then the rest.
    assert_eq!(cases.len(), 12);
    let runs: Vec<String> = cases
        .iter()
        .map(|c| {
            format!(
                "{}/{}",
                c["transport"].as_str().unwrap(),
                c["wake"].as_str().unwrap()
            )
        })
        .collect();
    let round = [
        "iceoryx2/event",
        "iceoryx2-bare/event",
        "iceoryx2/spin",
        "iceoryx2-bare/spin",
    ];
    assert_eq!(&runs[..4], round, "{runs:?}");
    assert_eq!(&runs[4..8], round, "{runs:?}");
    assert!(
        out.contains("in alternation") && out.contains("(rounds "),
        "{out}"
    );
    for c in cases {
        assert_eq!(c["one_way"]["count"], 2000, "{c}");
        assert_eq!(c["round_trip"]["count"], 2000, "{c}");
        assert_eq!(
            c["payload_bytes"],
            std::mem::size_of::<shared::msg::CommandSample>()
        );
        for k in [
            "p50_us",
            "p90_us",
            "p99_us",
            "p99_9_us",
            "p99_99_us",
            "max_us",
        ] {
            assert!(c["round_trip"][k].as_f64().unwrap() > 0.0, "{k} in {c}");
        }
    }
    // Bad arguments are bad usage (exit 2), before anything is measured.
    for bad in [
        &["bench", "ipc", "--transports", "carrier-pigeon"][..],
        &["bench", "ipc", "--samples", "0"][..],
        &["bench", "ipc", "--priority", "200"][..],
        &["bench", "ipc", "--payload", "parcel"][..],
        &["bench", "ipc", "--wake", "sometimes"][..],
        &["bench", "loop", "--priority", "200", "--duration", "0.1"][..],
        &["bench", "loop", "--rate", "1e9", "--duration", "0.1"][..],
        &["bench", "loop", "--rounds", "0", "--duration", "0.1"][..],
        &["bench", "loop", "--rounds", "2", "--find-max-rate"][..],
    ] {
        let o = hand(bad);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{bad:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let runs = hand_tests::scratch("bench-bad-prefix");
    let out = runs.join("loop");
    let o = hand(&[
        "bench",
        "loop",
        "--prefix",
        "a/b",
        "--duration",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists(), "a refused bench left its directory");
}

/// `hand bench loop` at 1 kHz for 1 s into `runs`, with JSON, and more arguments.
fn bench_loop(
    runs: &std::path::Path,
    json: &std::path::Path,
    more: &[&str],
) -> std::process::Output {
    let mut args = vec![
        "bench",
        "loop",
        "--rate",
        "1000",
        "--duration",
        "1",
        "--out",
        runs.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ];
    args.extend_from_slice(more);
    hand(&args)
}

#[test]
fn bench_loop_reports_the_stage_table() {
    let dir = scratch("bench-loop");
    let json = dir.join("loop.json");
    let o = bench_loop(
        &dir.join("runs"),
        &json,
        &[
            "--prefix",
            &format!("bl-{}", std::process::id()),
            "--schedule",
            "measured,predicted",
            "--rounds",
            "2",
        ],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    // A run with deadline misses is still a successful benchmark.
    assert!(o.status.success(), "{err}");
    for stage in [
        "reference → controller",
        "controller step",
        "command → plant",
        "end to end",
        "deadline → plant",
        "reference-gen jitter",
    ] {
        assert!(out.contains(stage), "{stage} missing: {out}");
    }
    assert!(
        err.contains("real-time:"),
        "each process reports its real-time setup: {err}"
    );
    assert!(
        out.contains("steal [ms]"),
        "the table has the host's steal: {out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_bench_meta(&v, "loop");
    assert_eq!(v["settings"]["rate"], 1000.0);
    let trials = v["trials"].as_array().unwrap();
    let schedules: Vec<&str> = trials
        .iter()
        .map(|t| t["schedule"].as_str().unwrap())
        .collect();
    // Round 1 of each schedule, then round 2.
    assert_eq!(
        schedules,
        ["measured", "predicted", "measured", "predicted"]
    );
    let rounds: Vec<u64> = trials
        .iter()
        .map(|t| t["round"].as_u64().unwrap())
        .collect();
    assert_eq!(rounds, [1, 1, 2, 2]);
    for t in trials {
        assert_eq!(t["rate_hz"], 1000.0);
        // The host's steal over the run: counted on Linux, never negative.
        let steal = t["host_steal_ms"].as_f64();
        assert!(steal.is_some_and(|ms| ms >= 0.0), "{}", t["host_steal_ms"]);
        let latency = t["report"]["latency"].as_array().unwrap();
        assert!(latency.len() >= 7);
        // The controller's span less its step, period by period: never above the span.
        let p50 = |name: &str| {
            latency
                .iter()
                .find(|s| s["stage"] == name)
                .unwrap_or_else(|| panic!("{name} missing: {latency:?}"))["p50_us"]
                .as_f64()
                .unwrap()
        };
        let (besides, total) = (p50("controller, not the step"), p50("controller total"));
        assert!(besides > 0.0 && besides <= total, "{besides} {total}");
        // From the deadline, period by period: never less than from the reference's publish.
        let (deadline, e2e) = (p50("deadline → plant"), p50("end to end"));
        assert!(deadline >= e2e, "{deadline} {e2e}");
    }
    // The measured schedule computes nothing ahead; the predicted one answers most periods
    // from gains computed ahead (a state far from its prediction, after a stall, solves again).
    assert_eq!(trials[0]["report"]["ahead_used"], 0);
    let used = trials[1]["report"]["ahead_used"].as_u64().unwrap();
    let again = trials[1]["report"]["recomputed"].as_u64().unwrap();
    assert!(used > 0 && used + again <= 1001, "{}", trials[1]["report"]);
    // Trials are named by what differs from the defaults: `-measured`, not the predicted one;
    // with rounds, each round's run has its own directory.
    for run in ["1000hz-event", "1000hz-event-measured"] {
        for round in [1, 2] {
            let d = dir.join(format!("runs/{run}-round{round}"));
            assert!(d.join("summary.json").exists(), "{} missing", d.display());
        }
    }
    // Each setting over its two rounds: the median among the rounds' figures, the sums.
    let over = v["over_rounds"].as_array().unwrap();
    let names: Vec<&str> = over
        .iter()
        .map(|r| r["setting"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["1000hz-event-measured", "1000hz-event"]);
    for (i, r) in over.iter().enumerate() {
        assert_eq!(
            (r["rounds"].as_u64(), r["finger"].as_str()),
            (Some(2), Some("thumb"))
        );
        let of = |t: &serde_json::Value, q: &str| {
            let l = t["report"]["latency"].as_array().unwrap();
            let e2e = l.iter().find(|s| s["stage"] == "end to end").unwrap();
            e2e[q].as_f64().unwrap()
        };
        let (a, b) = (of(&trials[i], "p50_us"), of(&trials[i + 2], "p50_us"));
        let p50 = &r["p50_us"];
        assert_eq!(p50["median"].as_f64(), Some((a + b) / 2.0), "{r}");
        assert_eq!(
            (p50["min"].as_f64(), p50["max"].as_f64()),
            (Some(a.min(b)), Some(a.max(b)))
        );
        let misses = |t: &serde_json::Value| t["deadline_misses"].as_u64().unwrap();
        assert_eq!(
            r["deadline_misses"].as_u64(),
            Some(misses(&trials[i]) + misses(&trials[i + 2]))
        );
        let steal = |t: &serde_json::Value| t["host_steal_ms"].as_f64().unwrap();
        let sum = steal(&trials[i]) + steal(&trials[i + 2]);
        assert_eq!(r["host_steal_ms"].as_f64(), Some(sum), "{r}");
    }
    assert!(out.contains("over the rounds"), "{out}");
}

#[test]
fn bench_step_profiles_both_schedules_part_by_part() {
    let dir = scratch("bench-step");
    let json = dir.join("step.json");
    let o = hand(&[
        "bench",
        "step",
        "--periods",
        "200",
        "--repeat",
        "1",
        "--json",
        json.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("on the critical path") && out.contains("(ahead"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_bench_meta(&v, "step");
    let profiles = v["profiles"].as_array().unwrap();
    // The built-in thumb and index, each under both schedules.
    assert_eq!(profiles.len(), 4);
    let names = |p: &serde_json::Value| -> Vec<String> {
        p.as_array()
            .unwrap()
            .iter()
            .map(|t| t["part"].as_str().unwrap().to_string())
            .collect()
    };
    for p in profiles {
        match p["schedule"].as_str().unwrap() {
            "measured" => {
                assert_eq!(
                    names(&p["parts"]),
                    [
                        "check", "observer", "model", "riccati", "lyapunov", "horizon", "tracking",
                        "law"
                    ]
                );
                assert!(p.get("ahead").is_none());
            }
            _ => {
                assert_eq!(names(&p["parts"]), ["check", "observer", "law"]);
                assert_eq!(names(&p["ahead_parts"])[0], "predict");
                assert!(
                    p["ahead"]["median_us"].as_f64().unwrap()
                        > p["step"]["median_us"].as_f64().unwrap()
                );
            }
        }
    }
    let o = hand(&["bench", "step", "--periods", "0"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bench_scale_measures_joints_fingers_and_rates_with_figures() {
    let dir = scratch("bench-scale");
    let json = dir.join("scale.json");
    let out_dir = dir.join("runs");
    let o = hand(&[
        "bench",
        "scale",
        "--periods",
        "100",
        "--lockstep-duration",
        "0.2",
        "--rate-duration",
        "0.2",
        "--rates",
        "500",
        "--fingers",
        "2",
        "--priority",
        "0",
        "--prefix",
        &format!("bs-{}", std::process::id()),
        "--out",
        out_dir.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_bench_meta(&v, "scale");
    let joints: Vec<u64> = v["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["joints"].as_u64().unwrap())
        .collect();
    assert_eq!(joints, [1, 1, 2, 2, 3, 3, 4, 4]);
    let fingers: Vec<u64> = v["throughput"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["fingers"].as_u64().unwrap())
        .collect();
    assert_eq!(fingers, [1, 2]);
    assert!(v["throughput"][0]["times_real_time"].as_f64().unwrap() > 0.0);
    assert_eq!(v["rates"].as_array().unwrap().len(), 1);
    for f in [
        "step-vs-joints.png",
        "throughput-vs-fingers.png",
        "rates.png",
    ] {
        assert!(out_dir.join(f).metadata().unwrap().len() > 1000, "{f}");
    }
    let o = hand(&["bench", "scale", "--fingers", "6"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bench_loop_compares_wake_ups_on_the_emulated_board() {
    let dir = scratch("bench-loop-board");
    let json = dir.join("loop.json");
    let runs = dir.join("runs");
    let o = bench_loop(
        &runs,
        &json,
        &[
            "--wake",
            "event,hybrid",
            "--emulated-board",
            "--prefix",
            &format!("blb-{}", std::process::id()),
        ],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(out.contains("bridge serial write"), "{out}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["plant"], "servo-bridge (emulated board)");
    let trials = v["trials"].as_array().unwrap();
    let wakes: Vec<&str> = trials.iter().map(|t| t["wake"].as_str().unwrap()).collect();
    assert_eq!(wakes, ["event", "hybrid"]);
    for (t, w) in trials.iter().zip(wakes) {
        assert_eq!(t["plant"], "servo-bridge");
        let serial = t["report"]["latency"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["stage"] == "bridge serial write")
            .unwrap_or_else(|| panic!("no serial write stage: {t}"));
        // About 50 frames in a second of run.
        assert!(serial["count"].as_u64().unwrap() >= 20, "{serial}");
        let trial_dir = runs.join(format!("1000hz-{w}"));
        for f in ["servo.csv", "board.csv", "trajectory.csv"] {
            assert!(trial_dir.join(f).exists(), "{f} in {}", trial_dir.display());
        }
    }
    let o = hand(&["bench", "loop", "--wake", "sometimes"]);
    assert_eq!(o.status.code(), Some(2), "a bad --wake is bad usage");
}

/// A bench JSON says what it is: schema and versions, when it started, the options it ran with.
fn assert_bench_meta(v: &serde_json::Value, bench: &str) {
    assert_eq!(v["schema_version"], 2, "{v}");
    assert_eq!(v["settings"]["bench"], bench);
    assert_eq!(v["iceoryx2_version"], "0.10.0");
    assert!(v["hand_version"].as_str().is_some_and(|s| !s.is_empty()));
    let t = v["started_utc"].as_str().unwrap();
    assert!(t.len() == 20 && t.ends_with('Z'), "{t}");
    assert!(v["settings"].is_object());
}
