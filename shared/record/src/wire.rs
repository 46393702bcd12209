//! What the gateway puts on Zenoh: one sample per message, in a fixed binary layout (the
//! default) or as JSON. Both carry the columns of the stream's CSV file ([`crate::columns`]),
//! in the same order and under the same names; `docs/gateway.md` documents the bytes.
//!
//! Binary: a 24-byte header, then every column as 8 bytes, little-endian.
//!
//! | bytes | field |
//! |---|---|
//! | 0–3 | `b"hand"` |
//! | 4–5 | layout version (u16, 1) |
//! | 6 | stream: 0 reference, 1 state, 2 command, 3 servo |
//! | 7 | joints (servo: channels) |
//! | 8–11 | the gateway's decimation rate (u32, Hz; 0 = every sample) |
//! | 12–15 | reserved (0) |
//! | 16–23 | the gateway's count of samples it put on this key before this one (u64) |
//!
//! A column is a u64, an i64 (−1 for none), an f64, or a code (u64: a state's `source` 0
//! simulated, 1 estimated, 2 measured; a frame's `output` 0 track, 1 hold, 2 safe).

use serde_json::{Map, Value};
use shared::ipc::Stream;
use shared::model::MAX_JOINTS;
use shared::msg::MAX_CHANNELS;

use crate::columns::{self, Cols, Name};
use crate::rows::Record;

pub const MAGIC: [u8; 4] = *b"hand";
pub const VERSION: u16 = 1;
pub const HEADER: usize = 24;

/// A message's header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Head {
    pub stream: Stream,
    /// Joints (servo: channels).
    pub count: usize,
    /// The gateway's decimation rate (Hz; 0 = every sample).
    pub rate_hz: u32,
    /// Samples the gateway put on this key before this one.
    pub sent_before: u64,
}

/// Why a message is not a sample of the documented layout.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("{0} bytes: shorter than the {HEADER}-byte header")]
    Short(usize),
    #[error("does not start with b\"hand\" (a JSON message? `hand record --zenoh` and `hand monitor --zenoh` read the binary layout: run the gateway without --json)")]
    Magic,
    #[error("layout version {0}, this hand reads version {VERSION}")]
    Version(u16),
    #[error("stream code {0} is none of 0 (reference) to 3 (servo)")]
    Stream(u8),
    #[error("{0} joints or channels: out of range")]
    Count(usize),
    #[error("{got} bytes where the header announces {want}")]
    Length { got: usize, want: usize },
    #[error("column {0} is not a finite number")]
    NonFinite(String),
}

fn stream_code(s: Stream) -> u8 {
    match s {
        Stream::Reference => 0,
        Stream::State => 1,
        Stream::Command => 2,
        Stream::Servo => 3,
    }
}

/// The header's count: joints, or a frame's channels.
fn count_of(row: &Record, joints: usize) -> usize {
    match row {
        Record::Servo(r) => (r.s.channels as usize).min(MAX_CHANNELS),
        _ => joints,
    }
}

/// Columns as 8 little-endian bytes each.
struct Bytes<'a>(&'a mut Vec<u8>);

impl Cols for Bytes<'_> {
    fn u64(&mut self, _: Name, v: &mut u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, _: Name, v: &mut u32) {
        self.0.extend_from_slice(&u64::from(*v).to_le_bytes());
    }
    fn seq_or_none(&mut self, _: Name, v: &mut u64) {
        let s: i64 = if *v == u64::MAX { -1 } else { *v as i64 };
        self.0.extend_from_slice(&s.to_le_bytes());
    }
    fn f64(&mut self, _: Name, v: &mut f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn code(&mut self, _: Name, v: &mut u32, _: fn(u32) -> &'static str) {
        self.0.extend_from_slice(&u64::from(*v).to_le_bytes());
    }
    fn wire(&self) -> bool {
        true
    }
}

