//! A consumer that takes every sample in order (`Inlet::oldest_fresh`, the controller's
//! references): in order while none is stale; a stale one passed over, counted lost, only
//! while a newer one waits; the newest taken even when stale.

use shared::ipc::{self, Bus, Inlet, Outlet, Stream};
use shared::msg::ReferenceSample;

#[test]
fn oldest_fresh_passes_over_stale_samples_only_while_newer_ones_wait() {
    let prefix = format!("fresh-{}", std::process::id());
    let bus = Bus::passive(&prefix, "thumb");
    let (node, _) = ipc::named_node(&format!("{prefix}/test")).unwrap();
    let mut refs = Inlet::<ReferenceSample>::open(&node, &bus, Stream::Reference, 8).unwrap();
    let mut out = Outlet::<ReferenceSample>::open(&node, &bus, Stream::Reference).unwrap();
    refs.connect().unwrap();
    out.connect().unwrap();
    let mut send = |k: u64| out.publish(|r| r.k = k).unwrap();
    // Stale: a period before 2. Periods 0 and 1 are passed over for 2, then 3 is taken in order.
    let stale = |r: &ReferenceSample| r.k < 2;
    for k in 0..4 {
        send(k);
    }
    let mut taken = |stale: &dyn Fn(&ReferenceSample) -> bool| {
        refs.oldest_fresh(stale).unwrap().map(|s| s.payload().k)
    };
    assert_eq!(taken(&stale), Some(2));
    assert_eq!(taken(&stale), Some(3));
    assert_eq!(taken(&stale), None);
    // The newest pending sample is taken even when stale; none pending, none taken.
    send(4);
    send(5);
    assert_eq!(taken(&|_| true), Some(5));
    assert_eq!(taken(&|_| true), None);
    // In order when none is stale.
    for k in 6..9 {
        send(k);
    }
    assert_eq!(
        (taken(&|_| false), taken(&|_| false), taken(&|_| false)),
        (Some(6), Some(7), Some(8))
    );
    assert_eq!(refs.lost, 3, "periods 0, 1 and 4 passed over");
    assert_eq!(
        refs.received, 6,
        "2, 3, 5, 6, 7 and 8 taken: received and lost add up to 9"
    );
}
