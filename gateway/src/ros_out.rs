//! The gateway's ROS 2 side (DDS through `ros2-client`, no ROS installation): per finger
//! `sensor_msgs/JointState` on `/hand/<prefix>/<finger>/joint_states/desired` (the reference:
//! z, ż) and `/hand/<prefix>/<finger>/joint_states/actual` (the state: q, q̇, and the torques of
//! the newest command as effort), joints named `<finger>_j<k>`, `header.stamp` the sample's
//! publication on the wall clock (CLOCK_MONOTONIC plus the offset to CLOCK_REALTIME taken once
//! at the start) and `header.frame_id` its period, `k=<k>`; and once a second
//! `diagnostic_msgs/DiagnosticArray` on `/diagnostics` with each finger's latency stages.
//! Names are the set's with every character ROS does not allow turned into `_`. Publishers
//! only: nothing is subscribed.

use std::time::{Duration, Instant};

use anyhow::{anyhow, Result};

use crate::ros_env::Confine;
use ros2_client::builtin_interfaces::Time;
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
};
use serde::{Deserialize, Serialize};
use shared::model::MAX_JOINTS;

use record::rows::Record;
use record::rows::{CmdRow, RefRow, StateRow};

/// `std_msgs/Header`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/JointState`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `diagnostic_msgs/KeyValue`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus` (level 0 OK, 1 WARN).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

/// `diagnostic_msgs/DiagnosticArray`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

/// A name token as ROS allows it: letters, digits and single underscores, not starting with
/// a digit.
pub fn ros_token(s: &str) -> String {
    let mut out: String = s
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    while out.contains("__") {
        out = out.replace("__", "_");
    }
    if !out.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_') {
        out.insert(0, 'h');
    }
    out
}

/// The namespace of a finger's topics.
pub fn finger_namespace(prefix: &str, finger: &str) -> String {
    format!(
        "/hand/{}/{}/joint_states",
        ros_token(prefix),
        ros_token(finger)
    )
}

/// One finger's topics and what its diagnostics report.
struct Finger {
    name: String,
    desired: Publisher<JointState>,
    actual: Publisher<JointState>,
    tau: [f64; MAX_JOINTS],
    last_cmd: Option<CmdRow>,
    last_state: Option<StateRow>,
    last_ref: Option<RefRow>,
    misses_reported: u64,
}

/// What binding the DDS sockets to loopback did (LOCALHOST): a warning when the kernel refused
/// or there was nothing to bind, and for the start line the sockets bound.
fn report_confined(c: &crate::loopback::Confined) -> Option<String> {
    match c.refused.first() {
        None if c.bound > 0 => {
            return Some(format!("its {} UDP sockets receive over `lo` only", c.bound))
        }
        None => tracing::warn!(
            "ROS 2: found no UDP socket of the DDS stack to bind to loopback; it may receive on every interface (it sends only to 127.0.0.1)"
        ),
        Some((fd, e)) => tracing::warn!(
            "ROS 2: the kernel refused to bind the DDS stack's sockets to loopback (descriptor {fd}: {e}; it needs Linux 5.7 or later, or CAP_NET_RAW): {} of {} bound, the others receive on every interface (it sends only to 127.0.0.1)",
            c.bound,
            c.bound + c.refused.len()
        ),
    }
    None
}

/// What keeping multicast on this host did (LOCALHOST with static peers): a warning when the
/// kernel refused, and for the start line what was done.
fn report_on_host(c: &crate::loopback::Confined) -> Option<String> {
    match c.refused.first() {
        None => Some(format!(
            "multicast on this host only: {} UDP sockets send it with a time to live of 0, the {} receiving it do so over `lo` only",
            c.on_host, c.bound
        )),
        Some((fd, e)) => {
            tracing::warn!(
                "ROS 2: the kernel refused to keep the DDS stack's multicast on this host (descriptor {fd}: {e}): its discovery may reach and hear the network"
            );
            None
        }
    }
}

/// With static peers: the announcer that sends the participant's announcements to them (a
/// warning where it cannot start or hears no multicast interface), and what it does for the
/// start line.
fn announce(
    settings: &crate::ros_env::RosSettings,
    hearing: Option<std::io::Result<crate::peers::Hearing>>,
    participant: &ros2_client::dds::rustdds::DomainParticipant,
) -> (Option<crate::peers::Announcer>, Option<String>) {
    use ros2_client::dds::rustdds::RTPSEntity;
    let Some(hearing) = hearing else {
        return (None, None);
    };
    let mut prefix = [0u8; 12];
    prefix.copy_from_slice(&participant.guid().to_bytes()[..12]);
    let addrs: Vec<_> = settings.static_peers.iter().map(|p| p.addr).collect();
    match hearing.and_then(|h| crate::peers::Announcer::start(h, prefix, &addrs)) {
        Ok(a) if a.interfaces == 0 => {
            tracing::warn!("ROS 2: no multicast interface is up, so the DDS stack announces nothing the gateway could send on to the static peers; they find it only if they name this host as theirs");
            (Some(a), None)
        }
        Ok(a) => (
            Some(a),
            Some(format!(
                "its announcements sent on to {} static peer(s) at participant indices 0 to {}",
                addrs.len(),
                crate::peers::PEER_INDICES - 1
            )),
        ),
        Err(e) => {
            tracing::warn!("ROS 2: cannot hear the DDS stack's announcements to send them on to the static peers ({e}): they find the gateway only if they name this host as theirs");
            (None, None)
        }
    }
}

