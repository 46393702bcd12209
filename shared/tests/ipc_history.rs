//! The streams' history: a subscriber that asks for it (`hand record`, started before a set
//! that may publish its first samples while the recorder still opens the services) receives on
//! connecting the samples sent before it, in order; every other subscriber (the set's own
//! consumers, a restarted one among them, the monitor, the gateway) receives only what comes
//! after it.

use shared::ipc::{self, Bus, Inlet, Outlet, Stream, HISTORY};
use shared::msg::StateSample;

#[test]
fn only_a_subscriber_that_asks_receives_the_samples_sent_before_it() {
    let prefix = format!("hist{}", std::process::id());
    let bus = Bus::passive(&prefix, "thumb");
    let (node, _) = ipc::named_node(&format!("{prefix}/test")).unwrap();
    let mut out = Outlet::<StateSample>::open(&node, &bus, Stream::State).unwrap();
    // More than the history keeps: the oldest are gone.
    let sent = HISTORY as u64 + 6;
    for k in 0..sent {
        out.publish(|s| s.k = k).unwrap();
    }
    let mut recorder = Inlet::<StateSample>::open_existing_with_history(
        &node,
        &bus,
        Stream::State,
        ipc::RECORD_BUFFER,
    )
    .unwrap();
    let mut monitor =
        Inlet::<StateSample>::open_existing(&node, &bus, Stream::State, ipc::RECORD_BUFFER)
            .unwrap();
    let mut consumer = Inlet::<StateSample>::open(&node, &bus, Stream::State, 1).unwrap();
    out.publish(|s| s.k = sent).unwrap();
    let mut ks = Vec::new();
    recorder.drain(|_, s| ks.push(s.k)).unwrap();
    let kept: Vec<u64> = (sent - HISTORY as u64..=sent).collect();
    assert_eq!(ks, kept, "the history, in order, then the new sample");
    assert_eq!(
        recorder.lost, 0,
        "the history starts its sequence: nothing counted lost"
    );
    for (who, inlet) in [("monitor", &mut monitor), ("consumer", &mut consumer)] {
        let mut ks = Vec::new();
        inlet.drain(|_, s| ks.push(s.k)).unwrap();
        assert_eq!(
            ks,
            vec![sent],
            "the {who} receives only what was sent after it"
        );
    }
}
