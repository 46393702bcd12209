//! `realtime.layout` through the real binaries: at SCHED_FIFO the split layout pins
//! reference-gen and the controller to the last CPU the set may use and plant-sim to the one
//! before, and says so; `free` pins nothing.

use hand_tests::{hand_output, scratch};

/// A realtime `hand sim` of `cfg` (event wake-up, its own prefix, output in `dir/name`): whether
/// it succeeded, and what it printed (standard output, then standard error).
fn realtime_sim(dir: &std::path::Path, name: &str, cfg: &std::path::Path) -> (bool, String) {
    let out = dir.join(name);
    let prefix = format!("layout-{name}-{}", std::process::id());
    let o = hand_output(&[
        "sim",
        "--mode",
        "realtime",
        "--wake",
        "event",
        "--prefix",
        &prefix,
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.success(), text)
}

/// The real-time line of `[process]` in a set's output.
fn real_time_line<'a>(output: &'a str, process: &str) -> &'a str {
    let tag = format!("[{process}] {process}: real-time:");
    output
        .lines()
        .find(|l| l.contains(&tag))
        .unwrap_or_else(|| panic!("no real-time line of {process}:\n{output}"))
}

/// The CPUs the `[process]` line of a set's output says it runs on, and whether it says the
/// layout chose them.
fn placed(output: &str, process: &str) -> (String, bool) {
    let line = real_time_line(output, process);
    let cpus = line
        .split(" on CPUs ")
        .nth(1)
        .and_then(|r| r.split(']').next())
        .unwrap_or_else(|| panic!("{line}"));
    (format!("{cpus}]"), line.contains("realtime.layout"))
}

/// The five-finger grasp at 500 Hz for 0.2 s, its recording copied into `dir`: the text of its
/// configuration.
fn short_grasp(dir: &std::path::Path) -> String {
    let root = hand_tests::root().join("configs");
    std::fs::copy(root.join("hand-grasp.csv"), dir.join("hand-grasp.csv")).unwrap();
    std::fs::read_to_string(root.join("hand-grasp.toml"))
        .unwrap()
        .replace("period = 0.001", "period = 0.002")
        .replace("duration = 10.0", "duration = 0.2")
}

/// The five-finger hand in realtime at SCHED_FIFO (plant-sim in two loops, the default): split
/// by default (plant-sim's loop then alone on its CPU), free when asked.
#[test]
fn the_split_layout_puts_the_chain_and_the_plant_on_a_cpu_each() {
    // The CPUs this test may run on: what the set inherits.
    let cpus = shared::rt::allowed_cpus();
    let [.., plant, chain] = cpus[..] else {
        println!("one CPU allowed: the split layout leaves the set free; not judged");
        return;
    };
    let dir = scratch("layout");
    let text = short_grasp(&dir);
    for (layout, extra) in [("split", ""), ("free", "layout = \"free\"\n")] {
        let cfg = dir.join(format!("{layout}.toml"));
        std::fs::write(&cfg, format!("{text}\n[realtime]\npriority = 10\n{extra}")).unwrap();
        let (ok, text) = realtime_sim(&dir, layout, &cfg);
        assert!(ok, "{layout}");
        let all = format!("{cpus:?}");
        let (chain, plant) = (format!("[{chain}]"), format!("[{plant}]"));
        let want = |cpus: &str, laid_out| (cpus.to_string(), laid_out);
        for (process, split_cpus) in [
            ("reference-gen", &chain),
            ("controller", &chain),
            ("plant-sim", &plant),
        ] {
            let got = placed(&text, process);
            match layout {
                "split" => assert_eq!(got, want(split_cpus, true), "{process}"),
                _ => assert_eq!(got, want(&all, false), "{process}"),
            }
        }
        // Alone on its CPU at SCHED_FIFO, plant-sim's loop polls without yielding it.
        let alone = text
            .lines()
            .any(|l| l.contains("[plant-sim]") && l.contains("polls without yielding"));
        assert_eq!(alone, layout == "split", "{layout}:\n{text}");
    }
}

/// plant-sim's second loop (`supervise.plant_threads = "two"`, the default): the little
/// finger on the controllers' CPU with the split layout; the free layout gives them no CPU
/// apart, and every finger is in one loop.
#[test]
fn the_second_plant_loop_runs_on_the_controllers_cpu() {
    let cpus = shared::rt::allowed_cpus();
    let [.., _, chain] = cpus[..] else {
        println!("one CPU allowed: the split layout leaves the set free; not judged");
        return;
    };
    let dir = scratch("layout-two");
    let text = short_grasp(&dir);
    for (layout, extra, want) in [
        (
            "split",
            "",
            format!("the second loop (little) on CPUs [{chain}], the controllers'"),
        ),
        (
            "free",
            "layout = \"free\"\n",
            "one loop for every finger: a second one runs only on the controllers' CPUs".into(),
        ),
    ] {
        let cfg = dir.join(format!("{layout}.toml"));
        std::fs::write(&cfg, format!("{text}\n[realtime]\npriority = 10\n{extra}")).unwrap();
        let (ok, out) = realtime_sim(&dir, &format!("two-{layout}"), &cfg);
        assert!(ok, "{layout}: {out}");
        let plant: Vec<&str> = out.lines().filter(|l| l.contains("[plant-sim]")).collect();
        assert!(
            plant.iter().any(|l| l.contains(&want)),
            "{layout}: no `{want}`:\n{}",
            plant.join("\n")
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `[realtime.hand]` is `hand`'s own request alone: applied to `hand` while the set runs,
/// never handed down: each child starts with the scheduling and CPUs `hand` was started with
/// and asks only its own (here nothing).
#[test]
fn hand_s_own_section_stays_its_own() {
    let cpus = shared::rt::allowed_cpus();
    let first = cpus[0];
    let dir = scratch("layout-hand");
    let cfg = dir.join("hand-rt.toml");
    std::fs::write(
        &cfg,
        format!(
            "[finger]\npreset = \"thumb\"\n\n[reference]\nkind = \"sine\"\n\n[run]\nperiod = 0.002\nduration = 0.2\n\n[realtime.hand]\npriority = 5\ncpus = [{first}]\n"
        ),
    )
    .unwrap();
    let (ok, text) = realtime_sim(&dir, "hand", &cfg);
    assert!(ok, "{text}");
    let own = text
        .lines()
        .find(|l| l.starts_with("hand: real-time:"))
        .unwrap_or_else(|| panic!("no real-time line of hand:\n{text}"));
    assert!(
        own.contains(&format!("asked SCHED_FIFO 5, CPUs [{first}]")),
        "{own}"
    );
    if !own.contains(&format!("running SCHED_FIFO 5 on CPUs [{first}]")) {
        println!("hand's request was not granted here ({own}); its children not judged");
        return;
    }
    let all = format!("{cpus:?}");
    for process in ["reference-gen", "controller", "plant-sim"] {
        let line = real_time_line(&text, process);
        assert!(
            line.contains(&format!("nothing asked; running SCHED_OTHER on CPUs {all}")),
            "{process} inherited hand's own request: {line}"
        );
    }
}
