//! The sending end of a stream. A sample loaned ahead (`Outlet::loan_ahead`, and at
//! `Outlet::connect`) is the one the next publish writes: defaulted before the fill like any
//! other, sent with the next sequence number, and never a second loan (a publisher lends one
//! sample at a time). A copy staged ahead (`Outlet::stage`) is what the next staged publish
//! sends. A publish notifies the stream's event service when it has a listener.

use iceoryx2::prelude::ServiceName;
use shared::ipc::{self, Bus, Inlet, Outlet, Stream};
use shared::msg::StateSample;

/// A node on a prefix of this test's own, its bus and a state outlet on it.
fn state_outlet(tag: &str) -> (ipc::SvcNode, Bus, Outlet<StateSample>) {
    let prefix = format!("{tag}{}", std::process::id());
    let bus = Bus::passive(&prefix, "thumb");
    let (node, _) = ipc::named_node(&format!("{prefix}/test")).unwrap();
    let out = Outlet::<StateSample>::open(&node, &bus, Stream::State).unwrap();
    (node, bus, out)
}

#[test]
fn a_publish_wakes_a_listener_of_the_stream_and_needs_none() {
    let (node, bus, mut out) = state_outlet("wake");
    // No listener: nothing to notify, the publish succeeds.
    out.publish(|s| s.k = 0).unwrap();
    let name = ServiceName::new(&bus.service_name(Stream::State)).unwrap();
    let events = node.service_builder(&name).event().open().unwrap();
    let listener = events.listener_builder().create().unwrap();
    let events_pending = || {
        let mut n = 0;
        listener.try_wait(|_| n += 1).unwrap();
        n
    };
    assert_eq!(events_pending(), 0, "nothing before");
    out.publish(|s| s.k = 1).unwrap();
    assert_eq!(
        events_pending(),
        1,
        "the publish after the listener came notified it"
    );
    drop(listener);
    out.publish(|s| s.k = 2).unwrap();
}

#[test]
fn a_sample_loaned_ahead_is_defaulted_filled_and_sent_in_sequence() {
    let (node, bus, mut out) = state_outlet("loan");
    let mut inlet =
        Inlet::<StateSample>::open_existing(&node, &bus, Stream::State, ipc::RECORD_BUFFER)
            .unwrap();
    out.connect().unwrap();
    // Enough publishes to cycle every chunk of the pool with t = 5 before the fills under test.
    let n = 4096;
    let mut got = Vec::new();
    for k in 0..n {
        out.publish(|s| (s.k, s.t) = (k, 5.0)).unwrap();
        out.loan_ahead();
        inlet.drain(|h, s| got.push((h.seq, s.k, s.t))).unwrap();
    }
    // A second loan ahead keeps the first (a second loan would fail: one at a time).
    out.loan_ahead();
    out.loan_ahead();
    let seq = out.publish(|s| s.k = 1000).unwrap();
    assert_eq!(seq, n, "the next sequence number");
    let copy = StateSample {
        k: 1001,
        joints: 2,
        ..shared::msg::blank()
    };
    out.loan_ahead();
    out.publish_copy(&copy, |s| s.t = 7.0).unwrap();
    inlet.drain(|h, s| got.push((h.seq, s.k, s.t))).unwrap();
    let mut want: Vec<(u64, u64, f64)> = (0..n).map(|k| (k, k, 5.0)).collect();
    // The fill left t alone: the sample was defaulted, not the last one's t left in it.
    want.push((n, 1000, 0.0));
    want.push((n + 1, 1001, 7.0));
    assert_eq!(got, want);
    assert_eq!(inlet.lost, 0);
}

#[test]
fn a_staged_copy_is_what_the_next_publish_sends_and_never_blocks_another() {
    let (node, bus, mut out) = state_outlet("stage");
    let mut inlet =
        Inlet::<StateSample>::open_existing(&node, &bus, Stream::State, ipc::RECORD_BUFFER)
            .unwrap();
    out.connect().unwrap();
    let value = |k| StateSample {
        k,
        joints: 2,
        ..shared::msg::blank()
    };
    let mut got = Vec::new();
    // Staged, then sent with the patch: the staged copy, not a new one of the value given.
    out.stage(&value(1));
    out.publish_staged(&value(99), |s| s.t = 1.0).unwrap();
    // Nothing staged: a copy of the value given.
    out.publish_staged(&value(2), |s| s.t = 2.0).unwrap();
    // Staged and not sent: another publish (and a loan ahead) still gets a sample.
    out.stage(&value(3));
    out.loan_ahead();
    out.publish(|s| s.k = 4).unwrap();
    // Staged twice: the second copy is the one sent.
    out.stage(&value(5));
    out.stage(&value(6));
    out.publish_staged(&value(6), |s| s.t = 6.0).unwrap();
    inlet.drain(|h, s| got.push((h.seq, s.k, s.t))).unwrap();
    let want = vec![(0, 1, 1.0), (1, 2, 2.0), (2, 4, 0.0), (3, 6, 6.0)];
    assert_eq!(got, want);
    assert_eq!(inlet.lost, 0);
}
