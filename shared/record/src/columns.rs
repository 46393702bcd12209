//! The columns of every recorded stream, listed once: the CSV files ([`crate::csv`]), the
//! gateway's binary layout and its JSON ([`crate::wire`]) all walk these lists, so a column
//! added here appears in all three, in the same order, under the same name.
//!
//! A list visits a row's fields by mutable reference: writers read them, the wire's decoder
//! fills them.

use crate::rows::Record;
use crate::rows::{CmdRow, RefRow, ServoRow, StateRow};
use shared::ipc::Stream;
use shared::model::MAX_JOINTS;

/// A column's name: fixed, per joint (`z1 … zn`), or per servo channel (`ch<c>_us`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Name {
    Fixed(&'static str),
    /// The stem and the joint's index from 1.
    Joint(&'static str, usize),
    /// A servo channel's number.
    Channel(u32),
    /// How far a servo channel's asked pulse lay past its limits (`ch<c>_excess_us`).
    Excess(u32),
    /// A servo channel's number as a column of its own (`ch<i>`; the wire only).
    ChannelId(usize),
}

impl std::fmt::Display for Name {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Name::Fixed(s) => f.write_str(s),
            Name::Joint(s, j) => write!(f, "{s}{j}"),
            Name::Channel(c) => write!(f, "ch{c}_us"),
            Name::Excess(c) => write!(f, "ch{c}_excess_us"),
            Name::ChannelId(i) => write!(f, "channel{i}"),
        }
    }
}

/// What walks the columns. Every column is one of these kinds (each 8 bytes on the wire).
pub trait Cols {
    /// An unsigned integer.
    fn u64(&mut self, name: Name, v: &mut u64);
    /// An unsigned 32-bit integer (a u64 on the wire).
    fn u32(&mut self, name: Name, v: &mut u32);
    /// A sequence number with `u64::MAX` for none, written as a signed integer, −1 for none.
    fn seq_or_none(&mut self, name: Name, v: &mut u64);
    fn f64(&mut self, name: Name, v: &mut f64);
    /// A named code (a state's `source`, a frame's `output`): its name in the CSV, its number
    /// on the wire.
    fn code(&mut self, name: Name, v: &mut u32, text: fn(u32) -> &'static str);
    /// Whether columns that only the wire carries are walked (the servo channels' numbers,
    /// the consumers' rejection counts).
    fn wire(&self) -> bool {
        false
    }
}

/// Per-joint floats `stem1 … stemn`.
fn joints(c: &mut impl Cols, stem: &'static str, v: &mut [f64]) {
    for (j, x) in v.iter_mut().enumerate() {
        c.f64(Name::Joint(stem, j + 1), x);
    }
}

/// `reference.csv`: z(t_k) with its rates, the schedule and the generator's misses.
pub fn reference(r: &mut RefRow, n: usize, c: &mut impl Cols) {
    c.u64(Name::Fixed("seq"), &mut r.stamp.seq);
    c.u64(Name::Fixed("published_ns"), &mut r.stamp.published_ns);
    c.u64(Name::Fixed("recorded_ns"), &mut r.received_ns);
    c.u64(Name::Fixed("k"), &mut r.k);
    c.f64(Name::Fixed("t"), &mut r.t);
    c.u64(Name::Fixed("scheduled_ns"), &mut r.scheduled_ns);
    c.u64(Name::Fixed("deadline_misses"), &mut r.deadline_misses);
    joints(c, "z", &mut r.z[..n]);
    joints(c, "zd", &mut r.zd[..n]);
    joints(c, "zdd", &mut r.zdd[..n]);
}

fn source_name(v: u32) -> &'static str {
    shared::msg::Source(v).name()
}

