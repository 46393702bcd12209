//! The gateway's side in shared memory: every finger of the set subscribed passively, like the
//! recorder (services opened as they are, nothing imposed, nothing published into the set),
//! drained often, decimated, and handed to the publishing thread through a bounded ring. The
//! ring is the gateway's only buffer: when the network side stays behind, a sample that finds
//! it full is dropped and counted, and the set never waits for the gateway.

use std::time::{Duration, Instant};

use anyhow::Result;
use shared::ipc::{self, Bus, Svc, RECORD_BUFFER};

use crate::decimate::Decimator;
use record::inlets::Inlets;
use record::keys::alive;
use record::rows::stream_index;
use record::rows::Record;

/// What the shared-memory side tells the publishing side. A row travels by value: the ring is
/// allocated once, and a boxed row would allocate per sample.
#[allow(clippy::large_enum_variant)]
pub enum Item {
    /// A finger appeared: its slot and name.
    Finger { slot: usize, name: String },
    /// A kept sample of the finger in `slot` with `joints` joints.
    Record {
        slot: usize,
        joints: usize,
        row: Record,
    },
    /// The processes alive behind a finger changed ([`alive`] bits).
    Alive { slot: usize, mask: u8 },
    /// The finger's set stopped: its services were let go.
    Gone { slot: usize },
    /// Once a second: the counts so far.
    Counts(Counts),
}

/// What the shared-memory side counted, summed over the fingers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counts {
    /// Samples received from the set.
    pub received: u64,
    /// Samples the set published that the gateway never saw (its buffer overflowed).
    pub lost: u64,
    /// Samples kept by decimation.
    pub kept: u64,
    /// Kept samples dropped because the publishing side stayed behind (the ring was full).
    pub dropped: u64,
}

/// Rows of a finger kept until its joints and its first whole period are known.
const EARLY: usize = 4 * RECORD_BUFFER;

/// One finger's subscriptions.
struct Tap {
    inlets: Inlets,
    joints: Option<usize>,
    /// Rows that came before the joints and the first whole period were known.
    early: Vec<Record>,
    /// The lowest period each of the reference, state and command streams delivered.
    first_k: [Option<u64>; 3],
    decimators: [Decimator; 4],
    mask: u8,
    quiet_since: Option<Instant>,
}

/// Every finger of one set, found by name and let go when its set stops.
pub struct Taps {
    node: iceoryx2::prelude::Node<Svc>,
    prefix: String,
    rate_hz: u32,
    slots: Vec<Option<(String, Tap)>>,
    scratch: Vec<Record>,
    last_listed: Option<Instant>,
    /// Counts of fingers let go, so the totals never go back.
    gone: Counts,
    pub counts: Counts,
}

impl Taps {
    pub fn new(prefix: &str, rate_hz: u32) -> Result<Self> {
        let (node, _) = ipc::named_node(&format!("{prefix}/hand-gateway"))?;
        Ok(Taps {
            node,
            prefix: prefix.to_string(),
            rate_hz,
            slots: Vec::new(),
            scratch: Vec::with_capacity(4 * RECORD_BUFFER),
            last_listed: None,
            gone: Counts::default(),
            counts: Counts::default(),
        })
    }

    /// Fingers currently subscribed.
    pub fn fingers(&self) -> usize {
        self.slots.iter().flatten().count()
    }

    /// Look for fingers that have appeared (every 50 ms while none is subscribed, every
    /// second otherwise), and subscribe to them.
    fn discover(&mut self, out: &mut impl FnMut(Item) -> bool) {
        let every = if self.fingers() == 0 { 50 } else { 1000 };
        if self
            .last_listed
            .is_some_and(|t| t.elapsed() < Duration::from_millis(every))
        {
            return;
        }
        self.last_listed = Some(Instant::now());
        for name in record::fingers::fingers_of(&self.prefix) {
            if self.slots.iter().flatten().any(|(n, _)| *n == name) {
                continue;
            }
            let bus = Bus::passive(&self.prefix, &name);
            let Ok(inlets) = Inlets::attach(&self.node, &bus, RECORD_BUFFER) else {
                continue; // not all of its services are there yet
            };
            let tap = Tap {
                inlets,
                joints: None,
                early: Vec::new(),
                first_k: [None; 3],
                decimators: [Decimator::new(self.rate_hz); 4],
                mask: 0,
                quiet_since: None,
            };
            let slot = match self.slots.iter().position(Option::is_none) {
                Some(free) => free,
                None => {
                    self.slots.push(None);
                    self.slots.len() - 1
                }
            };
            tracing::info!("gateway: subscribed to {}/{name}/…", self.prefix);
            out(Item::Finger {
                slot,
                name: name.clone(),
            });
            self.slots[slot] = Some((name, tap));
        }
    }

