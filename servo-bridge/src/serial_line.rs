//! The servo bridge's serial side on its own thread, so that the bridge's periodic loop never
//! blocks on the port: a write and flush (tcdrain) lasts as long as the bytes take on the wire
//! (about 0.7 ms for a two-channel Maestro frame at 115200 baud), Get Errors waits for its answer,
//! and a failing port is reopened with backoff. The loop posts frames into a wait-free ring
//! (rtrb, sized at start) and takes back what was written; the thread writes the newest frame
//! posted and reports any it skipped as not written.

use std::thread::JoinHandle;
use std::time::Duration;

use rtrb::{Consumer, Producer, RingBuffer};

use crate::board::Board;
use shared::clock::monotonic_ns;
use shared::msg::MAX_CHANNELS;

use shared::process::LoopGuard;

/// One frame for the board: `(channel, µs)` per channel, 0 µs releasing the channel.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub frame: u64,
    /// Period of the twin's state the pulses come from, and one of `msg::output`.
    pub k: u64,
    pub output: shared::msg::OutputState,
    pub channels: usize,
    pub pulses: [(u8, f64); MAX_CHANNELS],
    /// Per channel, how far the asked pulse lay past its limits (µs; see
    /// [`crate::mapping::excess`]), 0 within them and in safe frames.
    pub excess_us: [f64; MAX_CHANNELS],
    pub frame_ms: u32,
}

impl Frame {
    pub fn pulses(&self) -> &[(u8, f64)] {
        &self.pulses[..self.channels.min(MAX_CHANNELS)]
    }
}

/// What became of a frame: the CLOCK_MONOTONIC ns around its write and flush when it reached
/// the port (None: the port was down, or a newer frame superseded it), serial failures so far.
#[derive(Debug, Clone, Copy)]
pub struct Written {
    pub frame: Frame,
    pub stamps: Option<(u64, u64)>,
    pub failures: u64,
    /// Get Position of the feedback inputs right after the frame, in the order of
    /// `Line::inputs` (None: no feedback, or no answer).
    pub readings: Option<[u16; MAX_CHANNELS]>,
}

/// Frames in flight between the loop and the thread (more than a servo frame period of backlog
/// is superseded anyway).
const RING: usize = 16;

/// The thread's handle: post frames, take results, finish.
pub struct SerialLine {
    frames: Option<Producer<Frame>>,
    results: Consumer<Written>,
    thread: Option<JoinHandle<Line>>,
    /// Frames the ring had no room for.
    pub dropped: u64,
    /// Frames taken back that never reached the board (port down, or superseded).
    pub not_written: u64,
}

impl SerialLine {
    /// Start the thread on an open line (it inherits the process's scheduling).
    pub fn start(line: Line) -> std::io::Result<Self> {
        let (frames, from_loop) = RingBuffer::<Frame>::new(RING);
        let (to_loop, results) = RingBuffer::<Written>::new(4 * RING);
        let thread = std::thread::Builder::new()
            .name("servo-serial".into())
            .spawn(move || serve(line, from_loop, to_loop))?;
        Ok(SerialLine {
            frames: Some(frames),
            results,
            thread: Some(thread),
            dropped: 0,
            not_written: 0,
        })
    }

    /// Hand a frame to the thread (wait-free; counted in `dropped` when the ring is full).
    pub fn post(&mut self, f: Frame) {
        if let Some(p) = self.frames.as_mut() {
            if p.push(f).is_err() {
                self.dropped += 1;
            }
        }
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
    }

    /// The next frame the thread is done with, if any.
    pub fn take(&mut self) -> Option<Written> {
        let w = self.results.pop().ok()?;
        if w.stamps.is_none() {
            self.not_written += 1;
        }
        Some(w)
    }

    /// Let the thread write what is posted, wait for it and give back the line (for the final
    /// report); the results stay to be taken.
    pub fn finish(&mut self) -> Option<Line> {
        self.frames = None;
        let t = self.thread.take()?;
        t.thread().unpark();
        t.join().ok()
    }
}

