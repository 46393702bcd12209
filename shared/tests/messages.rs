//! `docs/messages.md` against the real layouts: every documented type name, size, alignment,
//! field offset and field size is checked with `core::mem::offset_of!` (a layout change that
//! the document does not follow fails here, and the message prints the table to paste).

use std::collections::BTreeMap;
use std::mem::{align_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use shared::msg::{CommandSample, ReferenceSample, ServoSample, Stamp, StateSample};
use shared::reference::RefPoint;

fn field_size<T, F>(_: impl Fn(&T) -> &F) -> usize {
    size_of::<F>()
}

/// (field, offset, size) of every field of a type, in declaration order.
macro_rules! layout {
    ($t:ty { $($f:ident),* $(,)? }) => {
        Layout {
            // SAFETY: type_name only returns the name given with #[type_name].
            name: unsafe { <$t as ZeroCopySend>::type_name() },
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields: vec![$((
                stringify!($f),
                core::mem::offset_of!($t, $f),
                field_size(|s: &$t| &s.$f),
            )),*],
        }
    };
}

#[derive(Debug, PartialEq)]
struct Layout {
    name: &'static str,
    size: usize,
    align: usize,
    fields: Vec<(&'static str, usize, usize)>,
}

/// Type name → (size, alignment, [(field, offset, size)]).
type Layouts = BTreeMap<String, (usize, usize, Vec<(String, usize, usize)>)>;

fn layouts() -> Vec<Layout> {
    vec![
        layout!(Stamp { seq, published_ns }),
        layout!(RefPoint { q, qd, qdd }),
        layout!(ReferenceSample {
            k,
            t,
            joints,
            points,
            scheduled_ns,
            deadline_misses,
            last_k,
            spacing,
            tf,
            z_final,
            preview
        }),
        layout!(StateSample {
            k,
            t,
            joints,
            source,
            q,
            qd,
            command_seq,
            origin_ns,
            commands_lost,
            command_received_ns,
            commands_rejected
        }),
        layout!(CommandSample {
            k,
            t,
            joints,
            flags,
            tau,
            reference_seq,
            state_seq,
            origin_ns,
            received_ns,
            abscissa,
            residual,
            solve_ns,
            cold_start,
            newton_iterations,
            deadline_misses,
            references_lost,
            states_lost,
            references_rejected,
            states_rejected
        }),
        layout!(ServoSample {
            frame,
            k,
            channels,
            output,
            channel,
            pulse_us,
            excess_us,
            write_started_ns,
            write_done_ns,
            serial_failures
        }),
    ]
}

/// The layouts `docs/messages.md` documents: per `### \`name\` (size S, alignment A)`
/// heading, the table rows `| \`field\` | offset | size | …`.
fn documented() -> Layouts {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/messages.md");
    let text = std::fs::read_to_string(path).expect("docs/messages.md");
    let mut out = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("### `") {
            let (name, tail) = rest
                .split_once('`')
                .expect("### `name` (size S, alignment A)");
            let nums: Vec<usize> = tail
                .split(|c: char| !c.is_ascii_digit())
                .filter(|s| !s.is_empty())
                .map(|s| s.parse().unwrap())
                .collect();
            out.insert(name.to_string(), (nums[0], nums[1], Vec::new()));
            current = Some(name.to_string());
        } else if let (Some(name), Some(row)) = (&current, line.strip_prefix("| `")) {
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            let field = cells[0].trim_end_matches('`').to_string();
            let (off, size) = (cells[1].parse().unwrap(), cells[2].parse().unwrap());
            out.get_mut(name).unwrap().2.push((field, off, size));
        }
    }
    out
}

/// The heading and rows of every type, as `docs/messages.md` has them (units and meanings are
/// the document's own columns after these).
fn generated() -> String {
    layouts()
        .iter()
        .map(|l| {
            let rows: Vec<String> = l
                .fields
                .iter()
                .map(|(f, o, s)| format!("| `{f}` | {o} | {s} |"))
                .collect();
            format!(
                "### `{}` (size {}, alignment {})\n{}",
                l.name,
                l.size,
                l.align,
                rows.join("\n")
            )
        })
        .collect::<Vec<_>>()
        .join("\n\n")
}

#[test]
fn the_documented_layouts_are_the_real_ones() {
    let doc = documented();
    let real: Layouts = layouts()
        .into_iter()
        .map(|l| {
            let fields = l
                .fields
                .iter()
                .map(|(f, o, s)| (f.to_string(), *o, *s))
                .collect();
            (l.name.to_string(), (l.size, l.align, fields))
        })
        .collect();
    assert!(
        doc == real,
        "docs/messages.md does not match the layouts; they are:\n\n{}",
        generated()
    );
}

#[test]
fn type_names_carry_the_layout_version() {
    for l in layouts() {
        assert!(
            l.name
                .starts_with(&format!("hand::v{}::", shared::msg::LAYOUT_VERSION)),
            "{}",
            l.name
        );
    }
}