/// `state.csv`: x(t_k), where it comes from (`simulated`, `estimated`, `measured`) and what
/// command it answers (−1 for x(0) and a state sent again).
pub fn state(r: &mut StateRow, n: usize, c: &mut impl Cols) {
    let s = &mut r.s;
    c.u64(Name::Fixed("seq"), &mut r.stamp.seq);
    c.u64(Name::Fixed("published_ns"), &mut r.stamp.published_ns);
    c.u64(Name::Fixed("recorded_ns"), &mut r.received_ns);
    c.u64(Name::Fixed("k"), &mut s.k);
    c.f64(Name::Fixed("t"), &mut s.t);
    c.code(Name::Fixed("source"), &mut s.source.0, source_name);
    c.seq_or_none(Name::Fixed("command_seq"), &mut s.command_seq);
    c.u64(Name::Fixed("origin_ns"), &mut s.origin_ns);
    c.u64(Name::Fixed("commands_lost"), &mut s.commands_lost);
    c.u64(
        Name::Fixed("command_received_ns"),
        &mut s.command_received_ns,
    );
    joints(c, "q", &mut s.q[..n]);
    joints(c, "qd", &mut s.qd[..n]);
    if c.wire() {
        c.u64(Name::Fixed("commands_rejected"), &mut s.commands_rejected);
    }
}

/// `command.csv`: the torques with what they answer and the step's diagnostics.
pub fn command(r: &mut CmdRow, n: usize, c: &mut impl Cols) {
    let m = &mut r.c;
    c.u64(Name::Fixed("seq"), &mut r.stamp.seq);
    c.u64(Name::Fixed("published_ns"), &mut r.stamp.published_ns);
    c.u64(Name::Fixed("recorded_ns"), &mut r.received_ns);
    c.u64(Name::Fixed("k"), &mut m.k);
    c.f64(Name::Fixed("t"), &mut m.t);
    c.u32(Name::Fixed("flags"), &mut m.flags.0);
    c.u64(Name::Fixed("reference_seq"), &mut m.reference_seq);
    c.u64(Name::Fixed("state_seq"), &mut m.state_seq);
    c.u64(Name::Fixed("origin_ns"), &mut m.origin_ns);
    c.u64(Name::Fixed("controller_received_ns"), &mut m.received_ns);
    c.f64(Name::Fixed("abscissa"), &mut m.abscissa);
    c.f64(Name::Fixed("riccati_residual"), &mut m.residual);
    c.u64(Name::Fixed("solve_ns"), &mut m.solve_ns);
    c.u32(Name::Fixed("cold_start"), &mut m.cold_start);
    c.u32(Name::Fixed("newton_iterations"), &mut m.newton_iterations);
    c.u64(Name::Fixed("deadline_misses"), &mut m.deadline_misses);
    c.u64(Name::Fixed("references_lost"), &mut m.references_lost);
    c.u64(Name::Fixed("states_lost"), &mut m.states_lost);
    joints(c, "tau", &mut m.tau[..n]);
    if c.wire() {
        c.u64(
            Name::Fixed("references_rejected"),
            &mut m.references_rejected,
        );
        c.u64(Name::Fixed("states_rejected"), &mut m.states_rejected);
    }
}

fn output_name(v: u32) -> &'static str {
    shared::msg::OutputState(v).name()
}

/// `servo.csv`: one row per frame the bridge wrote, with the pulse of every channel, then how
/// far each channel's asked pulse lay past its limits (0: not clipped; the wire carries the
/// channels' numbers before their pulses).
pub fn servo(r: &mut ServoRow, c: &mut impl Cols) {
    let s = &mut r.s;
    c.u64(Name::Fixed("seq"), &mut r.stamp.seq);
    c.u64(Name::Fixed("published_ns"), &mut r.stamp.published_ns);
    c.u64(Name::Fixed("recorded_ns"), &mut r.received_ns);
    c.u64(Name::Fixed("frame"), &mut s.frame);
    c.u64(Name::Fixed("k"), &mut s.k);
    c.code(Name::Fixed("output"), &mut s.output.0, output_name);
    c.u64(Name::Fixed("write_started_ns"), &mut s.write_started_ns);
    c.u64(Name::Fixed("write_done_ns"), &mut s.write_done_ns);
    c.u64(Name::Fixed("serial_failures"), &mut s.serial_failures);
    let used = (s.channels as usize).min(shared::msg::MAX_CHANNELS);
    if c.wire() {
        for (i, ch) in s.channel[..used].iter_mut().enumerate() {
            c.u32(Name::ChannelId(i + 1), ch);
        }
    }
    for i in 0..used {
        c.f64(Name::Channel(s.channel[i]), &mut s.pulse_us[i]);
    }
    // Clipping marked per channel: 0 within the limits, else the excess (µs, signed).
    for i in 0..used {
        c.f64(Name::Excess(s.channel[i]), &mut s.excess_us[i]);
    }
}

