//! LOCALHOST's receiving side: RustDDS 0.15 binds every socket it opens to 0.0.0.0 (it has no
//! option for an address), so a datagram from another host would reach it. Once the DDS
//! participant is built, the UDP sockets it opened are bound to the loopback device
//! (`SO_BINDTODEVICE` "lo": the kernel then delivers to them only what arrives over `lo`, and
//! `ss` shows them as `0.0.0.0%lo:<port>`). Sending is unchanged: a socket bound to `lo` still
//! reaches this host's own addresses, and RustDDS confined to loopback sends nowhere else.
//!
//! Which sockets are the DDS stack's: those of this process that did not exist before the
//! participant was built (its constructor opens them all before it returns), of the Internet
//! families and datagram type. Setting the option needs Linux 5.7 or later (before: the
//! CAP_NET_RAW capability); where it fails the gateway says so and runs unconfined.
//!
//! LOCALHOST with static peers ([`crate::ros_env::Confine::HostMulticast`]): the participant is
//! on the interfaces (a peer answers to their addresses), its multicast is sent with a time to
//! live of 0 (the kernel delivers it to this host's members and puts nothing on the wire) and
//! its multicast receivers (the domain's two multicast ports) are bound to `lo`, so it hears no
//! other host's multicast; its unicast receivers stay open for the peers.

use std::collections::HashSet;
use std::ffi::OsString;
use std::os::fd::{AsRawFd, BorrowedFd, RawFd};

use nix::sys::socket::{
    getsockname, getsockopt, setsockopt, sockopt, AddressFamily, SockType, SockaddrLike,
    SockaddrStorage,
};

/// This process's open sockets: descriptor and inode.
fn sockets() -> Vec<(RawFd, u64)> {
    let Ok(dir) = std::fs::read_dir("/proc/self/fd") else {
        return Vec::new();
    };
    dir.filter_map(|e| {
        let e = e.ok()?;
        let fd: RawFd = e.file_name().to_str()?.parse().ok()?;
        let link = std::fs::read_link(e.path()).ok()?;
        let inode = link
            .to_str()?
            .strip_prefix("socket:[")?
            .strip_suffix(']')?
            .parse()
            .ok()?;
        Some((fd, inode))
    })
    .collect()
}

/// The inodes of this process's sockets now (before the DDS participant is built).
pub fn snapshot() -> HashSet<u64> {
    sockets().into_iter().map(|(_, inode)| inode).collect()
}

/// What [`confine_new`] or [`keep_multicast_on_host`] did.
#[derive(Debug, Default)]
pub struct Confined {
    /// UDP sockets bound to `lo`.
    pub bound: usize,
    /// UDP sockets whose multicast time to live was set to 0.
    pub on_host: usize,
    /// Those the kernel refused, with its reason.
    pub refused: Vec<(RawFd, nix::Error)>,
}

/// Whether `fd` is an Internet datagram socket (what RustDDS opens; iceoryx2's and the
/// journal's are Unix ones).
fn is_udp(fd: &BorrowedFd) -> bool {
    let datagram = matches!(getsockopt(fd, sockopt::SockType), Ok(SockType::Datagram));
    let inet = getsockname::<SockaddrStorage>(fd.as_raw_fd())
        .ok()
        .and_then(|a| a.family())
        .is_some_and(|f| matches!(f, AddressFamily::Inet | AddressFamily::Inet6));
    datagram && inet
}

/// Call `f` on every UDP socket of this process whose inode `chosen` accepts, with its local
/// port where it is an IPv4 one.
fn each_udp(chosen: &dyn Fn(u64) -> bool, mut f: impl FnMut(BorrowedFd, Option<u16>)) {
    for (raw, inode) in sockets() {
        if !chosen(inode) {
            continue;
        }
        // SAFETY: `raw` was listed open in /proc/self/fd a moment ago and the DDS stack that
        // owns it closes its sockets only when the participant is dropped, which is after this
        // returns; the borrow ends with this iteration. The inode is checked again on the
        // descriptor itself, so a number closed and reused meanwhile is left alone.
        let fd = unsafe { BorrowedFd::borrow_raw(raw) };
        let same = nix::sys::stat::fstat(fd).is_ok_and(|st| st.st_ino == inode);
        if !same || !is_udp(&fd) {
            continue;
        }
        let v4_port = getsockname::<SockaddrStorage>(raw)
            .ok()
            .and_then(|a| a.as_sockaddr_in().map(|a| a.port()));
        f(fd, v4_port)
    }
}

/// Bind to `lo` every UDP socket of this process that is not in `before`.
pub fn confine_new(before: &HashSet<u64>) -> Confined {
    confine(&|inode| !before.contains(&inode))
}

fn confine(chosen: &dyn Fn(u64) -> bool) -> Confined {
    let mut out = Confined::default();
    let lo = OsString::from("lo");
    each_udp(chosen, |fd, _| {
        match setsockopt(&fd, sockopt::BindToDevice, &lo) {
            Ok(()) => out.bound += 1,
            Err(e) => out.refused.push((fd.as_raw_fd(), e)),
        }
    });
    out
}

