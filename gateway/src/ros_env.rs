//! The ROS 2 settings of the gateway as ROS 2 Jazzy defines them: the domain (`ROS_DOMAIN_ID`,
//! `--ros2-domain` overrides it), how far discovery reaches (`ROS_AUTOMATIC_DISCOVERY_RANGE`),
//! static peers (`ROS_STATIC_PEERS`) and the QoS of the topics.
//!
//! Nothing leaves the box unless asked: unset, the range is LOCALHOST (ROS 2 Jazzy's own default
//! is SUBNET; the gateway's is the narrower one), and the DDS stack (RustDDS 0.15) is told to
//! use loopback only (`with_only_networks(127.0.0.1)`): it advertises 127.0.0.1 alone, joins no
//! multicast group (Linux's `lo` has none) and finds the other participants of the host by
//! unicast to their well-known ports on 127.0.0.1, as Fast DDS and Cyclone DDS do for
//! LOCALHOST. Its receiving sockets, which RustDDS binds to 0.0.0.0, are then bound to the
//! loopback device (the gateway's `loopback` module). Three of its lines are then expected and
//! muted at the default level ([`LOCALHOST_MUTED`], `-v` shows them). SUBNET (or
//! SYSTEM_DEFAULT) is every interface with multicast discovery; OFF (no node would be reached)
//! is refused with what to do instead.
//!
//! Static peers (ROS 2 Jazzy: the addresses discovery also tries, with LOCALHOST or SUBNET)
//! are announced to by the gateway's `peers` module, since RustDDS has no initial peers. With
//! LOCALHOST they need the participant on the interfaces (a peer must be able to answer), so
//! DDS runs there with its multicast kept on this host: sent with a time to live of 0 and its
//! multicast receivers bound to `lo` ([`Confine::HostMulticast`]); it then reaches the nodes of
//! this host and the peers, and is reached by them and by nodes that name this host as theirs.

use std::net::{IpAddr, Ipv4Addr, ToSocketAddrs};

use process_cli::log::Muted;
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{History, Reliability, WhenFull};
use ros2_client::QosProfile;

/// What RustDDS says, confined to loopback, that is expected there: it finds no multicast on
/// `lo` (at start, and again leaving the groups it never joined at exit), and its own
/// participant, which it reaches only by multicast, has no locator it may send to (a reader
/// advertised on loopback alone, not yet heard from over loopback: about 20 lines a second).
pub const LOCALHOST_MUTED: &[Muted] = &[
    Muted {
        target: "rustdds::network::udp_listener",
        starts: "No multicast joins succeeded",
        contains: "",
    },
    Muted {
        target: "rustdds::network::udp_listener",
        starts: "leave_multicast_group",
        contains: "",
    },
    Muted {
        target: "rustdds::rtps::writer",
        starts: "send_message_to_readers: No locators for RtpsReaderProxy",
        contains: "unicast_locator_list: [], multicast_locator_list: [], loopback_unicast_locators: [UdpV4(127.0.0.1:",
    },
];

/// `--ros2-qos`: what the topics promise their readers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RosQos {
    /// Reliable, volatile, keep last 10 (ROS 2's default profile): every reader matches (a
    /// best-effort one too) and a reliable one is sent again what it missed, at the cost of
    /// acknowledgements and, for a slow reader, retransmissions.
    Reliable,
    /// Best effort, volatile, keep last 5 (ROS 2's sensor-data profile): nothing is sent
    /// again, the least traffic; only best-effort readers match, and a loss is a loss.
    Sensor,
}

impl RosQos {
    pub fn profile(self) -> QosProfile {
        match self {
            RosQos::Reliable => QosProfile::subscription_default()
                .reliability(Reliability::Reliable {
                    when_full: WhenFull::Wait(std::time::Duration::from_millis(10)),
                })
                .history(History::KeepLast { depth: 10 }),
            RosQos::Sensor => QosProfile::subscription_default()
                .reliability_best_effort()
                .history(History::KeepLast { depth: 5 }),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            RosQos::Reliable => "reliable",
            RosQos::Sensor => "sensor",
        }
    }
}