/// An empty row of `stream` with room for `count` joints or channels.
pub fn blank(stream: Stream, count: usize) -> Record {
    let (stamp, received_ns) = (Default::default(), 0);
    match stream {
        Stream::Reference => Record::Ref(RefRow {
            stamp,
            received_ns,
            k: 0,
            t: 0.0,
            scheduled_ns: 0,
            deadline_misses: 0,
            z: [0.0; MAX_JOINTS],
            zd: [0.0; MAX_JOINTS],
            zdd: [0.0; MAX_JOINTS],
        }),
        Stream::State => Record::State(StateRow {
            stamp,
            received_ns,
            s: shared::msg::blank(),
        }),
        Stream::Command => Record::Cmd(CmdRow {
            stamp,
            received_ns,
            c: shared::msg::blank(),
        }),
        Stream::Servo => {
            let mut s: shared::msg::ServoSample = shared::msg::blank();
            s.channels = count as u32;
            Record::Servo(ServoRow {
                stamp,
                received_ns,
                s,
            })
        }
    }
}

/// Walk the row's columns (`n` joints; a servo row knows its channels).
pub fn walk(row: &mut Record, n: usize, c: &mut impl Cols) {
    match row {
        Record::Ref(r) => reference(r, n, c),
        Record::State(r) => state(r, n, c),
        Record::Cmd(r) => command(r, n, c),
        Record::Servo(r) => servo(r, c),
    }
}

/// The unit of a recorded column, by its name (every CSV of a run directory: the streams'
/// and `trajectory.csv`), as `units.json` lists it beside them.
pub fn unit(name: &str) -> &'static str {
    if name == "solve_ns" {
        return "ns (a duration)";
    }
    if name.ends_with("_ns") {
        return "ns (CLOCK_MONOTONIC)";
    }
    if name.ends_with("_us") {
        return "µs";
    }
    let stem = name.trim_end_matches(|c: char| c.is_ascii_digit());
    match stem {
        "t" => "s",
        "k" => "period",
        "q" | "z" => "rad",
        "qd" | "zd" => "rad/s",
        "zdd" => "rad/s²",
        "tau" => "N m",
        "abscissa" => "1/s",
        "riccati_residual" => "1 (relative)",
        "seq" | "command_seq" | "state_seq" | "reference_seq" | "frame" => "sequence number",
        "flags" | "source" | "output" | "cold_start" => "code (docs/messages.md)",
        "channel" => "board channel",
        "deadline_misses" | "newton_iterations" | "serial_failures" => "count",
        s if s.ends_with("_lost") || s.ends_with("_rejected") => "count",
        _ => "",
    }
}

#[cfg(test)]
mod unit_tests {
    use super::*;

    /// Records every column's name.
    struct Names(Vec<String>);
    impl Cols for Names {
        fn u64(&mut self, n: Name, _: &mut u64) {
            self.0.push(n.to_string());
        }
        fn u32(&mut self, n: Name, _: &mut u32) {
            self.0.push(n.to_string());
        }
        fn seq_or_none(&mut self, n: Name, _: &mut u64) {
            self.0.push(n.to_string());
        }
        fn f64(&mut self, n: Name, _: &mut f64) {
            self.0.push(n.to_string());
        }
        fn code(&mut self, n: Name, _: &mut u32, _: fn(u32) -> &'static str) {
            self.0.push(n.to_string());
        }
        fn wire(&self) -> bool {
            true
        }
    }

    #[test]
    fn every_column_has_a_unit() {
        for stream in [
            Stream::Reference,
            Stream::State,
            Stream::Command,
            Stream::Servo,
        ] {
            let mut row = blank(stream, 3);
            let mut names = Names(Vec::new());
            walk(&mut row, 3, &mut names);
            assert!(!names.0.is_empty());
            for n in &names.0 {
                assert!(!unit(n).is_empty(), "{stream:?}: column `{n}` has no unit");
            }
        }
        let units: Vec<&str> = ["q2", "qd1", "tau3", "t", "k", "ch12_us", "zdd1"]
            .iter()
            .map(|n| unit(n))
            .collect();
        assert_eq!(
            units,
            ["rad", "rad/s", "N m", "s", "period", "µs", "rad/s²"]
        );
    }
}
