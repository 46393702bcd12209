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
//! and static peers (RustDDS cannot add them) are refused with what to do instead.

use std::net::Ipv4Addr;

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

/// The ROS 2 side's settings, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct RosSettings {
    pub domain: u16,
    pub range: Range,
    pub qos: RosQos,
    /// `ROS_STATIC_PEERS` as set (refused: see [`RosSettings::supported`]).
    pub static_peers: Option<String>,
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
    let static_peers = env("ROS_STATIC_PEERS").filter(|v| !v.trim().is_empty());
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
        if let Some(p) = &self.static_peers {
            return Err(format!(
                "ROS_STATIC_PEERS={p}: the gateway's DDS stack (RustDDS) cannot add static peers; unset it: a peer that names this host in its own ROS_STATIC_PEERS finds the gateway run with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (it answers discovery sent to it), the peers of this host find it by default (LOCALHOST) and those of the network by multicast with SUBNET; {zenoh}"
            ));
        }
        Ok(())
    }

    /// The DDS participant's builder: the domain, and for LOCALHOST loopback only (the lines
    /// that then come are muted, [`LOCALHOST_MUTED`]).
    pub fn participant(&self) -> DomainParticipantBuilder {
        let builder = DomainParticipantBuilder::new(self.domain);
        match self.range {
            Range::Localhost => {
                process_cli::log::mute(LOCALHOST_MUTED);
                builder.with_only_networks([Ipv4Addr::LOCALHOST])
            }
            Range::Subnet | Range::Off => builder,
        }
    }

    /// What the start line says of the ROS 2 side.
    pub fn describe(&self) -> String {
        format!(
            "ROS 2 domain {}, discovery {}{}, QoS {}",
            self.domain,
            self.range.name(),
            match (self.range, self.range_set) {
                (Range::Localhost, false) => " (the default: loopback only)",
                (Range::Localhost, true) => " (loopback only)",
                _ => "",
            },
            self.qos.name()
        )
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
        assert_eq!(
            (s.range, s.static_peers.as_deref()),
            (Range::Off, Some("10.0.0.2"))
        );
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
        let peers = [
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
            ("ROS_STATIC_PEERS", "h"),
        ];
        let e = resolve(None, RosQos::Reliable, env(&peers))
            .unwrap()
            .supported()
            .unwrap_err();
        assert!(e.contains("ROS_STATIC_PEERS=h"), "{e}");
    }

    #[test]
    fn the_profiles_are_the_ros_ones() {
        let r = RosQos::Reliable.profile();
        assert!(matches!(r.reliability, Reliability::Reliable { .. }));
        let s = RosQos::Sensor.profile();
        assert_eq!(s.reliability, Reliability::BestEffort);
    }
}