/// Fields drop in their order: the publishers before the node, the node before the DDS context
/// (a writer removed after its participant is gone is an error line of the DDS stack's).
pub struct RosOut {
    fingers: Vec<Option<Finger>>,
    diagnostics: Publisher<DiagnosticArray>,
    node: Node,
    _context: Context,
    prefix: String,
    qos: QosProfile,
    /// See [`crate::wall_anchor_ns`].
    anchor_ns: i64,
    last_diagnostics: Instant,
    /// What was done to the DDS stack's sockets, for the start line (none: nothing).
    pub sockets: Option<String>,
    /// Static peers: sends the participant's announcements to them (dropped with the rest).
    _announcer: Option<crate::peers::Announcer>,
    /// Messages published, and publishes that failed.
    pub published: u64,
    pub failed: u64,
}

impl RosOut {
    pub fn open(prefix: &str, settings: &crate::ros_env::RosSettings) -> Result<Self> {
        tracing::debug!(
            "ROS 2: the message types of {} (what ros2-client was built for)",
            ros2_client::COMPILED_ROS_DISTRO
        );
        let domain = settings.domain;
        // Open before the participant, so that its first announcement is heard.
        let hearing =
            (!settings.static_peers.is_empty()).then(|| crate::peers::Hearing::open(domain));
        let before = crate::loopback::snapshot();
        let participant = settings
            .participant()
            .build()
            .map_err(|e| anyhow!("cannot start DDS (ROS 2 domain {domain}): {e:?}"))?;
        let confined = match settings.confine() {
            Confine::Loopback => report_confined(&crate::loopback::confine_new(&before)),
            Confine::HostMulticast => report_on_host(&crate::loopback::keep_multicast_on_host(
                &before,
                crate::peers::multicast_ports(domain),
            )),
            Confine::Nothing => None,
        };
        let (announcer, announcing) = announce(settings, hearing, &participant);
        let sockets = match (confined, announcing) {
            (Some(a), Some(b)) => Some(format!("{a}; {b}")),
            (a, b) => a.or(b),
        };
        let context = Context::from_domain_participant(participant)
            .map_err(|e| anyhow!("cannot start DDS (ROS 2 domain {domain}): {e:?}"))?;
        let node_name = NodeName::new("/hand", &format!("gateway_{}", ros_token(prefix)))
            .map_err(|e| anyhow!("ROS 2 node name: {e:?}"))?;
        let mut node = context
            .new_node(node_name, NodeOptions::new())
            .map_err(|e| anyhow!("cannot create the ROS 2 node: {e:?}"))?;
        let qos = settings.qos.profile();
        let topic = node
            .create_topic(
                &Name::new("/", "diagnostics").map_err(|e| anyhow!("{e:?}"))?,
                MessageTypeName::new("diagnostic_msgs", "DiagnosticArray"),
                &qos,
            )
            .map_err(|e| anyhow!("cannot create /diagnostics: {e:?}"))?;
        let diagnostics = node
            .create_publisher(&topic, None)
            .map_err(|e| anyhow!("cannot publish /diagnostics: {e:?}"))?;
        Ok(RosOut {
            _context: context,
            node,
            prefix: prefix.to_string(),
            qos,
            anchor_ns: crate::wall_anchor_ns(),
            fingers: Vec::new(),
            diagnostics,
            last_diagnostics: Instant::now(),
            sockets,
            _announcer: announcer,
            published: 0,
            failed: 0,
        })
    }

    fn joint_publisher(&mut self, finger: &str, which: &str) -> Result<Publisher<JointState>> {
        let ns = finger_namespace(&self.prefix, finger);
        let name = Name::new(&ns, which).map_err(|e| anyhow!("ROS 2 name {ns}/{which}: {e:?}"))?;
        let topic = self
            .node
            .create_topic(
                &name,
                MessageTypeName::new("sensor_msgs", "JointState"),
                &self.qos,
            )
            .map_err(|e| anyhow!("cannot create {ns}/{which}: {e:?}"))?;
        self.node
            .create_publisher(&topic, None)
            .map_err(|e| anyhow!("cannot publish {ns}/{which}: {e:?}"))
    }

    pub fn finger(&mut self, slot: usize, name: &str) -> Result<()> {
        let desired = self.joint_publisher(name, "desired")?;
        let actual = self.joint_publisher(name, "actual")?;
        if self.fingers.len() <= slot {
            self.fingers.resize_with(slot + 1, || None);
        }
        self.fingers[slot] = Some(Finger {
            name: name.to_string(),
            desired,
            actual,
            tau: [0.0; MAX_JOINTS],
            last_cmd: None,
            last_state: None,
            last_ref: None,
            misses_reported: 0,
        });
        Ok(())
    }

