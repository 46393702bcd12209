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
use iceoryx2::service::port_factory::PortFactory as _;
use shared::config::Wake;
use shared::ipc::{Bus, Inlet, Outlet, Stream, Svc};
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
    /// iceoryx2 without the project's transport: the floor (`--floor`).
    Bare,
    Uds,
    Udp,
}

impl Kind {
    pub const ALL: [Kind; 4] = [Kind::Iceoryx2, Kind::Bare, Kind::Uds, Kind::Udp];
    pub fn name(self) -> &'static str {
        match self {
            Kind::Iceoryx2 => "iceoryx2",
            Kind::Bare => "iceoryx2-bare",
            Kind::Uds => "unix-socket",
            Kind::Udp => "udp-loopback",
        }
    }
    pub fn parse(s: &str) -> Result<Kind> {
        Kind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                anyhow!("unknown transport `{s}`; expected iceoryx2, iceoryx2-bare, unix-socket or udp-loopback")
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

/// Empty polls of a spinning receive between two reads of the clock (for the timeout): the
/// loop makes no system call, as iceoryx2's own benchmarks spin.
const POLLS_PER_CLOCK: u32 = 1024;

/// Spin on `poll` until it has a sample, with no system call (a clock read every
/// [`POLLS_PER_CLOCK`] empty polls); None after [`TIMEOUT`].
fn spin_on(mut poll: impl FnMut() -> Result<Option<Marks>>) -> Result<Option<Marks>> {
    let start = std::time::Instant::now();
    let mut polls = 0u32;
    loop {
        if let Some(m) = poll()? {
            return Ok(Some(m));
        }
        std::hint::spin_loop();
        polls = polls.wrapping_add(1);
        if polls.is_multiple_of(POLLS_PER_CLOCK) && start.elapsed() > TIMEOUT {
            return Ok(None);
        }
    }
}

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
        // A buffer of one, as the set's consumers have (a round trip has one sample in flight).
        let inp = Inlet::open_for(&node, &bus, recv_on, 1, wake)?;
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
        if self.wake != Wake::Event {
            let inp = &mut self.inp;
            return spin_on(|| Ok(inp.newest()?.map(|s| s.payload().marks())));
        }
        let start = std::time::Instant::now();
        loop {
            if let Some(s) = self.inp.newest()? {
                return Ok(Some(s.payload().marks()));
            }
            self.inp.wait(Duration::from_millis(100))?;
            if start.elapsed() > TIMEOUT {
                return Ok(None);
            }
        }
    }
}

/// iceoryx2 as its own examples use it, the floor under the project's transport: the same
/// payload type on two services of its own, no user header (no sequence number or stamp), no
/// checks, default quality of service; events only for the `event` wake-up.
pub struct Bare<P: Payload> {
    _node: iceoryx2::prelude::Node<Svc>,
    out_service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, P, ()>,
    in_service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, P, ()>,
    publisher: iceoryx2::port::publisher::Publisher<Svc, P, ()>,
    subscriber: iceoryx2::port::subscriber::Subscriber<Svc, P, ()>,
    /// Notifier on our outgoing side, listener on the incoming (event wake-up only).
    events: Option<(
        iceoryx2::port::notifier::Notifier<Svc>,
        iceoryx2::port::listener::Listener<Svc>,
    )>,
}

impl<P: Payload> Bare<P> {
    /// `client` publishes on `…/ping` and receives on `…/pong` (the peer the other way).
    pub fn open(prefix: &str, client: bool, wake: Wake) -> Result<Self> {
        let (node, _) =
            shared::ipc::named_node(if client { "bench-client" } else { "bench-peer" })?;
        let name = |side: &str| format!("{prefix}/bare-{}/{side}", P::NAME);
        let (send_on, recv_on) = if client {
            (name("ping"), name("pong"))
        } else {
            (name("pong"), name("ping"))
        };
        let pubsub = |n: &str| -> Result<_> {
            let sn = iceoryx2::prelude::ServiceName::new(n).map_err(|e| anyhow!("{n}: {e:?}"))?;
            node.service_builder(&sn)
                .publish_subscribe::<P>()
                .open_or_create()
                .map_err(|e| anyhow!("{n}: {e:?}"))
        };
        let (out_service, in_service) = (pubsub(&send_on)?, pubsub(&recv_on)?);
        let publisher = out_service
            .publisher_builder()
            .create()
            .map_err(|e| anyhow!("{send_on}: {e:?}"))?;
        let subscriber = in_service
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow!("{recv_on}: {e:?}"))?;
        let events = if wake == Wake::Event {
            let event = |n: &str| -> Result<_> {
                let sn =
                    iceoryx2::prelude::ServiceName::new(n).map_err(|e| anyhow!("{n}: {e:?}"))?;
                node.service_builder(&sn)
                    .event()
                    .open_or_create()
                    .map_err(|e| anyhow!("{n}: {e:?}"))
            };
            let notifier = event(&send_on)?
                .notifier_builder()
                .create()
                .map_err(|e| anyhow!("{send_on}: {e:?}"))?;
            let listener = event(&recv_on)?
                .listener_builder()
                .create()
                .map_err(|e| anyhow!("{recv_on}: {e:?}"))?;
            Some((notifier, listener))
        } else {
            None
        };
        Ok(Bare {
            _node: node,
            out_service,
            in_service,
            publisher,
            subscriber,
            events,
        })
    }

    /// The other end is connected.
    pub fn connected(&self) -> bool {
        self.out_service.dynamic_config().number_of_subscribers() >= 1
            && self.in_service.dynamic_config().number_of_publishers() >= 1
    }
}

impl<P: Payload> Endpoint for Bare<P> {
    fn send(&mut self, m: Marks) -> Result<()> {
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| anyhow!("loan: {e:?}"))?;
        // SAFETY: placement_default initialises every field of the payload in place (the types
        // are plain old data); only then is the sample marked initialised.
        let mut sample = unsafe {
            P::placement_default(sample.payload_mut().as_mut_ptr());
            sample.assume_init()
        };
        sample.payload_mut().set_marks(m.0, m.1);
        sample.send().map_err(|e| anyhow!("send: {e:?}"))?;
        if let Some((notifier, _)) = &self.events {
            notifier.notify().map_err(|e| anyhow!("notify: {e:?}"))?;
        }
        Ok(())
    }
    fn recv(&mut self) -> Result<Option<Marks>> {
        let receive = |sub: &iceoryx2::port::subscriber::Subscriber<Svc, P, ()>| {
            sub.receive()
                .map(|s| s.map(|s| s.payload().marks()))
                .map_err(|e| anyhow!("receive: {e:?}"))
        };
        let Some((_, listener)) = &self.events else {
            let sub = &self.subscriber;
            return spin_on(|| receive(sub));
        };
        let start = std::time::Instant::now();
        loop {
            if let Some(m) = receive(&self.subscriber)? {
                return Ok(Some(m));
            }
            listener
                .timed_wait(|_| {}, Duration::from_millis(100))
                .map_err(|e| anyhow!("wait: {e:?}"))?;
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