/// How far automatic discovery reaches (`ROS_AUTOMATIC_DISCOVERY_RANGE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Range {
    /// Only this host: DDS on loopback (see the module's documentation).
    Localhost,
    /// Every interface (ROS 2 Jazzy's own default; also `SYSTEM_DEFAULT` here).
    Subnet,
    /// No discovery at all, of no node (refused: the topics would reach no one).
    Off,
}

impl Range {
    pub fn name(self) -> &'static str {
        match self {
            Range::Localhost => "LOCALHOST",
            Range::Subnet => "SUBNET",
            Range::Off => "OFF",
        }
    }
}

/// A static peer (an entry of `ROS_STATIC_PEERS`): as written, and its IPv4 address.
#[derive(Debug, Clone, PartialEq)]
pub struct Peer {
    pub name: String,
    pub addr: Ipv4Addr,
}

/// `ROS_STATIC_PEERS`: semicolon-separated IPv4 addresses or host names (resolved now; an entry
/// that is neither, or that does not resolve to IPv4, is an error naming it).
fn static_peers(v: &str) -> Result<Vec<Peer>, String> {
    let mut out = Vec::new();
    for name in v.split(';').map(str::trim).filter(|n| !n.is_empty()) {
        let bad = |why: &str| {
            format!("ROS_STATIC_PEERS={v}: `{name}` {why}; give IPv4 addresses or host names separated by `;`")
        };
        let addr = match name.parse::<IpAddr>() {
            Ok(IpAddr::V4(a)) => a,
            Ok(IpAddr::V6(_)) => return Err(bad("is IPv6 (the gateway's DDS stack is IPv4 only)")),
            Err(_) if !is_host_name(name) => {
                return Err(bad("is neither an address nor a host name"))
            }
            Err(_) => (name, 0)
                .to_socket_addrs()
                .map_err(|e| bad(&format!("does not resolve ({e})")))?
                .find_map(|a| match a.ip() {
                    IpAddr::V4(a) => Some(a),
                    IpAddr::V6(_) => None,
                })
                .ok_or_else(|| bad("resolves to no IPv4 address"))?,
        };
        out.push(Peer {
            name: name.to_string(),
            addr,
        });
    }
    Ok(out)
}

/// A host name's syntax (RFC 1123 labels), checked before any lookup.
fn is_host_name(n: &str) -> bool {
    n.len() <= 253
        && n.split('.').all(|l| {
            !l.is_empty()
                && l.len() <= 63
                && !l.starts_with('-')
                && !l.ends_with('-')
                && l.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
        })
}

/// What is done to the DDS stack's sockets once its participant is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Confine {
    /// LOCALHOST: every one bound to `lo` (it receives only over loopback).
    Loopback,
    /// LOCALHOST with static peers: multicast sent with a time to live of 0 (it stays on this
    /// host) and the multicast receivers bound to `lo`; unicast open, for the peers' answers.
    HostMulticast,
    /// SUBNET: nothing.
    Nothing,
}

/// The ROS 2 side's settings, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct RosSettings {
    pub domain: u16,
    pub range: Range,
    pub qos: RosQos,
    /// `ROS_STATIC_PEERS`, resolved (none: unset or empty).
    pub static_peers: Vec<Peer>,
    /// Whether `ROS_AUTOMATIC_DISCOVERY_RANGE` was set (else LOCALHOST by default).
    pub range_set: bool,
}

