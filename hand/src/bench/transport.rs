//! The transports `hand bench ipc` compares, behind one ping-pong interface. Every message has
//! the size of one of the project's real samples; iceoryx2 carries the typed sample itself, the
//! sockets the same number of bytes.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{anyhow, Context, Result};
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use shared::config::Wake;
use shared::ipc::{Bus, Inlet, Outlet, Stream};
use shared::msg::{CommandSample, ReferenceSample};

/// A payload type for the benchmark, with two u64 fields that carry the stamps.
pub trait Payload: std::fmt::Debug + ZeroCopySend + PlacementDefault + 'static {
    const NAME: &'static str;
    fn set_marks(&mut self, send_ns: u64, echo_ns: u64);
    fn marks(&self) -> (u64, u64);
}

impl Payload for CommandSample {
    const NAME: &'static str = "command";
    fn set_marks(&mut self, send_ns: u64, echo_ns: u64) {
        self.origin_ns = send_ns;
        self.received_ns = echo_ns;
    }
    fn marks(&self) -> (u64, u64) {
        (self.origin_ns, self.received_ns)
    }
}

impl Payload for ReferenceSample {
    const NAME: &'static str = "reference";
    fn set_marks(&mut self, send_ns: u64, echo_ns: u64) {
        self.scheduled_ns = send_ns;
        self.last_k = echo_ns;
    }
    fn marks(&self) -> (u64, u64) {
        (self.scheduled_ns, self.last_k)
    }
}

/// Which transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Iceoryx2,
    Uds,
    Udp,
}

impl Kind {
    pub const ALL: [Kind; 3] = [Kind::Iceoryx2, Kind::Uds, Kind::Udp];
    pub fn name(self) -> &'static str {
        match self {
            Kind::Iceoryx2 => "iceoryx2",
            Kind::Uds => "unix-socket",
            Kind::Udp => "udp-loopback",
        }
    }
    pub fn parse(s: &str) -> Result<Kind> {
        Kind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                anyhow!("unknown transport `{s}`; expected iceoryx2, unix-socket or udp-loopback")
            })
    }
}

/// A message carrying the send stamp and the echo stamp.
pub type Marks = (u64, u64);

/// One end of a ping-pong link.
pub trait Endpoint {
    fn send(&mut self, marks: Marks) -> Result<()>;
    /// The next message; `None` on timeout (event) or after a long spin without data.
    fn recv(&mut self) -> Result<Option<Marks>>;
}

/// The stop message.
pub const STOP: Marks = (u64::MAX, u64::MAX);

const TIMEOUT: Duration = Duration::from_secs(5);

fn encode(buf: &mut [u8], m: Marks) {
    buf[..8].copy_from_slice(&m.0.to_le_bytes());
    buf[8..16].copy_from_slice(&m.1.to_le_bytes());
}

fn decode(buf: &[u8]) -> Marks {
    let a = u64::from_le_bytes(buf[..8].try_into().unwrap_or([0; 8]));
    let b = u64::from_le_bytes(buf[8..16].try_into().unwrap_or([0; 8]));
    (a, b)
}

/// iceoryx2: a publisher on one service, a subscriber on the other.
pub struct Iox<P: Payload> {
    _node: iceoryx2::prelude::Node<shared::ipc::Svc>,
    out: Outlet<P>,
    inp: Inlet<P>,
    wake: Wake,
}

impl<P: Payload> Iox<P> {
    /// `client` publishes on `reference` and listens on `command` (the peer the other way).
    pub fn open(prefix: &str, client: bool, wake: Wake) -> Result<Self> {
        let bus = Bus {
            prefix: prefix.to_string(),
            finger: format!("bench-{}", P::NAME),
            lossless: true,
            max_subscribers: shared::ipc::DEFAULT_MAX_SUBSCRIBERS,
            shape: None,
        };
        let (node, _) =
            shared::ipc::named_node(if client { "bench-client" } else { "bench-peer" })?;
        let (send_on, recv_on) = if client {
            (Stream::Reference, Stream::Command)
        } else {
            (Stream::Command, Stream::Reference)
        };
        let inp = Inlet::open(&node, &bus, recv_on, 4)?;
        let out = Outlet::open(&node, &bus, send_on)?;
        Ok(Iox {
            _node: node,
            out,
            inp,
            wake,
        })
    }
    /// Subscribers on our outlet (the other end is connected).
    pub fn connected(&self) -> bool {
        self.out.subscribers() >= 1 && self.inp.publishers() >= 1
    }
}

