//! Log lines from a periodic loop without allocating, locking or writing there (docs/architecture.md §8):
//! the loop posts a [`Notice`] (plain data: a static text and up to four values) into a bounded
//! lock-free queue allocated once at start ([`start`]), and a thread of the process formats and
//! logs it through `tracing`. A full queue drops the notice and counts it; the count is logged
//! with the next notice that fits and at [`flush`]. Outside a process (the in-process chain,
//! unit tests) nothing was started and a notice is logged at once.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

use crossbeam_queue::ArrayQueue;

use crate::check::Fault;
use crate::sdre::SdreError;

/// Notices the queue holds between two drains (a drain runs every 50 ms).
const CAPACITY: usize = 64;
const DRAIN_EVERY: Duration = Duration::from_millis(50);

/// A value a notice's text refers to, in the order of its `{}`.
#[derive(Debug, Clone, Copy)]
pub enum Arg {
    Num(f64),
    Count(u64),
    Str(&'static str),
    Fault(Fault),
    Sdre(SdreError),
    /// A short name (a finger's, a service's), truncated to 63 bytes.
    Name([u8; 63], u8),
}

impl Arg {
    /// A name as an argument, truncated at a character boundary to 63 bytes.
    pub fn name(s: &str) -> Arg {
        let mut end = s.len().min(63);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let mut b = [0u8; 63];
        b[..end].copy_from_slice(&s.as_bytes()[..end]);
        Arg::Name(b, end as u8)
    }
}

impl std::fmt::Display for Arg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Arg::Num(x) => write!(f, "{x}"),
            Arg::Count(n) => write!(f, "{n}"),
            Arg::Str(s) => f.write_str(s),
            Arg::Fault(x) => f.write_str(x.describe()),
            Arg::Sdre(e) => write!(f, "{e}"),
            Arg::Name(b, n) => f.write_str(std::str::from_utf8(&b[..*n as usize]).unwrap_or("?")),
        }
    }
}

/// One line to log: `text` with each `{}` replaced by the next argument.
#[derive(Debug, Clone, Copy)]
pub struct Notice {
    pub text: &'static str,
    pub args: [Option<Arg>; 4],
}

impl Notice {
    pub fn warn(text: &'static str, args: &[Arg]) -> Notice {
        let mut a = [None; 4];
        for (slot, v) in a.iter_mut().zip(args) {
            *slot = Some(*v);
        }
        Notice { text, args: a }
    }

    /// The text with its arguments in place (a `{}` without an argument stays as it is).
    pub fn render(&self) -> String {
        let mut out = String::with_capacity(self.text.len() + 32);
        let mut args = self.args.iter().flatten();
        let mut rest = self.text;
        while let Some(i) = rest.find("{}") {
            out.push_str(&rest[..i]);
            match args.next() {
                Some(a) => out.push_str(&a.to_string()),
                None => out.push_str("{}"),
            }
            rest = &rest[i + 2..];
        }
        out.push_str(rest);
        out
    }
}

static QUEUE: OnceLock<ArrayQueue<Notice>> = OnceLock::new();
static DROPPED: AtomicU64 = AtomicU64::new(0);

/// Allocate the queue and start the thread that logs what the loops post (once per process;
/// later calls do nothing).
pub fn start() {
    if QUEUE.set(ArrayQueue::new(CAPACITY)).is_ok() {
        let spawned = std::thread::Builder::new()
            .name("notices".into())
            .spawn(|| loop {
                std::thread::sleep(DRAIN_EVERY);
                flush();
            });
        if let Err(e) = spawned {
            tracing::warn!("cannot start the notice thread ({e}); loop notices are logged at exit");
        }
    }
}

/// Post a notice from a loop: no allocation, no lock, no write.
pub fn post(n: Notice) {
    match QUEUE.get() {
        Some(q) => {
            if q.push(n).is_err() {
                DROPPED.fetch_add(1, Ordering::Relaxed);
            }
        }
        None => log(&n),
    }
}

/// Log every notice posted so far (the thread does it every 50 ms; a process calls it once more
/// before it exits).
pub fn flush() {
    if let Some(q) = QUEUE.get() {
        while let Some(n) = q.pop() {
            log(&n);
        }
    }
    let dropped = DROPPED.swap(0, Ordering::Relaxed);
    if dropped > 0 {
        tracing::warn!("{dropped} loop notices dropped (more than {CAPACITY} within 50 ms)");
    }
}

/// Every loop notice is a warning (what a loop has to say is something going wrong).
fn log(n: &Notice) {
    tracing::warn!("{}", n.render());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_notice_renders_its_arguments_in_order() {
        let n = Notice::warn(
            "finger {}: outputs {} → {} after {} s",
            &[Arg::name("index"), Arg::Str("track"), Arg::Str("hold")],
        );
        assert_eq!(n.render(), "finger index: outputs track → hold after {} s");
        let n = Notice::warn(
            "{} rejected: {}",
            &[Arg::Count(3), Arg::Fault(Fault::Stale)],
        );
        assert_eq!(
            n.render(),
            "3 rejected: a period not after the last one used"
        );
        assert_eq!(
            Arg::name("ü".repeat(40).as_str()).to_string(),
            "ü".repeat(31)
        );
    }
}
