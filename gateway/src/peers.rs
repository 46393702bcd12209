//! `ROS_STATIC_PEERS` for a DDS stack without initial peers. In ROS 2 Jazzy a static peer is
//! an address discovery also tries: the participant's announcement (SPDP) is sent to the
//! peer's well-known discovery ports, the peer answers to the addresses the announcement
//! advertises, and from then on the two talk as if they had found each other by multicast.
//!
//! RustDDS 0.15 sends its announcement by multicast (at start, every 10 s, when it discovers a
//! participant, and a last one when it leaves) and has no option for unicast destinations. The
//! [`Announcer`] hears those on this host (the kernel loops multicast back to the host's
//! members; with LOCALHOST nothing else is sent, with a time to live of 0) and sends each,
//! unchanged, at once and then again every [`RESEND`] until the next (so that a peer started
//! later finds the gateway within a second), to every peer's discovery ports of participant
//! indices 0 to
//! [`PEER_INDICES`] − 1 (RTPS's port mapping: 7410 + 250 × domain + 2 × index). What it hears
//! of other participants, and this one's other multicast (heartbeats, endpoint data), is left
//! alone: each message's sender is in its RTPS header, its announcement is a DATA submessage
//! of the SPDP writer.

use std::io;
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nix::ifaddrs::getifaddrs;
use nix::net::if_::InterfaceFlags;
use nix::sys::socket::{
    bind, setsockopt, socket, sockopt, AddressFamily, SockFlag, SockType, SockaddrIn,
};

/// How many participant indices of each peer are sent to (RustDDS looks for this host's
/// participants at as many; Cyclone DDS's default highest automatic index is 9, Fast DDS's
/// initial peers cover 4).
pub const PEER_INDICES: u16 = 12;

/// The RTPS discovery multicast group.
const SPDP_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 0, 1);

/// The domain's two multicast ports (discovery, user traffic).
pub fn multicast_ports(domain: u16) -> [u16; 2] {
    [7400 + 250 * domain, 7401 + 250 * domain]
}

/// A participant's discovery (metatraffic unicast) port.
pub fn discovery_port(domain: u16, index: u16) -> u16 {
    7410 + 250 * domain + 2 * index
}

/// The SPDP writer's entity id: a DATA submessage from it is a participant's announcement.
const SPDP_WRITER: [u8; 4] = [0x00, 0x01, 0x00, 0xc2];

/// Whether `datagram` is an RTPS message of the participant whose GUID prefix is `prefix` that
/// carries its announcement (a DATA submessage of the SPDP writer; the heartbeats and
/// endpoint data it also multicasts, about 20 a second, are for the participants that already
/// know it, which reach it by unicast).
pub fn is_announcement_of(datagram: &[u8], prefix: &[u8; 12]) -> bool {
    if datagram.len() <= 20 || &datagram[..4] != b"RTPS" || datagram[8..20] != prefix[..] {
        return false;
    }
    let mut rest = &datagram[20..];
    while rest.len() >= 4 {
        let (id, flags) = (rest[0], rest[1]);
        let len = match flags & 1 {
            1 => u16::from_le_bytes([rest[2], rest[3]]),
            _ => u16::from_be_bytes([rest[2], rest[3]]),
        } as usize;
        let body = &rest[4..];
        // DATA: extra flags (2), octets to inline QoS (2), reader id (4), writer id (4).
        if id == 0x15 && body.get(8..12) == Some(&SPDP_WRITER[..]) {
            return true;
        }
        // A length of 0 is "to the end of the message" (RTPS 9.4.5.1.3).
        if len == 0 || len > body.len() {
            return false;
        }
        rest = &body[len..];
    }
    false
}

/// Sends this participant's announcements on to the static peers, from its own thread, until
/// dropped.
pub struct Announcer {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// The interfaces whose discovery multicast it hears.
    pub interfaces: usize,
    /// Datagrams sent to peers so far.
    pub sent: Arc<AtomicU64>,
}

/// The announcer's socket, opened before the participant is built (so that its first
/// announcement, sent as it starts, waits there), not yet sending.
pub struct Hearing {
    socket: UdpSocket,
    domain: u16,
    /// The interfaces whose discovery multicast it hears.
    pub interfaces: usize,
}