/// The thread: write the newest frame posted, report every frame, ask Get Errors once a second,
/// until the loop has let go and nothing is left.
fn serve(mut line: Line, mut frames: Consumer<Frame>, mut results: Producer<Written>) -> Line {
    let _steady = LoopGuard::enter();
    let mut next_error_check = monotonic_ns() + 1_000_000_000;
    loop {
        let mut newest = None;
        while let Ok(f) = frames.pop() {
            if let Some(old) = newest.replace(f) {
                // Superseded before it reached the wire.
                let _ = results.push(Written {
                    frame: old,
                    stamps: None,
                    failures: line.failures,
                    readings: None,
                });
            }
        }
        match newest {
            Some(f) => {
                let stamps = line.write(f.pulses(), f.frame_ms, monotonic_ns());
                let readings = if stamps.is_some() {
                    line.read_inputs()
                } else {
                    None
                };
                let _ = results.push(Written {
                    frame: f,
                    stamps,
                    failures: line.failures,
                    readings,
                });
            }
            None if frames.is_abandoned() => {
                // Gone for good (rtrb's documented fence); take what it posted before leaving.
                std::sync::atomic::fence(std::sync::atomic::Ordering::Acquire);
                if frames.is_empty() {
                    return line;
                }
            }
            None => {
                let now = monotonic_ns();
                if now >= next_error_check {
                    next_error_check = now + 1_000_000_000;
                    line.check_errors();
                }
                std::thread::park_timeout(Duration::from_millis(10));
            }
        }
    }
}

/// The serial side: the board when it is up, the retry schedule when it is not.
pub struct Line {
    path: String,
    channels: Vec<shared::config::servo::ChannelMap>,
    /// The error bits last reported (reported again only when they change).
    errors: crate::protocol::MaestroErrors,
    /// Speed/acceleration to be sent again (after a reconnection).
    needs_config: bool,
    kind: shared::config::servo::BoardKind,
    baud: u32,
    /// Maestro Set Multiple Targets for consecutive channels (kept across reconnections).
    multiple_targets: bool,
    board: Option<Board>,
    retry_at: u64,
    backoff_ns: u64,
    pub failures: u64,
    /// Maestro input channels read for feedback after every frame (empty: none).
    inputs: Vec<u8>,
    /// The board has failed to answer Get Position (reported once).
    silent_inputs: bool,
}

impl Line {
    /// The line to the board of `servo` on `path`, open (`board`) or to be opened; `errors`
    /// the board's error bits already reported; `inputs` the feedback inputs to read.
    pub fn new(
        servo: &shared::config::ServoSettings,
        path: &str,
        board: Option<Board>,
        errors: crate::protocol::MaestroErrors,
        inputs: Vec<u8>,
    ) -> Self {
        Line {
            path: path.to_string(),
            channels: servo.channels.clone(),
            errors,
            needs_config: false,
            kind: servo.board,
            baud: servo.baud,
            multiple_targets: servo.multiple_targets,
            board,
            retry_at: 0,
            backoff_ns: 100_000_000,
            failures: 0,
            inputs,
            silent_inputs: false,
        }
    }

    /// Get Position of the feedback inputs; a board that does not answer is reported once and
    /// a port error is a serial failure like a failed write.
    fn read_inputs(&mut self) -> Option<[u16; MAX_CHANNELS]> {
        if self.inputs.is_empty() {
            return None;
        }
        let b = self.board.as_mut()?;
        let mut out = [0u16; MAX_CHANNELS];
        match b.positions(&self.inputs, &mut out) {
            Ok(true) => {
                if self.silent_inputs {
                    self.silent_inputs = false;
                    tracing::info!("{}: feedback inputs answer again", self.path);
                }
                Some(out)
            }
            Ok(false) => {
                if !self.silent_inputs {
                    self.silent_inputs = true;
                    tracing::warn!(
                        "{}: no answer to Get Position on the feedback inputs; the state stays estimated",
                        self.path
                    );
                }
                None
            }
            Err(e) => {
                self.fail("while reading feedback", &e);
                None
            }
        }
    }

    /// Ask the board for its error bits (Maestro) and report a change; an answer that is no
    /// answer (garbage on the line) or a port error is a serial fault like a failed write.
    fn check_errors(&mut self) {
        let Some(b) = self.board.as_mut() else {
            return;
        };
        match b.errors() {
            Ok(Some(errs)) if errs != self.errors => {
                if errs.is_empty() {
                    tracing::info!("{}: board errors cleared", self.path);
                } else {
                    tracing::warn!("{}: board reports errors: {errs}", self.path);
                }
                self.errors = errs;
            }
            Ok(_) => {}
            Err(e) => self.fail("while asking for the board's errors", &e),
        }
    }

