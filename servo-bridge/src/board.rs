//! A servo board on a serial port: frames of pulses in the board's protocol, Maestro's Get
//! Errors, and the safe outputs (hold, park, release).

use std::io::{Read, Write};
use std::time::Duration;

use crate::protocol::{
    maestro_set_multiple_targets_into, maestro_set_target, ssc32_group_into, MaestroErrors,
    MAESTRO_GET_ERRORS,
};
use shared::config::servo::BoardKind;

/// An open board.
pub struct Board {
    kind: BoardKind,
    port: Box<dyn serialport::SerialPort>,
    buf: Vec<u8>,
    /// Maestro: runs of consecutive channels as one Set Multiple Targets.
    multiple_targets: bool,
}

impl Board {
    pub fn open(kind: BoardKind, path: &str, baud: u32) -> Result<Self, serialport::Error> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(50))
            .open()?;
        Ok(Board {
            kind,
            port,
            // Room for a frame of every channel: frames never allocate.
            buf: Vec::with_capacity(16 * shared::msg::MAX_CHANNELS + 16),
            multiple_targets: false,
        })
    }

    /// Send runs of consecutive channels as one Maestro Set Multiple Targets (`servo.
    /// multiple_targets`: the Mini Maestro 12, 18 and 24 know it, the Micro Maestro does not).
    pub fn with_multiple_targets(mut self, on: bool) -> Self {
        self.multiple_targets = on && self.kind == BoardKind::Maestro;
        self
    }

    /// Write one frame: `(channel, µs)` per channel, 0 µs releasing the channel.
    pub fn write_frame(&mut self, pulses: &[(u8, f64)], frame_ms: u32) -> std::io::Result<()> {
        self.buf.clear();
        match self.kind {
            BoardKind::Maestro => {
                let quarter = |us: f64| (us * 4.0).round().clamp(0.0, 16383.0) as u16;
                let mut i = 0;
                while i < pulses.len() {
                    // The run of consecutive channels from pulses[i].
                    let mut end = i + 1;
                    while self.multiple_targets
                        && end < pulses.len()
                        && pulses[end].0 == pulses[end - 1].0.wrapping_add(1)
                    {
                        end += 1;
                    }
                    if end - i > 1 {
                        let targets = pulses[i..end].iter().map(|(_, us)| quarter(*us));
                        maestro_set_multiple_targets_into(&mut self.buf, pulses[i].0, targets);
                    } else {
                        let (ch, us) = pulses[i];
                        self.buf
                            .extend_from_slice(&maestro_set_target(ch, quarter(us)));
                    }
                    i = end;
                }
                self.port.write_all(&self.buf)?;
            }
            BoardKind::Ssc32 => {
                let moves = pulses
                    .iter()
                    .map(|(ch, us)| (*ch, us.round().clamp(0.0, 4095.0) as u16));
                ssc32_group_into(&mut self.buf, moves, Some(frame_ms));
                self.port.write_all(&self.buf)?;
            }
        }
        self.port.flush()
    }

    /// Send the Maestro speed and acceleration settings of the channels that have them.
    pub fn configure(
        &mut self,
        channels: &[shared::config::servo::ChannelMap],
    ) -> std::io::Result<()> {
        if self.kind != BoardKind::Maestro {
            return Ok(());
        }
        self.buf.clear();
        for c in channels {
            if let Some(v) = c.speed {
                self.buf
                    .extend_from_slice(&crate::protocol::maestro_set_speed(c.channel, v));
            }
            if let Some(a) = c.acceleration {
                self.buf
                    .extend_from_slice(&crate::protocol::maestro_set_acceleration(c.channel, a));
            }
        }
        if !self.buf.is_empty() {
            self.port.write_all(&self.buf)?;
            self.port.flush()?;
        }
        Ok(())
    }

    /// Maestro Get Position of each input channel into `out` (0–1023 on analog inputs): one
    /// write of every request, then the two-byte answers in order. `Ok(false)` when the board
    /// did not answer in time (nothing is read half).
    pub fn positions(&mut self, inputs: &[u8], out: &mut [u16]) -> std::io::Result<bool> {
        if self.kind != BoardKind::Maestro || inputs.is_empty() {
            return Ok(false);
        }
        // A late answer to an earlier question must not be taken for one of these.
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.buf.clear();
        for ch in inputs {
            self.buf
                .extend_from_slice(&crate::protocol::maestro_get_position(*ch));
        }
        self.port.write_all(&self.buf)?;
        let mut ans = [0u8; 2];
        for slot in out.iter_mut().take(inputs.len()) {
            match self.port.read_exact(&mut ans) {
                Ok(()) => *slot = u16::from_le_bytes(ans),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                    // A late answer must not be taken for the next one.
                    let _ = self.port.clear(serialport::ClearBuffer::Input);
                    return Ok(false);
                }
                Err(e) => return Err(e),
            }
        }
        Ok(true)
    }

    /// Maestro Get Errors: `Ok(None)` for boards without it or without an answer.
    pub fn errors(&mut self) -> std::io::Result<Option<MaestroErrors>> {
        if self.kind != BoardKind::Maestro {
            return Ok(None);
        }
        // A late answer to an earlier question must not be taken for this one's.
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.port.write_all(&MAESTRO_GET_ERRORS)?;
        let mut ans = [0u8; 2];
        match self.port.read_exact(&mut ans) {
            Ok(()) => {
                let bits = u16::from_le_bytes(ans);
                // Bits the Maestro does not have: the line carries garbage, not an answer.
                if bits >> crate::protocol::MAESTRO_ERRORS.len() != 0 {
                    let _ = self.port.clear(serialport::ClearBuffer::Input);
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::InvalidData,
                        format!("Get Errors answered {ans:02x?}, which has bits no Maestro sets"),
                    ));
                }
                Ok(Some(MaestroErrors(bits)))
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                let _ = self.port.clear(serialport::ClearBuffer::Input);
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::fd::AsRawFd;

    /// A late answer still on the line (bits no Maestro has) is not taken for the answer to
    /// the next question: the input is cleared before asking.
    #[test]
    fn a_late_answer_is_not_taken_for_the_next() {
        let pty = nix::pty::openpty(None, None).unwrap();
        let (master, slave) = (std::fs::File::from(pty.master), pty.slave);
        let mut t = nix::sys::termios::tcgetattr(&slave).unwrap();
        nix::sys::termios::cfmakeraw(&mut t);
        nix::sys::termios::tcsetattr(&slave, nix::sys::termios::SetArg::TCSANOW, &t).unwrap();
        let path = std::fs::read_link(format!("/proc/self/fd/{}", slave.as_raw_fd())).unwrap();
        let mut b = Board::open(BoardKind::Maestro, path.to_str().unwrap(), 115_200).unwrap();
        let mut m = master.try_clone().unwrap();
        // The stale answer of a question that timed out.
        m.write_all(&[0xca, 0x02]).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        let answer = std::thread::spawn(move || {
            let mut req = [0u8; 1];
            m.read_exact(&mut req).unwrap();
            assert_eq!(req, MAESTRO_GET_ERRORS);
            m.write_all(&[0x00, 0x00]).unwrap();
        });
        assert_eq!(b.errors().unwrap(), Some(MaestroErrors(0)));
        answer.join().unwrap();
        drop(master);
    }
}
