//! The attributes every stream's service carries (iceoryx2 service attributes, which
//! `iox2 service details` lists): the sample layout version, the payload's units and, for a set's
//! own members, the finger's joints and the period. The first member to open a service creates it
//! with them and every later one requires them, so a process started with another configuration
//! on a live prefix is refused with a message naming what differs.

use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeSet, AttributeValue, AttributeVerifier};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

use super::{svc_err, Bus, IpcError, Stream, Svc};
use crate::msg::{Stamp, LAYOUT_VERSION};

/// The layout version of the samples ([`LAYOUT_VERSION`], as in the type names `hand::v3::…`).
pub const ATTR_LAYOUT: &str = "hand.layout";
/// Joints of the finger (the samples' arrays hold `MAX_JOINTS`; the first `joints` are used).
pub const ATTR_JOINTS: &str = "hand.joints";
/// Period of the set, seconds.
pub const ATTR_PERIOD: &str = "hand.period_s";
/// Units of the payload's fields.
pub const ATTR_UNITS: &str = "hand.units";

/// The units of a stream's fields, as its attribute says them.
pub fn units(stream: Stream) -> &'static str {
    match stream {
        Stream::Reference => {
            "t, spacing, tf s; z rad; zd rad/s; zdd rad/s^2; stamps ns CLOCK_MONOTONIC"
        }
        Stream::State => "t s; q rad; qd rad/s; stamps ns CLOCK_MONOTONIC",
        Stream::Command => "t s; tau N m; solve_ns ns; stamps ns CLOCK_MONOTONIC",
        Stream::Servo => "pulses us; stamps ns CLOCK_MONOTONIC",
    }
}

/// The attributes a member of `bus` requires of (and creates) the service of `stream`.
pub fn required(bus: &Bus, stream: Stream) -> Vec<(&'static str, String)> {
    let mut pairs = vec![
        (ATTR_LAYOUT, LAYOUT_VERSION.to_string()),
        (ATTR_UNITS, units(stream).to_string()),
    ];
    if let Some(s) = bus.shape {
        pairs.push((ATTR_JOINTS, s.joints.to_string()));
        pairs.push((ATTR_PERIOD, s.period.to_string()));
    }
    pairs
}

pub(super) fn verifier(bus: &Bus, stream: Stream) -> Result<AttributeVerifier, IpcError> {
    let name = bus.service_name(stream);
    let mut v = AttributeVerifier::new();
    for (k, val) in required(bus, stream) {
        let key = AttributeKey::try_from(k).map_err(|e| svc_err(&name, "bad attribute key", e))?;
        let value = AttributeValue::try_from(val.as_str())
            .map_err(|e| svc_err(&name, "bad attribute value", e))?;
        v = v
            .require(&key, &value)
            .map_err(|e| svc_err(&name, "too many attributes", e))?;
    }
    Ok(v)
}

/// Every attribute of a set as `key=value` pairs, in the set's order.
pub fn attributes_of(set: &AttributeSet) -> Vec<(String, String)> {
    set.iter()
        .map(|a| (a.key().to_string(), a.value().to_string()))
        .collect()
}

/// Whether `e` is iceoryx2's refusal of the attributes.
fn incompatible(e: &IpcError) -> bool {
    let IpcError::Service { source, .. } = e else {
        return false;
    };
    matches!(
        source.downcast_ref::<PublishSubscribeOpenOrCreateError>(),
        Some(
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::IncompatibleAttributes
            )
        )
    )
}

/// `e` with what differs when the service exists with other attributes: the service's
/// attributes read through a plain open beside the ones required.
pub(super) fn explain<T>(e: IpcError, node: &Node<Svc>, bus: &Bus, stream: Stream) -> IpcError
where
    T: std::fmt::Debug + ZeroCopySend + 'static,
{
    if !incompatible(&e) {
        return e;
    }
    let name = bus.service_name(stream);
    let theirs = ServiceName::new(&name).ok().and_then(|s| {
        node.service_builder(&s)
            .publish_subscribe::<T>()
            .user_header::<Stamp>()
            .open()
            .ok()
            .map(|f| attributes_of(f.attributes()))
    });
    let show = |v: &[(String, String)]| {
        v.iter()
            .filter(|(k, _)| k != ATTR_UNITS)
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut ours: Vec<(String, String)> = required(bus, stream)
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    // In iceoryx2's order (sorted), so the two lists read side by side.
    ours.sort();
    IpcError::Attributes {
        service: name,
        theirs: theirs.map_or("unreadable".into(), |t| show(&t)),
        ours: show(&ours),
    }
}
