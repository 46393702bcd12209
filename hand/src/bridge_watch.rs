//! What `hand` does about the servo bridge beside the recording: a watchdog on its `servo`
//! stream (a hung bridge is killed and the board made safe from here), the safe frame written
//! to the board when the bridge could not, and the runs whose outputs were not tracking for too
//! much of the run.

use shared::config::Hand;

use crate::recorder::Recorder;
use crate::report::Report;

/// How long (s) since the bridge's newest frame, once that is longer than `servo.watchdog`
/// (None before its first frame since it was started at `started_ns`: the stall check covers
/// a bridge that never starts).
pub fn silent(hand: &Hand, recorders: &[Recorder], started_ns: u64) -> Option<f64> {
    let newest = recorders
        .iter()
        .filter_map(|r| r.last_published(shared::ipc::Stream::Servo))
        .max()?;
    if newest < started_ns {
        return None;
    }
    let gap = shared::clock::monotonic_ns().saturating_sub(newest) as f64 * 1e-9;
    (gap > hand.fingers.first()?.servo.watchdog).then_some(gap)
}

/// The bridge died without the last word: write the safe frame (release or park) to its board
/// from here, and say so.
pub fn safe_on_the_wire(hand: &Hand, port: &str) {
    let mut pulses = Vec::new();
    for cfg in &hand.fingers {
        let mut own = Vec::with_capacity(cfg.servo.channels.len());
        let none = vec![None; cfg.servo.channels.len()];
        servo_bridge::failsafe::safe_pulses(
            cfg,
            &none,
            servo_bridge::failsafe::Output::Silent,
            &mut own,
        );
        pulses.extend(own);
    }
    let cfg = &hand.fingers[0];
    let frame_ms = (1e3 / cfg.servo.frame_rate).round() as u32;
    let written = servo_bridge::board::Board::open(cfg.servo.board, port, cfg.servo.baud)
        .map(|b| b.with_multiple_targets(cfg.servo.multiple_targets))
        .map_err(|e| e.to_string())
        .and_then(|mut b| b.write_frame(&pulses, frame_ms).map_err(|e| e.to_string()));
    match written {
        Ok(()) => eprintln!("hand: the servo bridge died; wrote the safe frame to {port} ({} channels)", pulses.len()),
        Err(e) => eprintln!("hand: error: the servo bridge died and the safe frame could not be written to {port}: {e}; the board's own serial timeout is the last safeguard (docs/servo-bridge.md)"),
    }
}

/// The fingers whose servo outputs were not tracking for more than `max` of the run.
pub fn untracked(reports: &[Report], max: f64) -> Vec<String> {
    reports
        .iter()
        .filter_map(|r| {
            let o = r.servo_outputs.as_ref()?;
            (o.untracked_share > max).then(|| {
                format!(
                    "finger {}: the servo outputs were not tracking for {:.2} s, {:.1} % of the run \
                     (held {:.2} s, safe {:.2} s, {} frames not written, {:.2} s with no frame), \
                     over servo.max_untracked = {:.0} %",
                    r.summary.finger,
                    o.untracked_s,
                    100.0 * o.untracked_share,
                    o.hold_s,
                    o.safe_s,
                    o.frames_not_written,
                    o.silent_s,
                    100.0 * max
                )
            })
        })
        .collect()
}