impl<P: Payload> Endpoint for Iox<P> {
    fn send(&mut self, m: Marks) -> Result<()> {
        self.out.publish(|p| p.set_marks(m.0, m.1))?;
        Ok(())
    }
    fn recv(&mut self) -> Result<Option<Marks>> {
        let start = std::time::Instant::now();
        loop {
            if let Some(s) = self.inp.newest()? {
                return Ok(Some(s.payload().marks()));
            }
            match self.wake {
                Wake::Event => self.inp.wait(Duration::from_millis(100))?,
                Wake::Spin | Wake::Hybrid => std::thread::yield_now(),
            }
            if start.elapsed() > TIMEOUT {
                return Ok(None);
            }
        }
    }
}

/// A connected datagram socket (Unix or UDP) with blocking or spinning receive.
pub struct Socket {
    kind: SocketKind,
    buf: Vec<u8>,
    spin: bool,
}

enum SocketKind {
    /// The socket and where replies go (learnt from the first sender when not given).
    Unix(UnixDatagram, Option<PathBuf>),
    Udp(UdpSocket, Option<SocketAddr>),
}

impl Socket {
    pub fn unix(own: &PathBuf, peer: Option<&PathBuf>, size: usize, wake: Wake) -> Result<Self> {
        let _ = std::fs::remove_file(own);
        let s = UnixDatagram::bind(own).with_context(|| format!("binding {}", own.display()))?;
        let spin = wake != Wake::Event;
        s.set_nonblocking(spin)?;
        s.set_read_timeout(Some(TIMEOUT))?;
        Ok(Socket {
            kind: SocketKind::Unix(s, peer.cloned()),
            buf: vec![0; size.max(16)],
            spin,
        })
    }

    pub fn udp(peer: Option<SocketAddr>, size: usize, wake: Wake) -> Result<Self> {
        let s = UdpSocket::bind("127.0.0.1:0").context("binding a UDP socket on 127.0.0.1")?;
        if let Some(p) = peer {
            s.connect(p).with_context(|| format!("connecting to {p}"))?;
        }
        let spin = wake != Wake::Event;
        s.set_nonblocking(spin)?;
        s.set_read_timeout(Some(TIMEOUT))?;
        Ok(Socket {
            kind: SocketKind::Udp(s, peer),
            buf: vec![0; size.max(16)],
            spin,
        })
    }

    pub fn local_port(&self) -> Option<u16> {
        match &self.kind {
            SocketKind::Udp(s, _) => s.local_addr().ok().map(|a| a.port()),
            SocketKind::Unix(..) => None,
        }
    }
}

impl Endpoint for Socket {
    fn send(&mut self, m: Marks) -> Result<()> {
        encode(&mut self.buf, m);
        match &self.kind {
            SocketKind::Unix(s, Some(p)) => {
                s.send_to(&self.buf, p)?;
            }
            SocketKind::Unix(_, None) => return Err(anyhow!("Unix socket peer unknown")),
            SocketKind::Udp(s, Some(_)) => {
                s.send(&self.buf)?;
            }
            SocketKind::Udp(_, None) => return Err(anyhow!("UDP peer address unknown")),
        }
        Ok(())
    }

    fn recv(&mut self) -> Result<Option<Marks>> {
        let start = std::time::Instant::now();
        loop {
            let r = match &mut self.kind {
                SocketKind::Unix(s, peer) => s.recv_from(&mut self.buf).map(|(_, from)| {
                    if peer.is_none() {
                        *peer = from.as_pathname().map(PathBuf::from);
                    }
                }),
                SocketKind::Udp(s, peer) => s.recv_from(&mut self.buf).map(|(_, from)| {
                    if peer.is_none() {
                        let _ = s.connect(from);
                        *peer = Some(from);
                    }
                }),
            };
            match r {
                Ok(()) => return Ok(Some(decode(&self.buf))),
                Err(e) if e.kind() == ErrorKind::WouldBlock && self.spin => {
                    if start.elapsed() > TIMEOUT {
                        return Ok(None);
                    }
                    std::hint::spin_loop();
                    std::thread::yield_now();
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Ok(None)
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(e.into()),
            }
        }
    }
}
