//! `hand monitor --zenoh ENDPOINT`: the front panel of a set on another machine, from what its
//! `hand gateway` publishes (decimated samples, liveliness tokens).

use std::time::Duration;

use anyhow::Result;
use shared::msg::ReferenceSample;

use super::draw::Liveness;
use super::state::MonitorState;
use super::Source;
use crate::remote::RemoteSet;
use record::rows::Record;
use record::rows::RefRow;

/// The charts' period hint for decimated samples: keep every one that comes.
pub const PERIOD_HINT: f64 = super::state::WINDOW_S / 2000.0;

pub struct Zenoh {
    set: RemoteSet,
    endpoint: String,
    prefix: String,
    finger: String,
    /// Samples of the watched finger so far (0: not attached yet).
    samples: u64,
}

impl Zenoh {
    pub fn open(endpoint: &str, prefix: &str, finger: &str) -> Result<Self> {
        let config = crate::remote::client_config(endpoint)?;
        Ok(Zenoh {
            set: RemoteSet::open(config, endpoint, prefix, None)?,
            endpoint: endpoint.to_string(),
            prefix: prefix.to_string(),
            finger: finger.to_string(),
            samples: 0,
        })
    }
}

/// The reference sample the panel reads, from a recorded row (the preview's first point).
fn reference_of(r: &RefRow, joints: usize) -> ReferenceSample {
    let mut s: ReferenceSample = shared::msg::blank();
    s.k = r.k;
    s.t = r.t;
    s.joints = joints as u32;
    s.scheduled_ns = r.scheduled_ns;
    s.deadline_misses = r.deadline_misses;
    s.preview[0].q = r.z;
    s.preview[0].qd = r.zd;
    s.preview[0].qdd = r.zdd;
    s
}

impl Source for Zenoh {
    fn poll(&mut self, st: &mut MonitorState) -> Result<Liveness> {
        let mut wait = Duration::from_millis(1);
        let mut budget = 4096;
        while let Some(s) = self.set.next(wait) {
            wait = Duration::ZERO;
            budget -= 1;
            if s.finger == self.finger {
                self.samples += 1;
                feed(st, &s.row, s.head.count);
            }
            if budget == 0 {
                break;
            }
        }
        let processes = self.set.processes(&self.finger);
        let has = |p: &str| processes.iter().any(|x| x == p);
        Ok(Liveness {
            reference_gen: has("reference-gen"),
            controller: has("controller"),
            plant: has("plant-sim") || has("servo-bridge"),
        })
    }

    fn fingers(&mut self) -> Vec<String> {
        self.set.fingers()
    }

    fn attached(&self) -> bool {
        self.samples > 0
    }

    fn watch(&mut self, finger: &str) {
        self.finger = finger.to_string();
        self.samples = 0;
    }

    fn prefix(&self) -> &str {
        &self.prefix
    }

    fn via(&self) -> String {
        format!(" [zenoh {}]", self.endpoint)
    }
}

/// One remote row into the panel's state.
pub fn feed(st: &mut MonitorState, row: &Record, count: usize) {
    match row {
        Record::Ref(r) => st.on_reference(&r.stamp, &reference_of(r, count)),
        Record::Cmd(c) => st.on_command(&c.stamp, &c.c),
        Record::State(s) => st.on_state(&s.stamp, &s.s),
        Record::Servo(f) => st.on_servo(&f.stamp, &f.s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::msg::Stamp;

    #[test]
    fn a_reference_row_reads_as_the_sample_it_came_from() {
        let r = RefRow {
            stamp: Stamp::default(),
            received_ns: 0,
            k: 30,
            t: 0.03,
            scheduled_ns: 5,
            deadline_misses: 2,
            z: [0.5, 0.25, 0.0, 0.0],
            zd: [1.0; 4],
            zdd: [2.0; 4],
        };
        let s = reference_of(&r, 2);
        assert_eq!((s.k, s.t, s.joints, s.deadline_misses), (30, 0.03, 2, 2));
        assert_eq!(s.preview[0].q, r.z);
        let mut st = MonitorState::new(PERIOD_HINT);
        feed(&mut st, &Record::Ref(r), 2);
        assert_eq!(st.joints, 2);
        assert_eq!(st.desired[0].back(), Some(&(0.03, 0.5f64.to_degrees())));
    }
}