    /// A serial fault: counted, reported once per outage, the port closed and retried with
    /// backoff while the outputs stay safe.
    fn fail(&mut self, doing: &str, e: &std::io::Error) {
        self.failures += 1;
        tracing::warn!(
            "serial port {} failed ({e}) {doing}; outputs held safe, retrying with backoff",
            self.path
        );
        self.board = None;
        self.retry_at = monotonic_ns() + self.backoff_ns;
    }

    /// Write one frame; the CLOCK_MONOTONIC ns around the write when it reached the port.
    fn write(&mut self, pulses: &[(u8, f64)], frame_ms: u32, now: u64) -> Option<(u64, u64)> {
        if self.board.is_none() && now >= self.retry_at {
            let opened = Board::open(self.kind, &self.path, self.baud)
                .map(|b| b.with_multiple_targets(self.multiple_targets));
            match opened {
                Ok(b) => {
                    tracing::info!("serial port {} is back", self.path);
                    // Settings follow the first frame that gets through.
                    self.needs_config = true;
                    self.board = Some(b);
                    self.backoff_ns = 100_000_000;
                }
                Err(_) => {
                    self.retry_at = now + self.backoff_ns;
                    self.backoff_ns = (self.backoff_ns * 2).min(2_000_000_000);
                }
            }
        }
        let b = self.board.as_mut()?;
        let started = monotonic_ns();
        let r = b.write_frame(pulses, frame_ms);
        let done = monotonic_ns();
        let r = r.and_then(|()| {
            if self.needs_config {
                self.needs_config = false;
                b.configure(&self.channels)?;
            }
            Ok(())
        });
        match r {
            Ok(()) => Some((started, done)),
            Err(e) => {
                // Reported once per outage: the port is closed until it reopens.
                self.fail("while writing a frame", &e);
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::emulator::EmulatedBoard;
    use shared::config::servo::BoardKind;

    fn frame(i: u64, us: f64) -> Frame {
        let mut pulses = [(0u8, 0.0); MAX_CHANNELS];
        pulses[0] = (0, us);
        Frame {
            frame: i,
            k: i,
            output: shared::msg::OutputState::TRACK,
            channels: 1,
            pulses,
            excess_us: [0.0; MAX_CHANNELS],
            frame_ms: 20,
        }
    }

    fn line(board: Option<Board>, path: &str) -> Line {
        let cfg = shared::config::parse(
            "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\n",
            std::path::Path::new("t.toml"),
            "t",
        )
        .unwrap();
        let mut l = Line::new(&cfg.servo, path, board, Default::default(), Vec::new());
        // A port that is down stays down.
        l.retry_at = u64::MAX;
        l
    }

    fn results(s: &mut SerialLine) -> Vec<Written> {
        std::iter::from_fn(|| s.take()).collect()
    }

    #[test]
    fn every_frame_is_reported_once_in_order_and_the_last_reaches_the_board() {
        let dir = std::env::temp_dir().join(format!("hand-serial-line-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let link = dir.join("board.tty");
        let emu = EmulatedBoard::start(BoardKind::Maestro, &link).unwrap();
        let path = link.display().to_string();
        let board = Board::open(BoardKind::Maestro, &path, 115_200).unwrap();
        let mut s = SerialLine::start(line(Some(board), &path)).unwrap();
        for i in 0..5 {
            s.post(frame(i, 1500.0 + i as f64));
        }
        let back = s.finish().expect("the thread gives the line back");
        assert_eq!(back.failures, 0);
        let r = results(&mut s);
        let order: Vec<u64> = r.iter().map(|w| w.frame.frame).collect();
        assert_eq!(order, [0, 1, 2, 3, 4], "each frame once, in order");
        let last = r.last().unwrap();
        let (a, b) = last.stamps.expect("the last frame posted is written");
        assert!(b >= a);
        // What reached the board: the last frame's pulse, whatever was superseded before it.
        let deadline = std::time::Instant::now() + Duration::from_secs(5);
        while emu.snapshot().last_pulse(0) != Some(1504.0) {
            assert!(
                std::time::Instant::now() < deadline,
                "the board never saw 1504 µs"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        drop(emu);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn with_the_port_down_nothing_is_written_and_everything_reported() {
        let mut s = SerialLine::start(line(None, "/dev/nonexistent-hand-port")).unwrap();
        for i in 0..3 {
            s.post(frame(i, 1500.0));
        }
        s.finish().unwrap();
        let r = results(&mut s);
        assert_eq!(r.len(), 3);
        assert!(r.iter().all(|w| w.stamps.is_none()));
    }
}