impl Hearing {
    /// Hear the domain's discovery multicast on every multicast interface: a socket on the
    /// domain's discovery multicast port (shared with the DDS stack's own, as every participant
    /// of a host shares it), a member of the group on every IPv4 interface that is up and
    /// multicast-capable.
    pub fn open(domain: u16) -> io::Result<Hearing> {
        let fd = socket(
            AddressFamily::Inet,
            SockType::Datagram,
            SockFlag::SOCK_CLOEXEC,
            None,
        )?;
        setsockopt(&fd, sockopt::ReuseAddr, &true)?;
        setsockopt(&fd, sockopt::ReusePort, &true)?;
        let port = multicast_ports(domain)[0];
        bind(fd.as_raw_fd(), &SockaddrIn::new(0, 0, 0, 0, port))?;
        let socket = UdpSocket::from(fd);
        socket.set_read_timeout(Some(Duration::from_millis(200)))?;
        let interfaces = multicast_interfaces()?
            .iter()
            .filter(|a| socket.join_multicast_v4(&SPDP_GROUP, a).is_ok())
            .count();
        Ok(Hearing {
            socket,
            domain,
            interfaces,
        })
    }
}

impl Announcer {
    /// Send what the participant with `prefix` announces, as `hearing` hears it, to each of
    /// `peers`.
    pub fn start(hearing: Hearing, prefix: [u8; 12], peers: &[Ipv4Addr]) -> io::Result<Announcer> {
        let Hearing {
            socket,
            domain,
            interfaces,
        } = hearing;
        let targets: Vec<SocketAddrV4> = peers
            .iter()
            .flat_map(|p| {
                (0..PEER_INDICES).map(|i| SocketAddrV4::new(*p, discovery_port(domain, i)))
            })
            .collect();
        let stop = Arc::new(AtomicBool::new(false));
        let sent = Arc::new(AtomicU64::new(0));
        let thread = {
            let (stop, sent) = (stop.clone(), sent.clone());
            std::thread::Builder::new()
                .name("gateway-peers".into())
                .spawn(move || relay(&socket, &prefix, &targets, &stop, &sent))?
        };
        Ok(Announcer {
            stop,
            thread: Some(thread),
            interfaces,
            sent,
        })
    }
}

impl Drop for Announcer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        tracing::debug!(
            "ROS 2: {} datagrams of announcements sent on to the static peers",
            self.sent.load(Ordering::Relaxed)
        );
    }
}

/// The IPv4 addresses of this host's interfaces that are up and multicast-capable, loopback
/// aside (where RustDDS multicasts).
fn multicast_interfaces() -> io::Result<Vec<Ipv4Addr>> {
    let wanted = InterfaceFlags::IFF_UP | InterfaceFlags::IFF_MULTICAST;
    Ok(getifaddrs()?
        .filter(|i| i.flags.contains(wanted) && !i.flags.contains(InterfaceFlags::IFF_LOOPBACK))
        .filter_map(|i| Some(i.address?.as_sockaddr_in()?.ip()))
        .collect())
}

/// How often the latest announcement is sent to the peers again (RustDDS announces every 10
/// s; a peer started after the gateway then finds it within this).
pub const RESEND: Duration = Duration::from_secs(1);

