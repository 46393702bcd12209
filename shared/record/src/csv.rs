//! The per-stream CSV files of a process run: every sample with its stamps (`reference.csv`,
//! `state.csv`, `command.csv`, and with the servo bridge `servo.csv`), as a header and one line
//! per sample, written with the `csv` crate. Every column holds one type in every row (integers,
//! floats or names; no empty cells), so `pandas.read_csv` gives each its dtype without
//! surprises. A file cut short by a kill ends with at most one partial last line.

use ::csv::StringRecord;
use shared::model::MAX_JOINTS;

use crate::columns::{self, Cols, Name};
use crate::rows::Record;
use crate::rows::{CmdRow, RefRow, ServoRow, StateRow};
use shared::ipc::Stream;

/// Append every value as a field (shortest round-trip decimal floats).
pub fn floats(rec: &mut StringRecord, v: &[f64]) {
    let mut buf = String::with_capacity(24);
    for x in v {
        field(rec, &mut buf, x);
    }
}

/// Append `v` as a field, formatted into the scratch `buf`.
fn field(rec: &mut StringRecord, buf: &mut String, v: &dyn std::fmt::Display) {
    use std::fmt::Write;
    buf.clear();
    let _ = write!(buf, "{v}");
    rec.push_field(buf);
}

/// A record of the fields.
pub fn join(fields: &[&dyn std::fmt::Display]) -> StringRecord {
    let mut rec = StringRecord::with_capacity(512, fields.len() + 3 * MAX_JOINTS);
    let mut buf = String::with_capacity(24);
    for f in fields {
        field(&mut rec, &mut buf, *f);
    }
    rec
}

/// The columns' names.
struct Header(StringRecord);

impl Cols for Header {
    fn u64(&mut self, name: Name, _: &mut u64) {
        self.0.push_field(&name.to_string());
    }
    fn u32(&mut self, name: Name, _: &mut u32) {
        self.0.push_field(&name.to_string());
    }
    fn seq_or_none(&mut self, name: Name, _: &mut u64) {
        self.0.push_field(&name.to_string());
    }
    fn f64(&mut self, name: Name, _: &mut f64) {
        self.0.push_field(&name.to_string());
    }
    fn code(&mut self, name: Name, _: &mut u32, _: fn(u32) -> &'static str) {
        self.0.push_field(&name.to_string());
    }
}

/// One row's values.
struct Line {
    rec: StringRecord,
    buf: String,
}

impl Line {
    fn new() -> Self {
        Line {
            rec: StringRecord::with_capacity(512, 24 + 3 * MAX_JOINTS),
            buf: String::with_capacity(24),
        }
    }
}

impl Cols for Line {
    fn u64(&mut self, _: Name, v: &mut u64) {
        field(&mut self.rec, &mut self.buf, v);
    }
    fn u32(&mut self, _: Name, v: &mut u32) {
        field(&mut self.rec, &mut self.buf, v);
    }
    fn seq_or_none(&mut self, _: Name, v: &mut u64) {
        // -1: none (the initial state, or a state sent again), so the column stays integer.
        let s = if *v == u64::MAX { -1 } else { *v as i64 };
        field(&mut self.rec, &mut self.buf, &s);
    }
    fn f64(&mut self, _: Name, v: &mut f64) {
        field(&mut self.rec, &mut self.buf, v);
    }
    fn code(&mut self, _: Name, v: &mut u32, text: fn(u32) -> &'static str) {
        self.rec.push_field(text(*v));
    }
}

fn header_of(walk: impl FnOnce(&mut Header)) -> StringRecord {
    let mut h = Header(StringRecord::new());
    walk(&mut h);
    h.0
}

fn line_of(walk: impl FnOnce(&mut Line)) -> StringRecord {
    let mut l = Line::new();
    walk(&mut l);
    l.rec
}

/// The header of `stream` with `n` joints, from a blank row (`fix` sets it up first).
fn header_for(stream: Stream, n: usize, fix: impl FnOnce(&mut Record)) -> StringRecord {
    let mut row = columns::blank(stream, n);
    fix(&mut row);
    header_of(|h| columns::walk(&mut row, n, h))
}

/// `reference.csv`: z(t_k) with its rates, the schedule and the generator's misses.
pub fn reference_header(n: usize) -> StringRecord {
    header_for(Stream::Reference, n, |_| {})
}

pub fn reference_line(r: &RefRow, n: usize) -> StringRecord {
    line_of(|l| columns::reference(&mut { *r }, n, l))
}

/// `state.csv`: x(t_k), where it comes from (`simulated`, `estimated`, `measured`) and what
/// command it answers (-1 for x(0) and a state sent again).
pub fn state_header(n: usize) -> StringRecord {
    header_for(Stream::State, n, |_| {})
}

pub fn state_line(r: &StateRow, n: usize) -> StringRecord {
    line_of(|l| columns::state(&mut { *r }, n, l))
}

/// `command.csv`: the torques with what they answer and the step's diagnostics.
pub fn command_header(n: usize) -> StringRecord {
    header_for(Stream::Command, n, |_| {})
}

pub fn command_line(r: &CmdRow, n: usize) -> StringRecord {
    line_of(|l| columns::command(&mut { *r }, n, l))
}

/// `servo.csv`: one row per frame the bridge wrote, with the pulse of every channel.
pub fn servo_header(channels: &[u32]) -> StringRecord {
    let used = channels.len().min(shared::msg::MAX_CHANNELS);
    header_for(Stream::Servo, used, |row| {
        if let Record::Servo(r) = row {
            r.s.channel[..used].copy_from_slice(&channels[..used]);
        }
    })
}

pub fn servo_line(r: &ServoRow) -> StringRecord {
    line_of(|l| columns::servo(&mut { *r }, l))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_has_as_many_fields_as_its_header() {
        let n = 2;
        let r = RefRow {
            stamp: Default::default(),
            received_ns: 1,
            k: 2,
            t: 0.5,
            scheduled_ns: 3,
            deadline_misses: 0,
            z: [0.1; MAX_JOINTS],
            zd: [0.2; MAX_JOINTS],
            zdd: [0.3; MAX_JOINTS],
        };
        let count = |s: &StringRecord| s.len();
        assert_eq!(count(&reference_line(&r, n)), count(&reference_header(n)));
        assert_eq!(
            reference_line(&r, n).iter().collect::<Vec<_>>().join(","),
            "0,0,1,2,0.5,3,0,0.1,0.1,0.2,0.2,0.3,0.3"
        );
        let st = StateRow {
            stamp: Default::default(),
            received_ns: 0,
            s: shared::msg::blank(),
        };
        assert_eq!(count(&state_line(&st, n)), count(&state_header(n)));
        let mut initial = st;
        initial.s.command_seq = u64::MAX;
        initial.s.source = shared::msg::Source::MEASURED;
        let line = state_line(&initial, n);
        assert_eq!((&line[5], &line[6]), ("measured", "-1"));
        let c = CmdRow {
            stamp: Default::default(),
            received_ns: 0,
            c: shared::msg::blank(),
        };
        assert_eq!(count(&command_line(&c, n)), count(&command_header(n)));
    }
}
