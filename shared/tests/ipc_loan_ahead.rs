//! A sample loaned ahead (`Outlet::loan_ahead`, and at `Outlet::connect`) is the one the next
//! publish writes: defaulted before the fill like any other, sent with the next sequence number,
//! and never a second loan (a publisher lends one sample at a time).

use shared::ipc::{self, Bus, Inlet, Outlet, Stream};
use shared::msg::StateSample;

#[test]
fn a_sample_loaned_ahead_is_defaulted_filled_and_sent_in_sequence() {
    let prefix = format!("loan{}", std::process::id());
    let bus = Bus::passive(&prefix, "thumb");
    let (node, _) = ipc::named_node(&format!("{prefix}/test")).unwrap();
    let mut out = Outlet::<StateSample>::open(&node, &bus, Stream::State).unwrap();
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
