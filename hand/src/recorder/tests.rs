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