/// The binary message of `row` into `out` (cleared first).
pub fn encode(row: &Record, joints: usize, rate_hz: u32, sent_before: u64, out: &mut Vec<u8>) {
    let count = count_of(row, joints);
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.push(stream_code(row.stream()));
    out.push(count as u8);
    out.extend_from_slice(&rate_hz.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&sent_before.to_le_bytes());
    let mut r = *row;
    columns::walk(&mut r, joints, &mut Bytes(out));
}

/// Columns as a JSON object keyed by the CSV names.
struct Json(Map<String, Value>);

impl Cols for Json {
    fn u64(&mut self, name: Name, v: &mut u64) {
        self.0.insert(name.to_string(), Value::from(*v));
    }
    fn u32(&mut self, name: Name, v: &mut u32) {
        self.0.insert(name.to_string(), Value::from(*v));
    }
    fn seq_or_none(&mut self, name: Name, v: &mut u64) {
        let s: i64 = if *v == u64::MAX { -1 } else { *v as i64 };
        self.0.insert(name.to_string(), Value::from(s));
    }
    fn f64(&mut self, name: Name, v: &mut f64) {
        // Non-finite floats have no JSON number: null.
        self.0.insert(name.to_string(), Value::from(*v));
    }
    fn code(&mut self, name: Name, v: &mut u32, text: fn(u32) -> &'static str) {
        self.0.insert(name.to_string(), Value::from(text(*v)));
    }
    fn wire(&self) -> bool {
        true
    }
}

/// The JSON message of `row`: its columns, with the header's fields beside them.
pub fn encode_json(row: &Record, joints: usize, rate_hz: u32, sent_before: u64) -> Vec<u8> {
    let mut j = Json(Map::new());
    j.0.insert("stream".into(), Value::from(row.stream().name()));
    j.0.insert("rate_hz".into(), Value::from(rate_hz));
    j.0.insert("sent_before".into(), Value::from(sent_before));
    let mut r = *row;
    columns::walk(&mut r, joints, &mut j);
    serde_json::to_vec(&Value::Object(j.0)).unwrap_or_default()
}

/// Columns read back from 8-byte fields.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    /// The first float column that was not finite.
    bad: Option<Name>,
}

impl Reader<'_> {
    fn next(&mut self) -> [u8; 8] {
        let mut b = [0u8; 8];
        if let Some(s) = self.bytes.get(self.at..self.at + 8) {
            b.copy_from_slice(s);
        }
        self.at += 8;
        b
    }
}

impl Cols for Reader<'_> {
    fn u64(&mut self, _: Name, v: &mut u64) {
        *v = u64::from_le_bytes(self.next());
    }
    fn u32(&mut self, _: Name, v: &mut u32) {
        *v = u64::from_le_bytes(self.next()) as u32;
    }
    fn seq_or_none(&mut self, _: Name, v: &mut u64) {
        let s = i64::from_le_bytes(self.next());
        *v = if s < 0 { u64::MAX } else { s as u64 };
    }
    fn f64(&mut self, name: Name, v: &mut f64) {
        *v = f64::from_le_bytes(self.next());
        if !v.is_finite() && self.bad.is_none() {
            self.bad = Some(name);
        }
    }
    fn code(&mut self, _: Name, v: &mut u32, _: fn(u32) -> &'static str) {
        *v = u64::from_le_bytes(self.next()) as u32;
    }
    fn wire(&self) -> bool {
        true
    }
}