/// Resolve the settings from the flags and the environment (`env` reads a variable); a bad
/// value is a message naming the variable or flag.
pub fn resolve(
    flag_domain: Option<u16>,
    qos: RosQos,
    env: impl Fn(&str) -> Option<String>,
) -> Result<RosSettings, String> {
    let domain = match (
        flag_domain,
        env("ROS_DOMAIN_ID").filter(|v| !v.trim().is_empty()),
    ) {
        (Some(d), _) => (d, "--ros2-domain"),
        (None, Some(v)) => (
            v.trim()
                .parse::<u16>()
                .map_err(|_| format!("ROS_DOMAIN_ID={v}: not a domain id (0 to 232)"))?,
            "ROS_DOMAIN_ID",
        ),
        (None, None) => (0, "the default"),
    };
    if domain.0 > 232 {
        return Err(format!(
            "{} gives ROS 2 domain {}: must be 0 to 232",
            domain.1, domain.0
        ));
    }
    let range_var = env("ROS_AUTOMATIC_DISCOVERY_RANGE").map(|v| v.trim().to_ascii_uppercase());
    let range = match range_var.as_deref() {
        None | Some("") | Some("LOCALHOST") => Range::Localhost,
        Some("SUBNET") | Some("SYSTEM_DEFAULT") => Range::Subnet,
        Some("OFF") => Range::Off,
        Some(other) => {
            return Err(format!(
                "ROS_AUTOMATIC_DISCOVERY_RANGE={other}: expected LOCALHOST, SUBNET, OFF or SYSTEM_DEFAULT"
            ))
        }
    };
    let static_peers = match env("ROS_STATIC_PEERS") {
        Some(v) => static_peers(&v)?,
        None => Vec::new(),
    };
    Ok(RosSettings {
        domain: domain.0,
        range,
        qos,
        static_peers,
        range_set: range_var.is_some_and(|v| !v.is_empty()),
    })
}

impl RosSettings {
    /// Refuse what the DDS stack cannot do and what would reach no one (see the module's
    /// documentation), saying what to do.
    pub fn supported(&self) -> Result<(), String> {
        let zenoh = "or republish on Zenoh only (without --ros2), which listens on loopback unless told otherwise";
        match self.range {
            Range::Subnet | Range::Localhost => {}
            Range::Off => {
                return Err(format!(
                    "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF: a ROS 2 node with OFF discovers no other node, not even on this host (static peers or not), so --ros2 would reach no one; unset it (LOCALHOST: the nodes of this host) or set SUBNET (the network), {zenoh}"
                ))
            }
        }
        Ok(())
    }

    /// What is done to the DDS sockets once the participant is built.
    pub fn confine(&self) -> Confine {
        match (self.range, self.static_peers.is_empty()) {
            (Range::Localhost, true) => Confine::Loopback,
            (Range::Localhost, false) => Confine::HostMulticast,
            (Range::Subnet | Range::Off, _) => Confine::Nothing,
        }
    }

    /// The DDS participant's builder: the domain, and for LOCALHOST without static peers
    /// loopback only (the lines that then come are muted, [`LOCALHOST_MUTED`]).
    pub fn participant(&self) -> DomainParticipantBuilder {
        let builder = DomainParticipantBuilder::new(self.domain);
        match self.confine() {
            Confine::Loopback => {
                process_cli::log::mute(LOCALHOST_MUTED);
                builder.with_only_networks([Ipv4Addr::LOCALHOST])
            }
            Confine::HostMulticast | Confine::Nothing => builder,
        }
    }

    /// What the start line says of the ROS 2 side.
    pub fn describe(&self) -> String {
        format!(
            "ROS 2 domain {}, discovery {}{}{}, QoS {}",
            self.domain,
            self.range.name(),
            match (self.confine(), self.range_set) {
                (Confine::Loopback, false) => " (the default: loopback only)",
                (Confine::Loopback, true) => " (loopback only)",
                (Confine::HostMulticast, _) => " (multicast kept on this host)",
                (Confine::Nothing, _) => "",
            },
            self.peers_text(),
            self.qos.name()
        )
    }

