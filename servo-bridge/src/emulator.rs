//! An emulated servo board on a pseudo-terminal: it decodes what the bridge writes (Maestro
//! compact protocol or SSC-32), answers Maestro's Get Errors and, for channels wired with a
//! feedback potentiometer, Get Position on their input (the servo taken to sit at its last
//! target), keeps every command with its
//! CLOCK_MONOTONIC time, and can drop off the line and come back (the path is a symlink that is
//! pointed at a fresh pseudo-terminal), so the bridge can be tested with no hardware.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use nix::fcntl::{fcntl, FcntlArg, FdFlag, OFlag};
use nix::sys::termios;

use crate::protocol::{ssc32_parse, BoardCommand, MaestroDecoder};
use shared::clock::monotonic_ns;

pub use shared::config::servo::BoardKind;

/// What the board received, in order.
#[derive(Debug, Clone, Default)]
pub struct BoardLog {
    pub commands: Vec<(u64, BoardCommand)>,
    /// Bytes that were not a valid command.
    pub garbage: usize,
    /// Maestro Set Multiple Targets commands among them (each logged as its Set Targets).
    pub multiple_targets: u64,
}

impl BoardLog {
    /// The last pulse (µs; 0 = released) of a channel.
    pub fn last_pulse(&self, channel: u8) -> Option<f64> {
        self.commands
            .iter()
            .rev()
            .find_map(|(_, c)| pulse_of(c, channel))
    }
}

/// The pulse a command sets on a channel (µs; 0 = released).
pub fn pulse_of(c: &BoardCommand, channel: u8) -> Option<f64> {
    match c {
        BoardCommand::SetTarget {
            channel: ch,
            quarter_us,
        } if *ch == channel => Some(*quarter_us as f64 / 4.0),
        BoardCommand::Group { moves, .. } => moves
            .iter()
            .find(|(ch, _)| *ch == channel)
            .map(|(_, us)| *us as f64),
        _ => None,
    }
}

fn openpty() -> std::io::Result<(File, PathBuf, File)> {
    let pty = nix::pty::openpty(None, None)?;
    // Not inherited by the processes we start (the bridge): a child holding the master would keep
    // the line up after the board has dropped off it.
    for fd in [&pty.master, &pty.slave] {
        fcntl(fd, FcntlArg::F_SETFD(FdFlag::FD_CLOEXEC))?;
    }
    let (m, s) = (File::from(pty.master), File::from(pty.slave));
    // Raw mode on the slave side, as a serial line.
    let mut t = termios::tcgetattr(&s)?;
    termios::cfmakeraw(&mut t);
    termios::tcsetattr(&s, termios::SetArg::TCSANOW, &t)?;
    let path = std::fs::read_link(format!("/proc/self/fd/{}", s.as_raw_fd()))?;
    Ok((m, path, s))
}

/// A running emulated board.
pub struct EmulatedBoard {
    pub link: PathBuf,
    pub log: Arc<Mutex<BoardLog>>,
    stop: Arc<AtomicBool>,
    online: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl EmulatedBoard {
    /// Start a board of `kind` reachable at the symlink `link`.
    pub fn start(kind: BoardKind, link: &Path) -> std::io::Result<Self> {
        Self::start_wired(kind, link, Vec::new())
    }

    /// As [`start`](Self::start), with the channels whose `feedback` input the board answers.
    pub fn start_wired(
        kind: BoardKind,
        link: &Path,
        wired: Vec<shared::config::servo::ChannelMap>,
    ) -> std::io::Result<Self> {
        let log = Arc::new(Mutex::new(BoardLog::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let online = Arc::new(AtomicBool::new(true));
        claim_link(link)?;
        let (master, slave_path, slave) = openpty()?;
        std::os::unix::fs::symlink(&slave_path, link)?;
        let (log2, stop2, online2, link2) = (
            log.clone(),
            stop.clone(),
            online.clone(),
            link.to_path_buf(),
        );
        let thread = std::thread::spawn(move || {
            serve(kind, master, slave, link2, log2, stop2, online2, wired)
        });
        Ok(EmulatedBoard {
            link: link.to_path_buf(),
            log,
            stop,
            online,
            thread: Some(thread),
        })
    }

    /// Drop off the line (the pseudo-terminal is closed) or come back on a fresh one.
    pub fn set_online(&self, on: bool) {
        self.online.store(on, Ordering::SeqCst);
    }

    pub fn snapshot(&self) -> BoardLog {
        self.log.lock().map(|l| l.clone()).unwrap_or_default()
    }
}

impl Drop for EmulatedBoard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        release_link(&self.link);
    }
}

/// Whether `target` is a pseudo-terminal's path (what the board's links point at).
fn is_pty_path(target: &Path) -> bool {
    target.starts_with("/dev/pts/")
}

/// Make `link` free for the board's symlink without deleting anything the board did not make:
/// nothing there, or a symlink to a pseudo-terminal (a board's own, left by a killed one), is
/// taken; anything else (a file, a directory, another symlink) is refused with
/// `AlreadyExists`. The symlink is then created with `symlink(2)`, which never replaces.
pub fn claim_link(link: &Path) -> std::io::Result<()> {
    let meta = match std::fs::symlink_metadata(link) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        r => r?,
    };
    let own =
        meta.file_type().is_symlink() && std::fs::read_link(link).is_ok_and(|t| is_pty_path(&t));
    if !own {
        return Err(std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            format!(
                "{} exists and is not an emulated board's link to a pseudo-terminal; \
                 it is left as it is: choose another path (e.g. /tmp/board.tty) or remove it",
                link.display()
            ),
        ));
    }
    std::fs::remove_file(link)
}

