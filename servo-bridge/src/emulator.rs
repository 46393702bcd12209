//! An emulated servo board on a pseudo-terminal: it decodes what the bridge writes (Maestro
//! compact protocol or SSC-32), answers Maestro's Get Errors and, for channels wired with a
//! feedback potentiometer, Get Position on their input, keeps every command with its
//! CLOCK_MONOTONIC time, the frame it belongs to and where the servo's horn was when it came,
//! and can drop off the line and come back (the path is a symlink that is pointed at a fresh
//! pseudo-terminal), so the bridge can be tested with no hardware. With a servo model
//! ([`crate::servo_model`]) each channel's horn lags its target and the potentiometer reads the
//! horn, quantised to 10 bits with noise; without one (ideal) the horn is on its last target.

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
use crate::servo_model::{Horn, Noise, ServoParams};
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
    /// Beside each command: the frame it belongs to (0, 1, …: a frame ends when a channel it
    /// already set is set again, or with an SSC-32 group).
    pub frames: Vec<u64>,
    /// Beside each command: where the horns of the channels it sets were when it came (µs;
    /// None before their first target).
    pub horns: Vec<Vec<(u8, Option<f64>)>>,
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

    /// As [`start`](Self::start), with the channels whose `feedback` input the board answers,
    /// its horns ideal (on their last target).
    pub fn start_wired(
        kind: BoardKind,
        link: &Path,
        wired: Vec<shared::config::servo::ChannelMap>,
    ) -> std::io::Result<Self> {
        Self::start_modelled(kind, link, wired, None)
    }

    /// As [`start_wired`](Self::start_wired), every channel's servo following `model` (None:
    /// ideal).
    pub fn start_modelled(
        kind: BoardKind,
        link: &Path,
        wired: Vec<shared::config::servo::ChannelMap>,
        model: Option<ServoParams>,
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
        let servos = Servos::new(wired, model);
        let thread = std::thread::spawn(move || {
            serve(kind, master, slave, link2, log2, stop2, online2, servos)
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

/// The board's servos: a horn per channel, the channels wired to feedback inputs, the
/// potentiometers' noise and the frame being received.
struct Servos {
    wired: Vec<shared::config::servo::ChannelMap>,
    model: Option<ServoParams>,
    horns: Vec<Horn>,
    noise: Noise,
    /// Frame index, and the channels set in it so far (a bit each).
    frame: u64,
    seen: u32,
}

impl Servos {
    fn new(wired: Vec<shared::config::servo::ChannelMap>, model: Option<ServoParams>) -> Self {
        // Ideal: no speed limit, lag, deadband, droop or noise.
        let ideal = ServoParams {
            speed_us_s: f64::INFINITY,
            lag_s: 0.0,
            deadband_us: 0.0,
            droop_us: 0.0,
            noise_counts: 0.0,
        };
        let p = model.unwrap_or(ideal);
        Servos {
            wired,
            model,
            horns: vec![Horn::new(p); 32],
            noise: Noise::new(0x5eed),
            frame: 0,
            seen: 0,
        }
    }

    /// Take a command at `now`: the frame it belongs to and where the horns it moves were.
    fn take(&mut self, c: &BoardCommand, now: u64) -> (u64, Vec<(u8, Option<f64>)>) {
        let moves: Vec<(u8, f64)> = match c {
            BoardCommand::SetTarget {
                channel,
                quarter_us,
            } => {
                vec![(*channel, *quarter_us as f64 / 4.0)]
            }
            BoardCommand::Group { moves, .. } => {
                moves.iter().map(|(ch, us)| (*ch, *us as f64)).collect()
            }
            _ => Vec::new(),
        };
        let group = matches!(c, BoardCommand::Group { .. });
        let bits = moves
            .iter()
            .fold(0u32, |b, (ch, _)| b | 1 << (*ch as u32 % 32));
        if group || self.seen & bits != 0 {
            if self.seen != 0 {
                self.frame += 1;
            }
            self.seen = 0;
        }
        self.seen |= bits;
        let frame = self.frame;
        let mut before = Vec::with_capacity(moves.len());
        for (ch, us) in moves {
            let h = &mut self.horns[ch as usize % 32];
            before.push((ch, h.position(now)));
            h.set_target(us, now);
        }
        if group {
            self.frame += 1;
            self.seen = 0;
        }
        (frame, before)
    }

    /// The reading of `input`'s potentiometer at `now`: the wired channel's horn (its neutral
    /// before any target) through its calibration line, with noise, in 0..=1023.
    fn reading(&mut self, input: u8, now: u64) -> u16 {
        let Some(c) = self
            .wired
            .iter()
            .find(|c| c.feedback.as_ref().is_some_and(|f| f.input == input))
        else {
            return 0;
        };
        let at = self.horns[c.channel as usize % 32]
            .position(now)
            .unwrap_or(c.neutral);
        let sigma = self.model.map_or(0.0, |m| m.noise_counts);
        let r = crate::mapping::line_reading(c, at).unwrap_or(0.0);
        (r + sigma * self.noise.normal()).round().clamp(0.0, 1023.0) as u16
    }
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
    mut servos: Servos,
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
                                let r = servos.reading(channel, now);
                                let _ = m.write_all(&r.to_le_bytes());
                            }
                            _ => {}
                        }
                        let (frame, horns) = servos.take(&c, now);
                        l.frames.push(frame);
                        l.horns.push(horns);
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