    /// " and static peers a (10.0.0.2), 10.0.0.3" for the start line (empty without).
    fn peers_text(&self) -> String {
        let each: Vec<String> = self
            .static_peers
            .iter()
            .map(|p| {
                if p.name == p.addr.to_string() {
                    p.name.clone()
                } else {
                    format!("{} ({})", p.name, p.addr)
                }
            })
            .collect();
        if each.is_empty() {
            String::new()
        } else {
            format!(" and static peers {}", each.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn the_environment_sets_what_the_flags_leave() {
        let s = resolve(None, RosQos::Reliable, env(&[])).unwrap();
        assert_eq!(
            (s.domain, s.range),
            (0, Range::Localhost),
            "nothing leaves the box"
        );
        let vars = [
            ("ROS_DOMAIN_ID", "42"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "subnet"),
        ];
        let s = resolve(None, RosQos::Sensor, env(&vars)).unwrap();
        assert_eq!(
            (s.domain, s.range, s.qos),
            (42, Range::Subnet, RosQos::Sensor)
        );
        let s = resolve(Some(7), RosQos::Reliable, env(&vars)).unwrap();
        assert_eq!(s.domain, 7, "--ros2-domain overrides ROS_DOMAIN_ID");
        let off = [
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF"),
            ("ROS_STATIC_PEERS", "10.0.0.2"),
        ];
        let s = resolve(None, RosQos::Reliable, env(&off)).unwrap();
        assert_eq!(s.range, Range::Off);
        assert_eq!(s.static_peers[0].addr, Ipv4Addr::new(10, 0, 0, 2));
        for (vars, says) in [
            (&[("ROS_DOMAIN_ID", "x")][..], "ROS_DOMAIN_ID=x"),
            (
                &[("ROS_DOMAIN_ID", "300")][..],
                "ROS_DOMAIN_ID gives ROS 2 domain 300",
            ),
            (
                &[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LAN")][..],
                "expected LOCALHOST",
            ),
            (
                &[("ROS_STATIC_PEERS", "10.0.0.2;a b")][..],
                "`a b` is neither an address nor a host name",
            ),
            (&[("ROS_STATIC_PEERS", "::1")][..], "`::1` is IPv6"),
        ] {
            let e = resolve(None, RosQos::Reliable, env(vars)).unwrap_err();
            assert!(e.contains(says), "{e}");
        }
        assert!(resolve(Some(233), RosQos::Reliable, env(&[])).is_err());
        // LOCALHOST (unset) and SUBNET run; OFF and static peers are refused.
        assert!(resolve(None, RosQos::Reliable, env(&[]))
            .unwrap()
            .supported()
            .is_ok());
        let e = resolve(None, RosQos::Reliable, env(&off))
            .unwrap()
            .supported()
            .unwrap_err();
        assert!(e.contains("ROS_AUTOMATIC_DISCOVERY_RANGE=OFF"), "{e}");
        let subnet = [("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")];
        assert!(resolve(None, RosQos::Reliable, env(&subnet))
            .unwrap()
            .supported()
            .is_ok());
    }

    /// Static peers: addresses and names, resolved; with LOCALHOST they keep multicast on this
    /// host, with SUBNET nothing changes; both run.
    #[test]
    fn static_peers_are_resolved_and_change_how_localhost_confines() {
        let peers = [("ROS_STATIC_PEERS", " 10.0.0.2;localhost; ")];
        let s = resolve(None, RosQos::Reliable, env(&peers)).unwrap();
        let addrs: Vec<Ipv4Addr> = s.static_peers.iter().map(|p| p.addr).collect();
        assert_eq!(addrs, [Ipv4Addr::new(10, 0, 0, 2), Ipv4Addr::LOCALHOST]);
        assert_eq!(s.confine(), Confine::HostMulticast);
        assert!(s.supported().is_ok());
        assert!(
            s.describe()
                .contains("static peers 10.0.0.2, localhost (127.0.0.1)"),
            "{}",
            s.describe()
        );
        let none = resolve(None, RosQos::Reliable, env(&[("ROS_STATIC_PEERS", " ")])).unwrap();
        assert_eq!(none.confine(), Confine::Loopback, "empty is unset");
        let subnet = [
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
            ("ROS_STATIC_PEERS", "10.0.0.2"),
        ];
        let s = resolve(None, RosQos::Reliable, env(&subnet)).unwrap();
        assert_eq!(s.confine(), Confine::Nothing);
        assert!(s.supported().is_ok());
    }

    #[test]
    fn the_profiles_are_the_ros_ones() {
        let r = RosQos::Reliable.profile();
        assert!(matches!(r.reliability, Reliability::Reliable { .. }));
        let s = RosQos::Sensor.profile();
        assert_eq!(s.reliability, Reliability::BestEffort);
    }
}
