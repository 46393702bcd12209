//! Who is connected to a stream, and the wait at start for every peer a process needs.

use std::fmt::Debug;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use super::{open_pubsub, Bus, IpcError, PubSub, Stream, Svc};

/// A look at a stream's service without ports: who is connected.
pub struct Probe<T: Debug + ZeroCopySend + 'static> {
    name: String,
    service: PubSub<T>,
}

impl<T: Debug + ZeroCopySend + 'static> Probe<T> {
    pub fn open(node: &Node<Svc>, bus: &Bus, stream: Stream) -> Result<Self, IpcError> {
        Ok(Probe {
            name: bus.service_name(stream),
            service: open_pubsub::<T>(node, bus, stream)?,
        })
    }
    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }
}

/// Wait until every `(what, ready)` condition holds, polling; time out naming the first that
/// does not. `stop` aborts the wait.
pub fn wait_for_peers(
    conditions: &mut [(&str, &str, &str, &mut dyn FnMut() -> bool)],
    timeout: Duration,
    stop: &dyn Fn() -> bool,
) -> Result<(), IpcError> {
    let start = Instant::now();
    loop {
        let mut missing = None;
        for (i, (_, _, _, ready)) in conditions.iter_mut().enumerate() {
            if !ready() {
                missing = Some(i);
                break;
            }
        }
        let Some(i) = missing else { return Ok(()) };
        if stop() {
            return Err(IpcError::Stopped);
        }
        if start.elapsed() >= timeout {
            let (service, needed, hint, _) = &conditions[i];
            return Err(IpcError::PeerTimeout {
                service: service.to_string(),
                needed: needed.to_string(),
                waited: start.elapsed().as_secs_f64(),
                hint: hint.to_string(),
            });
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}