/// Decode a binary message: its header and row (the row's joint counts are set from the
/// header).
pub fn decode(bytes: &[u8]) -> Result<(Head, Record), WireError> {
    if bytes.len() < HEADER {
        return Err(WireError::Short(bytes.len()));
    }
    if bytes[0..4] != MAGIC {
        return Err(WireError::Magic);
    }
    let le = |a: usize, b: usize| {
        let mut v = [0u8; 8];
        v[..b - a].copy_from_slice(&bytes[a..b]);
        u64::from_le_bytes(v)
    };
    let version = le(4, 6) as u16;
    if version != VERSION {
        return Err(WireError::Version(version));
    }
    let stream = match bytes[6] {
        0 => Stream::Reference,
        1 => Stream::State,
        2 => Stream::Command,
        3 => Stream::Servo,
        other => return Err(WireError::Stream(other)),
    };
    let count = bytes[7] as usize;
    let max = if stream == Stream::Servo {
        MAX_CHANNELS
    } else {
        MAX_JOINTS
    };
    if count > max || (count == 0 && stream != Stream::Servo) {
        return Err(WireError::Count(count));
    }
    let head = Head {
        stream,
        count,
        rate_hz: le(8, 12) as u32,
        sent_before: le(16, 24),
    };
    let mut row = columns::blank(stream, count);
    let want = HEADER + 8 * columns_of(&mut row, count);
    if bytes.len() != want {
        return Err(WireError::Length {
            got: bytes.len(),
            want,
        });
    }
    let mut reader = Reader {
        bytes,
        at: HEADER,
        bad: None,
    };
    columns::walk(&mut row, count, &mut reader);
    if let Some(name) = reader.bad {
        return Err(WireError::NonFinite(name.to_string()));
    }
    set_joints(&mut row, count);
    Ok((head, row))
}

/// How many columns a row has on the wire.
fn columns_of(row: &mut Record, count: usize) -> usize {
    let mut b = Vec::new();
    let mut r = *row;
    columns::walk(&mut r, count, &mut Bytes(&mut b));
    b.len() / 8
}

