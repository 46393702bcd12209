//! The per-stream CSV files of a process run: every sample with its stamps (`reference.csv`,
//! `state.csv`, `command.csv`, and with the servo bridge `servo.csv`), as a header and one line
//! per sample, written with the `csv` crate. Every column holds one type in every row (integers,
//! floats or names; no empty cells), so `pandas.read_csv` gives each its dtype without
//! surprises. A file cut short by a kill ends with at most one partial last line.

use csv::StringRecord;
use shared::model::MAX_JOINTS;

use crate::recorder::{CmdRow, RefRow, ServoRow, StateRow};

/// Per-joint column names `p1 … pn`.
fn cols(p: &'static str, n: usize) -> impl Iterator<Item = String> {
    (1..=n).map(move |j| format!("{p}{j}"))
}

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

/// A CSV header: the fixed columns, then the per-joint or per-channel ones.
fn header(fixed: &[&str], more: impl IntoIterator<Item = String>) -> StringRecord {
    fixed.iter().map(|s| s.to_string()).chain(more).collect()
}

/// `reference.csv`: z(t_k) with its rates, the schedule and the generator's misses.
pub fn reference_header(n: usize) -> StringRecord {
    header(
        &[
            "seq",
            "published_ns",
            "recorded_ns",
            "k",
            "t",
            "scheduled_ns",
            "deadline_misses",
        ],
        cols("z", n).chain(cols("zd", n)).chain(cols("zdd", n)),
    )
}

pub fn reference_line(r: &RefRow, n: usize) -> StringRecord {
    let mut s = join(&[
        &r.stamp.seq,
        &r.stamp.published_ns,
        &r.received_ns,
        &r.k,
        &r.t,
        &r.scheduled_ns,
        &r.deadline_misses,
    ]);
    for v in [&r.z, &r.zd, &r.zdd] {
        floats(&mut s, &v[..n]);
    }
    s
}

/// `state.csv`: x(t_k), where it comes from (`simulated`, `estimated`, `measured`) and what
/// command it answers (-1 for x(0) and a state sent again).
pub fn state_header(n: usize) -> StringRecord {
    header(
        &[
            "seq",
            "published_ns",
            "recorded_ns",
            "k",
            "t",
            "source",
            "command_seq",
            "origin_ns",
            "commands_lost",
            "command_received_ns",
        ],
        cols("q", n).chain(cols("qd", n)),
    )
}

pub fn state_line(r: &StateRow, n: usize) -> StringRecord {
    let s = &r.s;
    // -1: no command (the initial state, or a state sent again), so the column stays integer.
    let cmd_seq = if s.command_seq == u64::MAX {
        -1
    } else {
        s.command_seq as i64
    };
    let mut line = join(&[
        &r.stamp.seq,
        &r.stamp.published_ns,
        &r.received_ns,
        &s.k,
        &s.t,
        &s.source.name(),
        &cmd_seq,
        &s.origin_ns,
        &s.commands_lost,
        &s.command_received_ns,
    ]);
    floats(&mut line, &s.q[..n]);
    floats(&mut line, &s.qd[..n]);
    line
}

/// `command.csv`: the torques with what they answer and the step's diagnostics.
pub fn command_header(n: usize) -> StringRecord {
    header(
        &[
            "seq",
            "published_ns",
            "recorded_ns",
            "k",
            "t",
            "flags",
            "reference_seq",
            "state_seq",
            "origin_ns",
            "controller_received_ns",
            "abscissa",
            "riccati_residual",
            "solve_ns",
            "cold_start",
            "newton_iterations",
            "deadline_misses",
            "references_lost",
            "states_lost",
        ],
        cols("tau", n),
    )
}

pub fn command_line(r: &CmdRow, n: usize) -> StringRecord {
    let c = &r.c;
    let mut line = join(&[
        &r.stamp.seq,
        &r.stamp.published_ns,
        &r.received_ns,
        &c.k,
        &c.t,
        &c.flags,
        &c.reference_seq,
        &c.state_seq,
        &c.origin_ns,
        &c.received_ns,
        &c.abscissa,
        &c.residual,
        &c.solve_ns,
        &c.cold_start,
        &c.newton_iterations,
        &c.deadline_misses,
        &c.references_lost,
        &c.states_lost,
    ]);
    floats(&mut line, &c.tau[..n]);
    line
}

/// `servo.csv`: one row per frame the bridge wrote, with the pulse of every channel.
pub fn servo_header(channels: &[u32]) -> StringRecord {
    header(
        &[
            "seq",
            "published_ns",
            "recorded_ns",
            "frame",
            "k",
            "output",
            "write_started_ns",
            "write_done_ns",
            "serial_failures",
        ],
        channels.iter().map(|c| format!("ch{c}_us")),
    )
}

pub fn servo_line(r: &ServoRow) -> StringRecord {
    let s = &r.s;
    let mut line = join(&[
        &r.stamp.seq,
        &r.stamp.published_ns,
        &r.received_ns,
        &s.frame,
        &s.k,
        &s.output.name(),
        &s.write_started_ns,
        &s.write_done_ns,
        &s.serial_failures,
    ]);
    floats(&mut line, s.used_pulses());
    line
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