    /// Take everything pending from every finger; `out` returns false when the ring is full.
    pub fn poll(&mut self, out: &mut impl FnMut(Item) -> bool) -> Result<()> {
        self.discover(out);
        for slot in 0..self.slots.len() {
            let Some((_, tap)) = self.slots[slot].as_mut() else {
                continue;
            };
            let mut rows = std::mem::take(&mut self.scratch);
            let drained = tap.inlets.drain(&mut rows);
            for row in rows.drain(..) {
                tap.offer(slot, row, &mut self.counts, out);
            }
            self.scratch = rows;
            drained?;
            if tap.liveness(slot, out) {
                if let Some((name, tap)) = self.slots[slot].take() {
                    let (r, l) = counts_of(&tap.inlets);
                    (self.gone.received, self.gone.lost) =
                        (self.gone.received + r, self.gone.lost + l);
                    tracing::info!("gateway: {}/{name}/… stopped; let go", self.prefix);
                }
                out(Item::Gone { slot });
            }
        }
        let (r, l) = self
            .slots
            .iter()
            .flatten()
            .map(|(_, t)| counts_of(&t.inlets))
            .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        self.counts.received = self.gone.received + r;
        self.counts.lost = self.gone.lost + l;
        Ok(())
    }
}

/// (received, lost) of a finger's inlets.
fn counts_of(i: &Inlets) -> (u64, u64) {
    let servo = i.servo.as_ref().map_or((0, 0), |s| (s.received, s.lost));
    (
        i.refs.received + i.states.received + i.cmds.received + servo.0,
        i.refs.lost + i.states.lost + i.cmds.lost + servo.1,
    )
}

/// The time a row is decimated on: the set's own time, the servo frame's publish time.
fn time_of(row: &Record) -> f64 {
    match row {
        Record::Ref(r) => r.t,
        Record::State(r) => r.s.t,
        Record::Cmd(r) => r.c.t,
        Record::Servo(r) => r.stamp.published_ns as f64 * 1e-9,
    }
}

/// The period a row belongs to (none for a servo frame, which follows its state).
fn period_of(row: &Record) -> Option<u64> {
    match row {
        Record::Ref(r) => Some(r.k),
        Record::State(r) => Some(r.s.k),
        Record::Cmd(r) => Some(r.c.k),
        Record::Servo(_) => None,
    }
}

impl Tap {
    /// Decimate a row and hand it on (counted as dropped when the ring is full). The streams
    /// are subscribed one after the other, milliseconds apart, so a set already running has
    /// periods whose first streams came and whose last did not: rows wait (up to [`EARLY`] of
    /// them) until every one of the three streams has delivered, and only periods from the
    /// latest of their first periods on are kept, whole (a new run on the same services starts
    /// lower, and its periods are kept once each stream has delivered one). The joints come
    /// from the first state or command.
    fn offer(
        &mut self,
        slot: usize,
        row: Record,
        c: &mut Counts,
        out: &mut impl FnMut(Item) -> bool,
    ) {
        match &row {
            Record::State(s) => self.joints = Some(s.s.joints as usize),
            Record::Cmd(m) => self.joints = Some(m.c.joints as usize),
            _ => {}
        }
        // The lowest period each stream delivered: its first, or a new run's on the same services.
        if let (Some(k), i) = (period_of(&row), stream_index(row.stream())) {
            self.first_k[i] = Some(self.first_k[i].map_or(k, |f| f.min(k)));
        }
        let whole_from = self.first_k.iter().try_fold(0, |a, k| k.map(|k| a.max(k)));
        let (Some(joints), Some(from)) = (self.joints, whole_from) else {
            if self.early.len() < EARLY {
                self.early.push(row);
            }
            return;
        };
        let whole = |r: &Record| period_of(r).is_none_or(|k| k >= from);
        for early in std::mem::take(&mut self.early) {
            if whole(&early) {
                self.keep(slot, joints, early, c, out);
            }
        }
        if whole(&row) {
            self.keep(slot, joints, row, c, out);
        }
    }

    fn keep(
        &mut self,
        slot: usize,
        joints: usize,
        row: Record,
        c: &mut Counts,
        out: &mut impl FnMut(Item) -> bool,
    ) {
        if !self.decimators[stream_index(row.stream())].keep(time_of(&row)) {
            return;
        }
        c.kept += 1;
        if !out(Item::Record { slot, joints, row }) {
            c.dropped += 1;
        }
    }

    /// Tell the publishing side when the processes alive change; true once the finger's set
    /// has had no publisher for a second (it is let go, so a restarted set chooses freely).
    fn liveness(&mut self, slot: usize, out: &mut impl FnMut(Item) -> bool) -> bool {
        let i = &self.inlets;
        let servo = i.servo.as_ref().is_some_and(|s| s.publishers() > 0);
        let plant = i.states.publishers() > 0;
        let bit = |on: bool, b: u8| if on { b } else { 0 };
        let mask = bit(i.refs.publishers() > 0, alive::REFERENCE_GEN)
            | bit(i.cmds.publishers() > 0, alive::CONTROLLER)
            | bit(plant && !servo, alive::PLANT)
            | bit(plant && servo, alive::SERVO_BRIDGE);
        if mask != self.mask && out(Item::Alive { slot, mask }) {
            self.mask = mask;
        }
        if mask != 0 {
            self.quiet_since = None;
            return false;
        }
        self.quiet_since.get_or_insert_with(Instant::now).elapsed() > Duration::from_secs(1)
    }
}