fn set_joints(row: &mut Record, n: usize) {
    match row {
        Record::State(r) => r.s.joints = n as u32,
        Record::Cmd(r) => r.c.joints = n as u32,
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csv;
    use crate::rows::{CmdRow, RefRow, ServoRow, StateRow};
    use shared::msg::{CommandFlags, OutputState, Source, Stamp};

    fn state_row() -> StateRow {
        let mut s: shared::msg::StateSample = shared::msg::blank();
        s.k = 7;
        s.t = 0.007;
        s.joints = 2;
        s.source = Source::MEASURED;
        s.q[..2].copy_from_slice(&[0.25, -0.5]);
        s.qd[..2].copy_from_slice(&[1.5, 2.0]);
        s.command_seq = u64::MAX;
        s.origin_ns = 11;
        s.commands_lost = 3;
        s.command_received_ns = 12;
        s.commands_rejected = 4;
        StateRow {
            stamp: Stamp {
                seq: 9,
                published_ns: 13,
            },
            received_ns: 14,
            s,
        }
    }

    /// The documented bytes, built by hand: header, then each column as 8 bytes.
    #[test]
    fn a_state_is_the_documented_bytes() {
        let mut out = Vec::new();
        encode(&Record::State(state_row()), 2, 100, 41, &mut out);
        let mut want = b"hand".to_vec();
        want.extend_from_slice(&1u16.to_le_bytes());
        want.extend_from_slice(&[1, 2]);
        want.extend_from_slice(&100u32.to_le_bytes());
        want.extend_from_slice(&0u32.to_le_bytes());
        want.extend_from_slice(&41u64.to_le_bytes());
        for v in [9u64, 13, 14, 7] {
            want.extend_from_slice(&v.to_le_bytes());
        }
        want.extend_from_slice(&0.007f64.to_le_bytes());
        want.extend_from_slice(&2u64.to_le_bytes()); // source: measured
        want.extend_from_slice(&(-1i64).to_le_bytes()); // command_seq: none
        for v in [11u64, 3, 12] {
            want.extend_from_slice(&v.to_le_bytes());
        }
        for v in [0.25f64, -0.5, 1.5, 2.0] {
            want.extend_from_slice(&v.to_le_bytes());
        }
        want.extend_from_slice(&4u64.to_le_bytes()); // commands_rejected (wire only)
        assert_eq!(out, want);
        let (head, row) = decode(&out).unwrap();
        assert_eq!(
            head,
            Head {
                stream: Stream::State,
                count: 2,
                rate_hz: 100,
                sent_before: 41
            }
        );
        let Record::State(back) = row else {
            panic!("not a state")
        };
        let want = state_row();
        assert_eq!(csv::state_line(&back, 2), csv::state_line(&want, 2));
        assert_eq!(back.s.commands_rejected, 4);
        assert_eq!(back.s.joints, 2);
    }

    fn rows() -> Vec<Record> {
        let mut c: shared::msg::CommandSample = shared::msg::blank();
        c.k = 5;
        c.t = 0.005;
        c.joints = 3;
        c.flags = CommandFlags::AHEAD | CommandFlags::LATE;
        c.tau[..3].copy_from_slice(&[0.1, -0.2, 0.3]);
        c.abscissa = -3.5;
        c.references_rejected = 6;
        let mut f: shared::msg::ServoSample = shared::msg::blank();
        f.frame = 8;
        f.channels = 2;
        f.channel[..2].copy_from_slice(&[0, 5]);
        f.pulse_us[..2].copy_from_slice(&[1500.0, 1733.25]);
        f.output = OutputState::HOLD;
        let stamp = Stamp {
            seq: 2,
            published_ns: 99,
        };
        vec![
            Record::Ref(RefRow {
                stamp,
                received_ns: 100,
                k: 5,
                t: 0.005,
                scheduled_ns: 98,
                deadline_misses: 1,
                z: [0.1, 0.2, 0.3, 0.0],
                zd: [1.0, 2.0, 3.0, 0.0],
                zdd: [-1.0, -2.0, -3.0, 0.0],
            }),
            Record::Cmd(CmdRow {
                stamp,
                received_ns: 100,
                c,
            }),
            Record::Servo(ServoRow {
                stamp,
                received_ns: 100,
                s: f,
            }),
        ]
    }

    /// CSV line of a row (the columns every encoding shares).
    fn csv_of(row: &Record, n: usize) -> Vec<String> {
        let rec = match row {
            Record::Ref(r) => csv::reference_line(r, n),
            Record::State(r) => csv::state_line(r, n),
            Record::Cmd(r) => csv::command_line(r, n),
            Record::Servo(r) => csv::servo_line(r),
        };
        rec.iter().map(str::to_string).collect()
    }

    #[test]
    fn every_stream_decodes_to_the_row_it_encoded() {
        let mut out = Vec::new();
        for row in rows() {
            encode(&row, 3, 0, 0, &mut out);
            let (head, back) = decode(&out).unwrap();
            assert_eq!(head.stream, row.stream());
            assert_eq!(csv_of(&back, 3), csv_of(&row, 3));
        }
        let Record::Cmd(c) = decode(&{
            encode(&rows()[1], 3, 0, 0, &mut out);
            out.clone()
        })
        .unwrap()
        .1
        else {
            panic!("not a command")
        };
        assert_eq!(c.c.references_rejected, 6);
        assert_eq!(c.c.flags, CommandFlags::AHEAD | CommandFlags::LATE);
    }

    #[test]
    fn json_carries_the_csv_columns_by_name() {
        for row in rows().into_iter().chain([Record::State(state_row())]) {
            let n = if matches!(row, Record::State(_)) {
                2
            } else {
                3
            };
            let v: serde_json::Value =
                serde_json::from_slice(&encode_json(&row, n, 100, 7)).unwrap();
            let header = match &row {
                Record::Ref(_) => csv::reference_header(n),
                Record::State(_) => csv::state_header(n),
                Record::Cmd(_) => csv::command_header(n),
                Record::Servo(r) => csv::servo_header(r.s.used_channels()),
            };
            let line = csv_of(&row, n);
            for (name, cell) in header.iter().zip(&line) {
                let got = &v[name];
                let text = got.as_str().map(str::to_string).unwrap_or(got.to_string());
                let same = text == *cell || text.parse::<f64>().ok() == cell.parse::<f64>().ok();
                assert!(same, "{name}: JSON {text}, CSV {cell}");
            }
            assert_eq!(v["rate_hz"], 100);
            assert_eq!(v["sent_before"], 7);
            assert_eq!(v["stream"], row.stream().name());
        }
    }

    #[test]
    fn a_message_that_is_not_the_layout_is_refused() {
        let mut out = Vec::new();
        encode(&Record::State(state_row()), 2, 100, 0, &mut out);
        assert_eq!(decode(&out[..10]).unwrap_err(), WireError::Short(10));
        assert_eq!(
            decode(b"{\"k\": 1, \"t\": 0.5, \"xxxxxxxxxx\": 0}").unwrap_err(),
            WireError::Magic
        );
        let mut v = out.clone();
        v[4] = 9;
        assert_eq!(decode(&v).unwrap_err(), WireError::Version(9));
        let mut v = out.clone();
        v[6] = 7;
        assert_eq!(decode(&v).unwrap_err(), WireError::Stream(7));
        let mut v = out.clone();
        v[7] = 9;
        assert_eq!(decode(&v).unwrap_err(), WireError::Count(9));
        let mut v = out.clone();
        v.pop();
        assert!(matches!(decode(&v).unwrap_err(), WireError::Length { .. }));
    }
}

#[cfg(test)]
mod documented {
    use super::*;
    use shared::msg::Stamp;

    /// Every column's name and wire type, in order.
    struct Listed(Vec<String>);

    impl Cols for Listed {
        fn u64(&mut self, name: Name, _: &mut u64) {
            self.0.push(format!("{name} u64"));
        }
        fn u32(&mut self, name: Name, _: &mut u32) {
            self.0.push(format!("{name} u64"));
        }
        fn seq_or_none(&mut self, name: Name, _: &mut u64) {
            self.0.push(format!("{name} i64"));
        }
        fn f64(&mut self, name: Name, _: &mut f64) {
            self.0.push(format!("{name} f64"));
        }
        fn code(&mut self, name: Name, _: &mut u32, _: fn(u32) -> &'static str) {
            self.0.push(format!("{name} code"));
        }
        fn wire(&self) -> bool {
            true
        }
    }

    /// The code block after the line `<stream>:` in docs/gateway.md.
    fn block(doc: &str, stream: &str) -> Vec<String> {
        let head = format!("\n{stream}:\n\n```\n");
        let start = doc.find(&head).map(|i| i + head.len());
        let start = start.unwrap_or_else(|| panic!("docs/gateway.md has no {stream} block"));
        let end = start + doc[start..].find("```").unwrap();
        // A column is its first two words (name, type); what follows explains it.
        doc[start..end]
            .lines()
            .map(|l| l.split_whitespace().take(2).collect::<Vec<_>>().join(" "))
            .collect()
    }

    #[test]
    fn the_documented_columns_are_the_wire_columns() {
        let doc = include_str!("../../../docs/gateway.md");
        let mut servo = columns::blank(Stream::Servo, 2);
        if let Record::Servo(r) = &mut servo {
            r.s.channel[..2].copy_from_slice(&[0, 3]);
            r.stamp = Stamp::default();
        }
        for (stream, mut row) in [
            ("reference", columns::blank(Stream::Reference, 2)),
            ("state", columns::blank(Stream::State, 2)),
            ("command", columns::blank(Stream::Command, 2)),
            ("servo", servo),
        ] {
            let mut listed = Listed(Vec::new());
            columns::walk(&mut row, 2, &mut listed);
            assert_eq!(listed.0, block(doc, stream), "{stream}");
        }
    }
}
