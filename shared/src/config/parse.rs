//! Every parse problem of a configuration file at once: unknown keys, bad enum values, type
//! errors and TOML syntax errors, one per key with its line and column. A TOML deserializer
//! stops at its first error, so the text is parsed again with the faulty entry blanked out (its
//! lines turned into spaces, so every offset stays the original's) until it parses or going on
//! could only report problems of the blanking's own making.

use super::problems::Problem;
use super::ConfigFile;

/// The most problems one file reports (a file of garbage stops there).
const MAX_PROBLEMS: usize = 50;

/// Longest message a parse error repeats of the input (a deeply nested value echoes itself).
const MESSAGE_MAX: usize = 2000;

/// What parsing found: the problems, and the document once the faulty entries were left out
/// (so its sections can still be checked), when it could be parsed at all.
pub struct Parsed {
    pub problems: Vec<Problem>,
    pub file: Option<ConfigFile>,
}

/// Parse `text`, collecting every problem (see the module's documentation).
pub fn parse_all(original: &str) -> Parsed {
    let mut text = original.to_string();
    let mut problems = Vec::new();
    loop {
        let err = match toml::from_str::<ConfigFile>(&text) {
            Ok(file) => {
                return Parsed {
                    problems,
                    file: Some(file),
                }
            }
            Err(e) => e,
        };
        // A required key left out with a faulty entry is not a problem of the file's own.
        if !problems.is_empty() && err.message().starts_with("missing field") {
            break;
        }
        let at = err.span().map(|s| s.start.min(original.len()));
        problems.push(problem(original, at, err.message()));
        let Some(span) = err.span() else { break };
        if problems.len() >= MAX_PROBLEMS {
            break;
        }
        let next = blank(&text, span.start, span.end);
        // Going on must not make a problem of its own: what follows is parsed only when the
        // rest is valid TOML.
        if next == text || toml::from_str::<toml::Table>(&next).is_err() {
            break;
        }
        text = next;
    }
    Parsed {
        problems,
        file: None,
    }
}

/// One problem at byte `at` of `text`: keyed by the TOML key the line holds (within its table)
/// and the line and column.
fn problem(text: &str, at: Option<usize>, message: &str) -> Problem {
    let mut message = message.trim_end().replace('\n', " ");
    if message.len() > MESSAGE_MAX {
        let cut = (0..=MESSAGE_MAX)
            .rev()
            .find(|i| message.is_char_boundary(*i))
            .unwrap_or(0);
        message.truncate(cut);
        message += " …";
    }
    let Some(at) = at else {
        return Problem {
            key: "(file)".into(),
            message,
        };
    };
    let at = (0..=at)
        .rev()
        .find(|i| text.is_char_boundary(*i))
        .unwrap_or(0);
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let line = text[..at].matches('\n').count() + 1;
    let column = text[line_start..at].chars().count() + 1;
    let place = format!("line {line}, column {column}");
    let key = match key_at(text, line_start) {
        Some(k) => format!("{k} ({place})"),
        None => place,
    };
    Problem { key, message }
}

/// The dotted key of the entry on the line starting at `line_start`: its table's name and the
/// key before `=` (a table header: its name).
fn key_at(text: &str, line_start: usize) -> Option<String> {
    let line = text[line_start..].lines().next().unwrap_or("").trim();
    if let Some(h) = header(line) {
        return Some(h);
    }
    let key = line.split('=').next()?.trim();
    if key.is_empty() || line == key {
        return None;
    }
    let table = text[..line_start]
        .lines()
        .rev()
        .find_map(|l| header(l.trim()));
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key.to_string(),
    })
}

/// The name of a table header line (`[a.b]` or `[[a.b]]`).
fn header(line: &str) -> Option<String> {
    let inner = line.strip_prefix('[')?;
    let end = inner.find(']')?;
    let name = inner[..end].trim_start_matches('[').trim();
    (!name.is_empty() && !name.contains('=')).then(|| name.to_string())
}

/// `text` with the lines of `start..end` blanked (a table header: its whole table, up to the
/// next header), every byte but the newlines a space.
fn blank(text: &str, start: usize, end: usize) -> String {
    let start = start.min(text.len());
    let end = end.max(start + 1).min(text.len());
    let from = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let mut to = text[end..].find('\n').map_or(text.len(), |i| end + i);
    if header(text[from..to].trim()).is_some() {
        // The table's entries go with it: they would land in the table before.
        let mut at = to;
        while at < text.len() {
            let line_end = text[at + 1..].find('\n').map_or(text.len(), |i| at + 1 + i);
            if header(text[at + 1..line_end].trim()).is_some() {
                break;
            }
            at = line_end;
        }
        to = at;
    }
    let mut out = String::with_capacity(text.len());
    out.push_str(&text[..from]);
    out.extend(text[from..to].chars().flat_map(|c| match c {
        '\n' => vec!['\n'],
        c => vec![' '; c.len_utf8()],
    }));
    out.push_str(&text[to..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blanking_keeps_every_offset_and_takes_a_table_whole() {
        let t = "a = 1\n[run]\nperiod = \"x\"\nduration = 2\n[ipc]\nwake = \"y\"\n";
        let at = t.find("\"x\"").unwrap();
        let b = blank(t, at, at + 3);
        assert_eq!(b.len(), t.len());
        assert_eq!(
            b,
            "a = 1\n[run]\n            \nduration = 2\n[ipc]\nwake = \"y\"\n"
        );
        let at = t.find("run").unwrap();
        let b = blank(t, at, at + 3);
        assert_eq!(
            b,
            "a = 1\n     \n            \n            \n[ipc]\nwake = \"y\"\n"
        );
        assert_eq!(key_at(t, t.find("period").unwrap()).unwrap(), "run.period");
        assert_eq!(key_at(t, t.find("[ipc]").unwrap()).unwrap(), "ipc");
        assert_eq!(key_at(t, 0).unwrap(), "a");
    }

    #[test]
    fn every_fault_is_reported_with_its_line() {
        let t = "[finger]\npreset = \"thumb\"\ncolour = 1\n[reference]\nkind = \"sine\"\n[run]\n\
                 period = \"fast\"\n[ipc]\nwake = \"sometimes\"\n[controler]\nq = 1\n";
        let p = parse_all(t);
        let keys: Vec<&str> = p.problems.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "finger.colour (line 3, column 1)",
                "run.period (line 7, column 10)",
                "ipc.wake (line 9, column 8)",
                "controler (line 10, column 2)",
            ],
            "{:?}",
            p.problems
        );
        assert!(p.file.is_some(), "the rest parses");
        // A syntax error, then a bad value after it.
        let p = parse_all("[run]\nperiod = 0.001.\n[ipc]\nwake = \"x\"\n");
        assert_eq!(p.problems.len(), 2, "{:?}", p.problems);
        assert!(p.problems[0].key.contains("line 2"), "{:?}", p.problems);
    }
}