/// Remove `link` if it is still a symlink to a pseudo-terminal (never a file put there since).
fn release_link(link: &Path) {
    if std::fs::read_link(link).is_ok_and(|t| is_pty_path(&t)) {
        let _ = std::fs::remove_file(link);
    }
}

fn set_nonblocking(f: &File) {
    let flags = fcntl(f, FcntlArg::F_GETFL).map(OFlag::from_bits_truncate);
    if let Ok(fl) = flags {
        let _ = fcntl(f, FcntlArg::F_SETFL(fl | OFlag::O_NONBLOCK));
    }
}

/// The reading of `input`'s potentiometer: the wired channel's last target (µs, not released),
/// its neutral before any.
fn reading(log: &BoardLog, wired: &[shared::config::servo::ChannelMap], input: u8) -> u16 {
    wired
        .iter()
        .find(|c| c.feedback.as_ref().is_some_and(|f| f.input == input))
        .and_then(|c| {
            let p = log
                .commands
                .iter()
                .rev()
                .find_map(|(_, cmd)| pulse_of(cmd, c.channel).filter(|p| *p > 0.0))
                .unwrap_or(c.neutral);
            crate::mapping::reading_of_pulse(c, p)
        })
        .map_or(0, |r| r as u16)
}

/// The commands in `bytes` (a Maestro's binary stream, or SSC-32 lines ended by `\r`) and the
/// count of bytes that were none.
fn decode(
    kind: BoardKind,
    maestro: &mut MaestroDecoder,
    line: &mut String,
    bytes: &[u8],
) -> (Vec<BoardCommand>, usize) {
    match kind {
        BoardKind::Maestro => {
            let (c, j) = maestro.feed(bytes);
            (c, j.len())
        }
        BoardKind::Ssc32 => {
            let (mut cmds, mut junk) = (Vec::new(), 0);
            for &b in bytes {
                line.push(b as char);
                if b == b'\r' {
                    match ssc32_parse(line) {
                        Some(c) => cmds.push(c),
                        None => junk += line.len(),
                    }
                    line.clear();
                }
            }
            (cmds, junk)
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn serve(
    kind: BoardKind,
    master: File,
    slave: File,
    link: PathBuf,
    log: Arc<Mutex<BoardLog>>,
    stop: Arc<AtomicBool>,
    online: Arc<AtomicBool>,
    wired: Vec<shared::config::servo::ChannelMap>,
) {
    let mut master = Some(master);
    let mut _slave = Some(slave);
    if let Some(m) = &master {
        set_nonblocking(m);
    }
    let mut maestro = MaestroDecoder::default();
    let mut line = String::new();
    let mut buf = [0u8; 512];
    while !stop.load(Ordering::SeqCst) {
        if !online.load(Ordering::SeqCst) {
            if master.is_some() {
                master = None; // closing the master hangs up the line
                _slave = None;
                release_link(&link);
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
            continue;
        }
        if master.is_none() {
            if let Ok((m, p, s)) = openpty() {
                set_nonblocking(&m);
                let _ = std::os::unix::fs::symlink(&p, &link);
                master = Some(m);
                _slave = Some(s);
            }
        }
        let Some(m) = master.as_mut() else { continue };
        match m.read(&mut buf) {
            Ok(0) => std::thread::sleep(std::time::Duration::from_millis(1)),
            Ok(n) => {
                let now = monotonic_ns();
                let (cmds, junk) = decode(kind, &mut maestro, &mut line, &buf[..n]);
                if let Ok(mut l) = log.lock() {
                    l.garbage += junk;
                    l.multiple_targets = maestro.multiple_targets;
                    // Answers in order, each seeing the targets sent before it.
                    for c in cmds {
                        match c {
                            BoardCommand::GetErrors => {
                                let _ = m.write_all(&[0, 0]);
                            }
                            BoardCommand::GetPosition { channel } => {
                                let r = reading(&l, &wired, channel);
                                let _ = m.write_all(&r.to_le_bytes());
                            }
                            _ => {}
                        }
                        l.commands.push((now, c));
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(std::time::Duration::from_micros(500))
            }
            Err(_) => std::thread::sleep(std::time::Duration::from_millis(1)),
        }
    }
}
