//! iceoryx2 plumbing shared by every process (docs/architecture.md §2, §8): one node per process with
//! signal handling left to `ctrlc`, one publish-subscribe service per stream named
//! `<prefix>/<finger>/<stream>` paired with an event service of the same name, samples written
//! in place and stamped, subscribers that take the newest sample and count sequence gaps.

use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use thiserror::Error;

use crate::config::Wake;
use crate::msg::Stamp;

pub use crate::probe::in_transport;
use crate::probe::Transport;

/// The service flavour used everywhere: inter-process, single-threaded ports.
pub type Svc = ipc::Service;
/// A node of the project's iceoryx2 service type.
pub type SvcNode = Node<Svc>;

/// The iceoryx2 release the project is built and tested with (the `Cargo.lock` pin; a test
/// checks the two agree).
pub const ICEORYX2_VERSION: &str = "0.10.0";

/// Depth of a recording subscriber's buffer (samples).
pub const RECORD_BUFFER: usize = 256;
/// Depth of the buffer of a consumer in the chain that takes every sample in order (the
/// controller's references and states, the plant's and the bridge's commands): a burst after
/// a stalled period (a late publisher catching up, two samples in one period) loses none.
pub const IN_ORDER_BUFFER: usize = 8;
/// Samples a stream's publisher keeps for a subscriber that connects after them and asks for
/// them (`hand record` started before a set: it subscribes while the set starts, and the set
/// may have published its first samples by then). Every consumer in the set asks for none, so
/// a restarted one starts from the next sample, as without a history.
pub const HISTORY: usize = 64;

/// How long [`Inlet::wait`] pauses on an inlet that does not listen to events (a recorder or
/// monitor of a spinning set): at 10 kHz a tenth of [`RECORD_BUFFER`] arrives meanwhile.
pub const POLL_PAUSE: Duration = Duration::from_millis(1);
/// Subscribers a stream admits unless the configuration says otherwise (`ipc.max_subscribers`).
pub const DEFAULT_MAX_SUBSCRIBERS: usize = 8;
/// One publisher per stream: a second set on a live prefix cannot join it.
const MAX_PUBLISHERS: usize = 1;
/// Nodes a service admits beyond its subscribers (the publisher's, and room for a restart).
const EXTRA_NODES: usize = 4;