/// Keep the multicast of every new UDP socket on this host (time to live 0), and bind to `lo`
/// those that receive on one of `multicast_ports` (the domain's multicast receivers).
pub fn keep_multicast_on_host(before: &HashSet<u64>, multicast_ports: [u16; 2]) -> Confined {
    keep_on_host(&|inode| !before.contains(&inode), multicast_ports)
}

fn keep_on_host(chosen: &dyn Fn(u64) -> bool, multicast_ports: [u16; 2]) -> Confined {
    let mut out = Confined::default();
    let lo = OsString::from("lo");
    each_udp(chosen, |fd, v4_port| {
        let Some(port) = v4_port else {
            return;
        };
        match setsockopt(&fd, sockopt::IpMulticastTtl, &0) {
            Ok(()) => out.on_host += 1,
            Err(e) => out.refused.push((fd.as_raw_fd(), e)),
        }
        if multicast_ports.contains(&port) {
            match setsockopt(&fd, sockopt::BindToDevice, &lo) {
                Ok(()) => out.bound += 1,
                Err(e) => out.refused.push((fd.as_raw_fd(), e)),
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::UdpSocket;
    use std::os::fd::AsFd;

    /// The inodes of the test's own sockets: the tests act only on those, as the other tests of
    /// this binary open sockets of their own at the same time (the peers module's: one bound to
    /// `lo` would miss what it is to hear; one counted here fails the count).
    fn mine(fds: &[BorrowedFd]) -> HashSet<u64> {
        fds.iter()
            .map(|fd| nix::sys::stat::fstat(fd).unwrap().st_ino)
            .collect()
    }

    /// New since `before` and the test's own.
    fn new_of_mine<'a>(
        before: &'a HashSet<u64>,
        mine: &'a HashSet<u64>,
    ) -> impl Fn(u64) -> bool + 'a {
        move |inode| !before.contains(&inode) && mine.contains(&inode)
    }

    /// Whether the kernel refused for want of the capability (an old kernel): then there is
    /// nothing to check. Any other refusal fails the test.
    fn refused_for_want_of_capability(done: &Confined) -> bool {
        if let Some((_, e)) = done.refused.first() {
            assert_eq!(*e, nix::Error::EPERM, "{done:?}");
            return true;
        }
        false
    }

    fn bound_to_lo(fd: &BorrowedFd) -> bool {
        getsockopt(fd, sockopt::BindToDevice).is_ok_and(|d| d == "lo")
    }

    /// Only the sockets opened after the snapshot, and only the UDP ones, are bound; a
    /// datagram over loopback still arrives.
    #[test]
    fn binds_the_new_udp_sockets_only() {
        let old = UdpSocket::bind("0.0.0.0:0").unwrap();
        let before = snapshot();
        let new = UdpSocket::bind("0.0.0.0:0").unwrap();
        let tcp = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let (unix, _) = std::os::unix::net::UnixDatagram::pair().unwrap();
        let mine = mine(&[old.as_fd(), new.as_fd(), tcp.as_fd(), unix.as_fd()]);
        let done = confine(&new_of_mine(&before, &mine));
        if refused_for_want_of_capability(&done) {
            return;
        }
        assert_eq!(done.bound, 1, "{done:?}");
        assert!(bound_to_lo(&new.as_fd()));
        assert!(
            !bound_to_lo(&old.as_fd()),
            "a socket of before is left alone"
        );
        assert!(!bound_to_lo(&tcp.as_fd()));
        assert!(!bound_to_lo(&unix.as_fd()));
        let port = new.local_addr().unwrap().port();
        let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
        sender.send_to(b"k", ("127.0.0.1", port)).unwrap();
        new.set_read_timeout(Some(std::time::Duration::from_secs(2)))
            .unwrap();
        let mut buf = [0u8; 4];
        assert_eq!(new.recv(&mut buf).unwrap(), 1, "loopback still arrives");
    }

    /// LOCALHOST with static peers: every new UDP socket sends multicast with a time to live
    /// of 0, and only those on a multicast port are bound to `lo`.
    #[test]
    fn keeps_multicast_on_this_host() {
        let old = UdpSocket::bind("0.0.0.0:0").unwrap();
        let before = snapshot();
        let sender = UdpSocket::bind("0.0.0.0:0").unwrap();
        let receiver = UdpSocket::bind("0.0.0.0:0").unwrap();
        let port = receiver.local_addr().unwrap().port();
        let mine = mine(&[old.as_fd(), sender.as_fd(), receiver.as_fd()]);
        let done = keep_on_host(&new_of_mine(&before, &mine), [port, port]);
        if refused_for_want_of_capability(&done) {
            return;
        }
        assert_eq!((done.on_host, done.bound), (2, 1), "{done:?}");
        assert_eq!(sender.multicast_ttl_v4().unwrap(), 0);
        assert_eq!(receiver.multicast_ttl_v4().unwrap(), 0);
        assert_eq!(
            old.multicast_ttl_v4().unwrap(),
            1,
            "a socket of before is left alone"
        );
        assert!(bound_to_lo(&receiver.as_fd()));
        assert!(!bound_to_lo(&sender.as_fd()));
    }
}