    pub fn gone(&mut self, slot: usize) {
        if let Some(f) = self.fingers.get_mut(slot) {
            *f = None;
        }
    }

    /// Publish what a row carries: the desired joints for a reference, the actual ones for a
    /// state; a command's torques become the next actual message's effort.
    pub fn row(&mut self, slot: usize, joints: usize, row: &Record) {
        let Some(Some(f)) = self.fingers.get_mut(slot) else {
            return;
        };
        let names = || (1..=joints).map(|k| format!("{}_j{k}", f.name)).collect();
        let anchor = self.anchor_ns;
        let header = |k: u64, published_ns: u64| Header {
            stamp: Time::from_nanos(anchor + published_ns as i64),
            frame_id: format!("k={k}"),
        };
        let sent = match row {
            Record::Ref(r) => {
                f.last_ref = Some(*r);
                let m = JointState {
                    header: header(r.k, r.stamp.published_ns),
                    name: names(),
                    position: r.z[..joints].to_vec(),
                    velocity: r.zd[..joints].to_vec(),
                    effort: Vec::new(),
                };
                Some(f.desired.publish(m).is_ok())
            }
            Record::State(s) => {
                f.last_state = Some(*s);
                let m = JointState {
                    header: header(s.s.k, s.stamp.published_ns),
                    name: names(),
                    position: s.s.q[..joints].to_vec(),
                    velocity: s.s.qd[..joints].to_vec(),
                    effort: f.tau[..joints].to_vec(),
                };
                Some(f.actual.publish(m).is_ok())
            }
            Record::Cmd(c) => {
                f.tau = c.c.tau;
                f.last_cmd = Some(*c);
                None
            }
            Record::Servo(_) => None,
        };
        match sent {
            Some(true) => self.published += 1,
            Some(false) => self.failed += 1,
            None => {}
        }
    }

    /// Once a second: every finger's latency stages on `/diagnostics`.
    pub fn tick(&mut self, dropped: u64) {
        if self.last_diagnostics.elapsed() < Duration::from_secs(1) {
            return;
        }
        self.last_diagnostics = Instant::now();
        let prefix = self.prefix.clone();
        let status: Vec<DiagnosticStatus> = self
            .fingers
            .iter_mut()
            .flatten()
            .map(|f| status_of(&prefix, f, dropped))
            .collect();
        if status.is_empty() {
            return;
        }
        let m = DiagnosticArray {
            header: Header {
                stamp: Time::now(),
                frame_id: String::new(),
            },
            status,
        };
        match self.diagnostics.publish(m) {
            Ok(()) => self.published += 1,
            Err(_) => self.failed += 1,
        }
    }
}

/// µs between two CLOCK_MONOTONIC stamps, as text ("n/a" when either is missing).
fn us(from: u64, to: u64) -> String {
    if from == 0 || to < from {
        return "n/a".into();
    }
    format!("{:.1}", (to - from) as f64 / 1e3)
}

fn status_of(prefix: &str, f: &mut Finger, dropped: u64) -> DiagnosticStatus {
    let kv = |key: &str, value: String| KeyValue {
        key: key.into(),
        value,
    };
    let mut values = Vec::new();
    let mut misses = 0;
    if let Some(c) = &f.last_cmd {
        let m = &c.c;
        values.push(kv(
            "reference → controller (µs)",
            us(m.origin_ns, m.received_ns),
        ));
        values.push(kv(
            "controller step (µs)",
            format!("{:.1}", m.solve_ns as f64 / 1e3),
        ));
        values.push(kv(
            "controller total (µs)",
            us(m.received_ns, c.stamp.published_ns),
        ));
        values.push(kv(
            "controller deadline misses",
            m.deadline_misses.to_string(),
        ));
        values.push(kv(
            "references lost by the controller",
            m.references_lost.to_string(),
        ));
        values.push(kv(
            "states lost by the controller",
            m.states_lost.to_string(),
        ));
        misses = m.deadline_misses;
    }
    if let Some(s) = &f.last_state {
        let x = &s.s;
        values.push(kv(
            "plant (µs)",
            us(x.command_received_ns, s.stamp.published_ns),
        ));
        values.push(kv("end to end (µs)", us(x.origin_ns, s.stamp.published_ns)));
    }
    if let Some(r) = &f.last_ref {
        values.push(kv(
            "reference-gen jitter (µs)",
            us(r.scheduled_ns, r.stamp.published_ns),
        ));
    }
    values.push(kv("samples dropped by the gateway", dropped.to_string()));
    let late = misses > f.misses_reported;
    f.misses_reported = misses;
    DiagnosticStatus {
        level: late as u8,
        name: format!("hand/{prefix}/{}", f.name),
        message: if late { "deadline misses" } else { "ok" }.into(),
        hardware_id: f.name.clone(),
        values,
    }
}