/// Failures of the shared-memory transport; each names the service.
#[derive(Debug, Error)]
pub enum IpcError {
    #[error("cannot create the iceoryx2 node `{node}`: {source}")]
    Node {
        node: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("service `{service}`: {what}: {source}")]
    Service {
        service: String,
        what: &'static str,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("timed out after {waited:.1} s waiting for {needed} on `{service}` ({hint})")]
    PeerTimeout {
        service: String,
        needed: String,
        waited: f64,
        hint: String,
    },
    #[error("service `{service}` exists with other attributes ({theirs}) than this process requires ({ours}): a set with another configuration or build runs on this prefix; stop it or choose another prefix")]
    Attributes {
        service: String,
        theirs: String,
        ours: String,
    },
    #[error("stopped while waiting for peers")]
    Stopped,
}

fn svc_err<E>(service: &str, what: &'static str, e: E) -> IpcError
where
    E: std::error::Error + Send + Sync + 'static,
{
    IpcError::Service {
        service: service.to_string(),
        what,
        source: Box::new(e),
    }
}

mod bus;
pub use bus::{Bus, Shape, Stream};

mod attributes;
pub use attributes::{attributes_of, ATTR_JOINTS, ATTR_LAYOUT, ATTR_PERIOD, ATTR_UNITS};

mod inspect;
mod node;
mod outlet;
pub use outlet::Outlet;
mod peers;
mod trust;
pub use peers::{wait_for_peers, Probe};

pub use inspect::{dead_nodes, reclaim_dead_nodes, services_under};

pub use node::{named_node, node, pinned_config, set_node_timeout, within_node_timeout};

type PubSub<T> = publish_subscribe::PortFactory<Svc, T, Stamp>;

/// Open or create a service, retrying briefly while another process is creating it.
fn retry_open<S, E: std::error::Error + Send + Sync + 'static>(
    bus: &Bus,
    stream: Stream,
    what: &'static str,
    open: impl Fn(&ServiceName) -> Result<S, E>,
) -> Result<S, IpcError> {
    let name = bus.service_name(stream);
    let sname = ServiceName::new(&name).map_err(|e| svc_err(&name, "bad service name", e))?;
    let mut attempt = 0;
    loop {
        match open(&sname) {
            Ok(s) => return Ok(s),
            Err(e) if attempt == 49 => return Err(svc_err(&name, what, e)),
            Err(_) => {
                attempt += 1;
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
}

/// Open or create the pub-sub service of a stream.
fn open_pubsub<T>(node: &Node<Svc>, bus: &Bus, stream: Stream) -> Result<PubSub<T>, IpcError>
where
    T: Debug + ZeroCopySend + 'static,
{
    let verifier = attributes::verifier(bus, stream)?;
    retry_open(
        bus,
        stream,
        "cannot open or create the publish-subscribe service",
        |sname| {
            node.service_builder(sname)
                .publish_subscribe::<T>()
                .user_header::<Stamp>()
                .enable_safe_overflow(!bus.lossless)
                .history_size(HISTORY)
                .subscriber_max_buffer_size(RECORD_BUFFER)
                .subscriber_max_borrowed_samples(2)
                .max_subscribers(bus.max_subscribers)
                .max_publishers(MAX_PUBLISHERS)
                .max_nodes(bus.max_subscribers + EXTRA_NODES)
                .open_or_create_with_attributes(&verifier)
        },
    )
    .map_err(|e| attributes::explain::<T>(e, node, bus, stream))
}

/// Open or create the event service paired with a stream.
fn open_event(
    node: &Node<Svc>,
    bus: &Bus,
    stream: Stream,
) -> Result<event::PortFactory<Svc>, IpcError> {
    retry_open(
        bus,
        stream,
        "cannot open or create the event service",
        |sname| {
            node.service_builder(sname)
                .event()
                .max_notifiers(MAX_PUBLISHERS)
                .max_listeners(bus.max_subscribers)
                .max_nodes(bus.max_subscribers + EXTRA_NODES)
                .open_or_create()
        },
    )
}

/// A lossless publisher waiting on a full subscriber retries every [`RETRY_PAUSE`] and looks
/// for dead nodes every this many retries (about every 100 ms).
const DEAD_CHECK_EVERY: u64 = 2000;
const RETRY_PAUSE: Duration = Duration::from_micros(50);

/// The backpressure handler of a lossless (lockstep) publisher: wait for a subscriber whose
/// buffer is full, as lockstep must, but every [`DEAD_CHECK_EVERY`] retries reclaim dead
/// nodes. A subscriber whose process died (a killed gateway, recorder or monitor) then leaves
/// the service and the send goes on, so a dead observer never stalls the set; a live one is
/// still waited for. Only called on a full buffer, never by a discard-data publisher.
fn wait_for_the_living(
    info: &iceoryx2::port::BackpressureInfo,
) -> iceoryx2::port::BackpressureAction {
    if info.retries % DEAD_CHECK_EVERY == DEAD_CHECK_EVERY - 1 {
        reclaim_dead_nodes();
    } else {
        std::thread::sleep(RETRY_PAUSE);
    }
    iceoryx2::port::BackpressureAction::Retry
}

/// A sample received from a stream, with its stamp.
pub type Received<T> = Sample<Svc, T, Stamp>;

/// The receiving end of a stream: newest sample wins, gaps are counted.
pub struct Inlet<T: Debug + ZeroCopySend + 'static> {
    name: String,
    service: PubSub<T>,
    subscriber: Subscriber<Svc, T, Stamp>,
    /// The stream's wake-up events, for a consumer that blocks on them (`ipc.wake = "event"`).
    /// A polling consumer has none: a publisher then has nobody to signal on its account
    /// (measured no faster in `hand bench ipc` on the development VM, but never slower).
    listener: Option<Listener<Svc>>,
    next_seq: Option<u64>,
    /// The publisher the sequence numbers come from (a new one starts its own sequence).
    origin: Option<iceoryx2::identifiers::UniquePublisherId>,
    /// Samples received and sequence numbers skipped so far.
    pub received: u64,
    pub lost: u64,
    /// Samples dropped for a sequence number already seen (repeated or out of order).
    pub out_of_order: u64,
    /// Whose samples are taken (everyone's unless [`Inlet::trust_only`]).
    trust: trust::Trust,
    /// A buffer of one sample: the newest is the one pending.
    single: bool,
}

impl<T: Debug + ZeroCopySend + 'static> Inlet<T> {
    /// The service's attributes (`hand.layout`, `hand.units`, `hand.joints`, `hand.period_s`)
    /// as `(key, value)` pairs.
    pub fn attributes(&self) -> Vec<(String, String)> {
        attributes_of(self.service.attributes())
    }

    /// `buffer` 1 for "newest wins", [`RECORD_BUFFER`] to see every sample. The inlet listens
    /// to the stream's events ([`Inlet::wait`] blocks on them).
    pub fn open(
        node: &Node<Svc>,
        bus: &Bus,
        stream: Stream,
        buffer: usize,
    ) -> Result<Self, IpcError> {
        Self::open_for(node, bus, stream, buffer, Wake::Event)
    }

    /// As [`Inlet::open`] for a consumer that wakes up by `wake`: only `event` listens to the
    /// stream's events; a spinning or hybrid consumer polls, and its [`Inlet::wait`] sleeps.
    pub fn open_for(
        node: &Node<Svc>,
        bus: &Bus,
        stream: Stream,
        buffer: usize,
        wake: Wake,
    ) -> Result<Self, IpcError> {
        let service = open_pubsub::<T>(node, bus, stream)?;
        let events = open_event(node, bus, stream)?;
        let events = (wake == Wake::Event).then_some(&events);
        Self::assemble(bus.service_name(stream), service, events, buffer, 0)
    }

    /// Subscribe passively to an existing stream, demanding nothing of its settings (a monitor
    /// must neither create a service nor impose its quality of service, and polls: it adds no
    /// listener the publisher would have to signal). Fails while the service does not exist.
    pub fn open_existing(
        node: &Node<Svc>,
        bus: &Bus,
        stream: Stream,
        buffer: usize,
    ) -> Result<Self, IpcError> {
        let (name, service) = Self::existing(node, bus, stream)?;
        Self::assemble(name, service, None, buffer, 0)
    }

    /// As [`Inlet::open_existing`], and receive on connecting the samples the publisher kept
    /// (up to [`HISTORY`], as many as the service keeps and `buffer` holds): a recorder
    /// started before the set has its first samples even when it connects after them.
    pub fn open_existing_with_history(
        node: &Node<Svc>,
        bus: &Bus,
        stream: Stream,
        buffer: usize,
    ) -> Result<Self, IpcError> {
        let (name, service) = Self::existing(node, bus, stream)?;
        let kept = service.static_config().history_size();
        let history = HISTORY.min(kept).min(buffer.clamp(1, RECORD_BUFFER));
        Self::assemble(name, service, None, buffer, history)
    }

    /// The existing pub-sub service of `stream`, opened demanding nothing of its settings.
    fn existing(
        node: &Node<Svc>,
        bus: &Bus,
        stream: Stream,
    ) -> Result<(String, PubSub<T>), IpcError> {
        let _t = Transport::enter();
        let name = bus.service_name(stream);
        let sname = ServiceName::new(&name).map_err(|e| svc_err(&name, "bad service name", e))?;
        let service = node
            .service_builder(&sname)
            .publish_subscribe::<T>()
            .user_header::<Stamp>()
            .open()
            .map_err(|e| svc_err(&name, "cannot open the publish-subscribe service", e))?;
        Ok((name, service))
    }

    /// The subscriber and listener on opened services; the subscriber receives `history` of
    /// the samples sent before it connected (0 for a consumer in the set).
    fn assemble(
        name: String,
        service: PubSub<T>,
        events: Option<&event::PortFactory<Svc>>,
        buffer: usize,
        history: usize,
    ) -> Result<Self, IpcError> {
        let subscriber = service
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, RECORD_BUFFER))
            .history_request(history)
            .create()
            .map_err(|e| svc_err(&name, "cannot create the subscriber", e))?;
        let listener = match events {
            Some(events) => Some(
                events
                    .listener_builder()
                    .create()
                    .map_err(|e| svc_err(&name, "cannot create the listener", e))?,
            ),
            None => None,
        };
        Ok(Inlet {
            name,
            service,
            subscriber,
            listener,
            next_seq: None,
            origin: None,
            received: 0,
            lost: 0,
            out_of_order: 0,
            trust: trust::Trust::default(),
            single: buffer <= 1,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Connect to every publisher there is now (what the first receive would do): opening the
    /// connections maps the publishers' shared memory, milliseconds under `mlockall`. A loop
    /// that first did it on its first receive lost the first samples to it (a buffer of one
    /// is overwritten by the next sample in the meantime), so it belongs in the set-up.
    pub fn connect(&self) -> Result<(), IpcError> {
        self.subscriber
            .update_connections()
            .map_err(|e| svc_err(&self.name, "cannot connect to the publishers", e))
    }

    /// Whether a sample is pending (nothing is received).
    pub fn has_pending(&self) -> Result<bool, IpcError> {
        let _t = Transport::enter();
        self.subscriber
            .has_samples()
            .map_err(|e| svc_err(&self.name, "cannot look for samples", e))
    }

    /// Publishers currently connected.
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// The stream's publisher, if it has one (a restarted process has a new one, even when the
    /// count never dropped to zero in between).
    pub fn publisher(&self) -> Option<iceoryx2::identifiers::UniquePublisherId> {
        // iceoryx2 allocates a snapshot of its publisher list here.
        let _t = Transport::enter();
        let mut id = None;
        self.service.dynamic_config().list_publishers(|p| {
            id = Some(p.publisher_id);
            CallbackProgression::Stop
        });
        id
    }

    /// Count a sample from `origin`; false (and counted) when its sequence number was already
    /// passed: the sample is repeated or out of order and is not used.
    fn count(&mut self, stamp: &Stamp, origin: iceoryx2::identifiers::UniquePublisherId) -> bool {
        self.received += 1;
        if self.origin != Some(origin) {
            // A new publisher (a restarted process): its own sequence from its first sample.
            self.origin = Some(origin);
            self.next_seq = None;
        }
        if let Some(expected) = self.next_seq {
            if stamp.seq < expected {
                self.out_of_order += 1;
                return false;
            }
            self.lost += stamp.seq - expected;
        }
        self.next_seq = Some(stamp.seq.saturating_add(1));
        true
    }

    /// Receive everything pending and return the newest sample (older ones are released).
    pub fn newest(&mut self) -> Result<Option<Sample<Svc, T, Stamp>>, IpcError> {
        if self.single {
            // At most one sample is pending: no second, empty receive to find that out (it
            // costs the connection update and the queue read on every period).
            return self.oldest();
        }
        let mut newest = None;
        while let Some(s) = self.oldest()? {
            newest = Some(s);
        }
        Ok(newest)
    }

    /// The oldest pending sample, if any (repeated or out-of-order ones passed over, counted):
    /// a consumer that takes every sample in order, with a buffer of more than one.
    pub fn oldest(&mut self) -> Result<Option<Sample<Svc, T, Stamp>>, IpcError> {
        let _t = Transport::enter();
        loop {
            match self.subscriber.receive() {
                Ok(Some(s)) => {
                    let stamp = *s.user_header();
                    if self.vet(s.origin()) && self.count(&stamp, s.origin()) {
                        return Ok(Some(s));
                    }
                }
                Ok(None) => return Ok(None),
                Err(e) => return Err(svc_err(&self.name, "cannot receive", e)),
            }
        }
    }

    /// The oldest pending sample, as [`oldest`](Self::oldest), but not one that `stale` judges
    /// too old while a newer one is pending: those are released and counted lost (not
    /// received), so a consumer that fell behind catches up rather than answering ever older
    /// samples. The newest pending sample is returned even when stale.
    pub fn oldest_fresh(
        &mut self,
        stale: impl Fn(&T) -> bool,
    ) -> Result<Option<Sample<Svc, T, Stamp>>, IpcError> {
        let Some(mut s) = self.oldest()? else {
            return Ok(None);
        };
        while stale(s.payload()) {
            match self.oldest()? {
                Some(next) => {
                    // Received but not used: lost to the consumer, not counted as received,
                    // so received and lost still add up to what was sent.
                    self.received -= 1;
                    self.lost += 1;
                    s = next;
                }
                None => break,
            }
        }
        Ok(Some(s))
    }

    /// Receive everything pending, in order, handing each sample to `each`.
    pub fn drain(&mut self, mut each: impl FnMut(&Stamp, &T)) -> Result<usize, IpcError> {
        let mut n = 0;
        while let Some(s) = self.oldest()? {
            each(s.user_header(), s.payload());
            n += 1;
        }
        Ok(n)
    }

    /// Block until the stream's publisher signals (or `timeout`), draining the wake-ups. A
    /// zero timeout only drains (iceoryx2's socket-based wait would block forever on zero).
    pub fn wait(&self, timeout: Duration) -> Result<(), IpcError> {
        let Some(listener) = &self.listener else {
            // A polling inlet: pause briefly, the caller polls again.
            std::thread::sleep(timeout.min(POLL_PAUSE));
            return Ok(());
        };
        let _t = Transport::enter();
        let r = if timeout.is_zero() {
            listener.try_wait(|_| {})
        } else {
            listener.timed_wait(|_| {}, timeout)
        };
        match r {
            Ok(_) => Ok(()),
            // A signal (the supervisor's stop request) ends the wait early: not a failure.
            Err(ListenerWaitError::InterruptSignal) => Ok(()),
            Err(e) => Err(svc_err(&self.name, "cannot wait for events", e)),
        }
    }
}