/// Until `stop`: every announcement of `prefix`'s participant heard, sent to every target at
/// once and again every [`RESEND`].
fn relay(
    socket: &UdpSocket,
    prefix: &[u8; 12],
    targets: &[SocketAddrV4],
    stop: &AtomicBool,
    sent: &AtomicU64,
) {
    let mut buf = vec![0u8; 65536];
    let mut latest: Vec<u8> = Vec::new();
    let mut last_sent = Instant::now();
    let send = |m: &[u8]| {
        for t in targets {
            match socket.send_to(m, t) {
                Ok(_) => {
                    sent.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) => tracing::debug!("ROS 2: announcing to static peer {t}: {e}"),
            }
        }
    };
    while !stop.load(Ordering::Acquire) {
        if let Ok((n, _)) = socket.recv_from(&mut buf) {
            if is_announcement_of(&buf[..n], prefix) {
                latest.clear();
                latest.extend_from_slice(&buf[..n]);
                send(&latest);
                last_sent = Instant::now();
            }
        }
        if !latest.is_empty() && last_sent.elapsed() >= RESEND {
            send(&latest);
            last_sent = Instant::now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ports_follow_the_rtps_mapping() {
        assert_eq!(multicast_ports(0), [7400, 7401]);
        assert_eq!(multicast_ports(42), [17900, 17901]);
        assert_eq!(discovery_port(0, 0), 7410);
        assert_eq!(discovery_port(1, 3), 7666);
    }

    /// An RTPS message of `prefix`: INFO_TS, then a DATA of `writer` (little endian), then a
    /// HEARTBEAT (big endian).
    fn message(prefix: &[u8; 12], writer: [u8; 4]) -> Vec<u8> {
        let mut m = b"RTPS\x02\x04\x01\x0f".to_vec();
        m.extend_from_slice(prefix);
        m.extend_from_slice(&[0x09, 0x01, 8, 0]);
        m.extend_from_slice(&[0; 8]);
        m.extend_from_slice(&[0x15, 0x05, 20, 0, 0, 0, 16, 0, 0, 0, 0, 0]);
        m.extend_from_slice(&writer);
        m.extend_from_slice(&[0; 8]);
        m.extend_from_slice(&[0x07, 0x00, 0, 4, 1, 2, 3, 4]);
        m
    }

    #[test]
    fn only_the_participants_own_announcements_are_sent_on() {
        let prefix = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12];
        let m = message(&prefix, SPDP_WRITER);
        assert!(is_announcement_of(&m, &prefix));
        let mut other = m.clone();
        other[19] = 0;
        assert!(
            !is_announcement_of(&other, &prefix),
            "another participant's"
        );
        let mut not_rtps = m.clone();
        not_rtps[0] = b'X';
        assert!(!is_announcement_of(&not_rtps, &prefix));
        assert!(!is_announcement_of(&m[..20], &prefix), "a header alone");
        let sedp = message(&prefix, [0, 0, 3, 0xc2]);
        assert!(!is_announcement_of(&sedp, &prefix), "endpoint data");
        assert!(!is_announcement_of(&m[..40], &prefix), "cut short");
    }

    /// A message of the participant multicast on this host (time to live 0) reaches a peer's
    /// discovery port; another participant's does not.
    #[test]
    fn an_announcement_heard_reaches_the_peers_ports() {
        let domain = 200 + (std::process::id() % 30) as u16;
        let prefix = [7u8; 12];
        let hearing = Hearing::open(domain).unwrap();
        let a = Announcer::start(hearing, prefix, &[Ipv4Addr::LOCALHOST]).unwrap();
        let Some(&iface) = multicast_interfaces().unwrap().first() else {
            return; // no multicast interface: nothing is heard, nothing to check
        };
        assert!(a.interfaces >= 1);
        let peer = UdpSocket::bind(("127.0.0.1", discovery_port(domain, 3))).unwrap();
        peer.set_read_timeout(Some(Duration::from_secs(3))).unwrap();
        let tx = UdpSocket::bind((iface, 0)).unwrap();
        tx.set_multicast_ttl_v4(0).unwrap();
        let theirs = message(&[8u8; 12], SPDP_WRITER);
        let ours = message(&prefix, SPDP_WRITER);
        let group = (SPDP_GROUP, multicast_ports(domain)[0]);
        tx.send_to(&theirs, group).unwrap();
        tx.send_to(&ours, group).unwrap();
        let mut buf = [0u8; 64];
        let n = peer.recv(&mut buf).unwrap();
        assert_eq!(&buf[..n], &ours[..], "the participant's own, unchanged");
        let all = u64::from(PEER_INDICES);
        let t = std::time::Instant::now();
        while a.sent.load(Ordering::Relaxed) < all && t.elapsed() < Duration::from_secs(3) {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(
            a.sent.load(Ordering::Relaxed),
            all,
            "one to each index, theirs to none"
        );
    }
}
