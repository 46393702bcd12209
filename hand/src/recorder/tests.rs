//! The recorder's stages from rows in the order a poll may take them.

use super::*;
use shared::msg::{blank, CommandSample, Stamp, StateSample};

fn recorder(dir: &Path) -> Recorder {
    let bus = shared::ipc::Bus::passive("recorder-test", "thumb");
    Recorder::remote(&bus, dir, 2).expect("a recorder writing into a temporary directory")
}

/// Command k (seq k) published at 1 ms + k µs, received by the plant 2 µs later.
fn command(k: u64) -> Record {
    let mut c: CommandSample = blank();
    (c.k, c.joints, c.origin_ns, c.received_ns) = (k, 2, 1, 1);
    Record::Cmd(CmdRow {
        stamp: Stamp {
            seq: k,
            published_ns: 1_000_000 + 1_000 * k,
        },
        received_ns: 0,
        c,
    })
}

/// The plant's state of period k + 1, answering command k.
fn state(k: u64) -> Record {
    let mut s: StateSample = blank();
    (s.k, s.joints, s.command_seq, s.origin_ns) = (k + 1, 2, k, 1);
    s.command_received_ns = 1_000_000 + 1_000 * k + 2_000;
    Record::State(StateRow {
        stamp: Stamp {
            seq: k + 1,
            published_ns: s.command_received_ns + 1_000,
        },
        received_ns: 0,
        s,
    })
}

/// A period's command is published between a poll's drain of the commands and its drain of
/// the states: the state comes first. Its command → plant latency still counts, once.
#[test]
fn a_state_taken_before_its_command_still_times_the_command() {
    let dir = std::env::temp_dir().join(format!("hand-recorder-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("the test's own directory");
    let mut r = recorder(&dir);
    for k in 0..10 {
        if k % 3 == 1 {
            r.take(state(k));
            r.take(command(k));
        } else {
            r.take(command(k));
            r.take(state(k));
        }
    }
    let s = r.stages[stage::COMMAND_TO_PLANT].summary();
    assert_eq!(s.count, 10, "{s:?}");
    assert!(
        (s.p50_us - 2.0).abs() < 0.01 && (s.max_us - 2.0).abs() < 0.01,
        "{s:?}"
    );
    r.finish().expect("the writer stops");
    std::fs::remove_dir_all(&dir).expect("the test's own directory");
}

/// Period k's deadline: 10 ms + k ms.
fn deadline(k: u64) -> u64 {
    10_000_000 + 1_000_000 * k
}

/// A set leading by 50 µs: reference k leaves 49 µs before its deadline, the controller takes
/// it 2 µs later, steps for 1 µs and holds its command to 0.3 µs past the deadline; the plant
/// takes it 1 µs after that and publishes 2 µs later.
fn leading_period(k: u64) -> [Record; 3] {
    let d = deadline(k);
    let origin = d - 49_000;
    let reference = Record::Ref(RefRow {
        stamp: Stamp {
            seq: k,
            published_ns: origin,
        },
        received_ns: 0,
        k,
        t: k as f64 * 1e-3,
        scheduled_ns: d,
        deadline_misses: 0,
        z: [0.0; shared::model::MAX_JOINTS],
        zd: [0.0; shared::model::MAX_JOINTS],
        zdd: [0.0; shared::model::MAX_JOINTS],
    });
    let mut c: CommandSample = blank();
    (c.k, c.joints, c.origin_ns, c.received_ns, c.solve_ns) = (k, 2, origin, origin + 2_000, 1_000);
    let command = Record::Cmd(CmdRow {
        stamp: Stamp {
            seq: k,
            published_ns: d + 300,
        },
        received_ns: 0,
        c,
    });
    let mut s: StateSample = blank();
    (s.k, s.joints, s.command_seq, s.origin_ns) = (k + 1, 2, k, origin);
    s.command_received_ns = d + 1_300;
    let state = Record::State(StateRow {
        stamp: Stamp {
            seq: k + 1,
            published_ns: d + 3_300,
        },
        received_ns: 0,
        s,
    });
    [reference, command, state]
}

/// With `ipc.lead` the stages on the period's path count from the deadline, whichever order a
/// poll takes a period's rows in; the hand-over and the step as they are, the jitter against
/// the time the reference was due to leave.
#[test]
fn with_a_lead_the_path_counts_from_the_deadline() {
    let dir = std::env::temp_dir().join(format!("hand-recorder-lead-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("the test's own directory");
    let mut r = recorder(&dir);
    r.set_lead(50_000);
    for k in 0..12 {
        let [reference, command, state] = leading_period(k);
        let order = match k % 3 {
            0 => [reference, command, state],
            1 => [command, state, reference],
            _ => [state, reference, command],
        };
        for row in order {
            r.take(row);
        }
    }
    let near = |i: usize, us: f64| {
        let s = r.stages[i].summary();
        assert_eq!(s.count, 12, "{s:?}");
        assert!(
            (s.p50_us - us).abs() < 0.01 && (s.max_us - us).abs() < 0.01,
            "{s:?}"
        );
    };
    near(stage::REF_TO_CONTROLLER, 2.0);
    near(stage::CONTROLLER_STEP, 1.0);
    near(stage::CONTROLLER_TOTAL, 0.3);
    near(stage::CONTROLLER_BESIDES, 0.3);
    near(stage::COMMAND_TO_PLANT, 1.0);
    near(stage::END_TO_END, 3.3);
    near(stage::DEADLINE_TO_PLANT, 3.3);
    near(stage::JITTER, 1.0);
    r.finish().expect("the writer stops");
    std::fs::remove_dir_all(&dir).expect("the test's own directory");
}
