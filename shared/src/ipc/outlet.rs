//! The sending end of a stream: loan, fill in place, stamp, send, notify.
//!
//! A publish writes into a sample its process may have loaned ahead ([`Outlet::loan_ahead`],
//! and [`Outlet::connect`] for the first): loaning reclaims the samples the subscribers
//! released, reading what their cores wrote, about a microsecond in a running set, which a
//! loan ahead takes off the path from a loop's input to its output. A loop loans ahead where
//! the stream's consumers are not reading (right after a send it would slow their receive as
//! much as it spares the next publish: docs/benchmarks.md).

use std::fmt::Debug;
use std::mem::MaybeUninit;

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use iceoryx2::service::port_factory::event;

use super::{
    open_event, open_pubsub, svc_err, wait_for_the_living, Bus, IpcError, PubSub, Stream, Svc,
};
use crate::clock::monotonic_ns;
use crate::msg::Stamp;
use crate::probe::Transport;

/// The sending end of a stream.
pub struct Outlet<T: Debug + ZeroCopySend + 'static> {
    /// The sample the next publish writes into, loaned ahead (none before the first connect,
    /// or when the loan ahead failed: the publish then loans, and reports its failure).
    ready: Option<Loaned<T>>,
    /// The next publish's sample, written ahead of its deadline ([`Outlet::stage`]).
    staged: Option<SampleMut<Svc, T, Stamp>>,
    name: String,
    service: PubSub<T>,
    publisher: Publisher<Svc, T, Stamp>,
    events: event::PortFactory<Svc>,
    notifier: Notifier<Svc>,
    seq: u64,
}

/// A sample loaned for writing, its payload uninitialised.
type Loaned<T> = SampleMutUninit<Svc, MaybeUninit<T>, Stamp>;

impl<T: Debug + ZeroCopySend + PlacementDefault + 'static> Outlet<T> {
    pub fn open(node: &Node<Svc>, bus: &Bus, stream: Stream) -> Result<Self, IpcError> {
        let name = bus.service_name(stream);
        let service = open_pubsub::<T>(node, bus, stream)?;
        let strategy = if bus.lossless {
            BackpressureStrategy::RetryUntilDelivered
        } else {
            BackpressureStrategy::DiscardData
        };
        let publisher = service
            .publisher_builder()
            .max_loaned_samples(1)
            .backpressure_strategy(strategy)
            .set_backpressure_handler(wait_for_the_living)
            .create()
            .map_err(|e| svc_err(&name, "cannot create the publisher", e))?;
        let events = open_event(node, bus, stream)?;
        let notifier = events
            .notifier_builder()
            .create()
            .map_err(|e| svc_err(&name, "cannot create the notifier", e))?;
        Ok(Outlet {
            ready: None,
            staged: None,
            name,
            service,
            publisher,
            events,
            notifier,
            seq: 0,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Subscribers currently connected.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Loan a sample, default it in place, let `fill` write the payload in place, stamp it and
    /// send it, then wake the listeners. Returns the sequence number used.
    pub fn publish(&mut self, fill: impl FnOnce(&mut T)) -> Result<u64, IpcError> {
        let sample = self.filled(fill)?;
        self.send(sample)
    }

    /// A loaned sample, defaulted in place, then written by `fill`.
    fn filled(&mut self, fill: impl FnOnce(&mut T)) -> Result<SampleMut<Svc, T, Stamp>, IpcError> {
        let mut sample = self.loan()?;
        // SAFETY: placement_default initialises every field of the payload in place (the types
        // are plain old data); only then is the sample marked initialised.
        let mut sample = unsafe {
            T::placement_default(sample.payload_mut().as_mut_ptr());
            sample.assume_init()
        };
        fill(sample.payload_mut());
        Ok(sample)
    }

    /// Publish a copy of `value` (written once into the loaned sample: no default first),
    /// with `patch` applied in place; as [`Outlet::publish`] otherwise. For a payload computed
    /// ahead of its deadline.
    pub fn publish_copy(&mut self, value: &T, patch: impl FnOnce(&mut T)) -> Result<u64, IpcError>
    where
        T: Copy,
    {
        let mut sample = self.loan()?;
        // SAFETY: the copy initialises the whole payload (T is Copy: plain old data, no drop);
        // only then is the sample marked initialised.
        let mut sample = unsafe {
            std::ptr::copy_nonoverlapping(value, sample.payload_mut().as_mut_ptr(), 1);
            sample.assume_init()
        };
        patch(sample.payload_mut());
        self.send(sample)
    }

    /// Write a copy of `value` into the next publish's sample now, ahead of its deadline, so
    /// that [`Outlet::publish_staged`] then only patches and sends it: a copy of a large sample
    /// (a reference's preview window: 12 KiB, about a microsecond) off the path from the
    /// deadline to the consumers. A failed loan is not reported: the publish copies then.
    pub fn stage(&mut self, value: &T)
    where
        T: Copy,
    {
        let Ok(mut sample) = self.loan() else {
            return;
        };
        // SAFETY: as in `publish_copy`: the copy initialises the whole payload.
        self.staged = Some(unsafe {
            std::ptr::copy_nonoverlapping(value, sample.payload_mut().as_mut_ptr(), 1);
            sample.assume_init()
        });
    }

    /// Publish `value`, the copy [`Outlet::stage`] wrote ahead if there is one (it must have
    /// been given this `value`), else a new copy; `patch` applied in place, as
    /// [`Outlet::publish_copy`] otherwise.
    pub fn publish_staged(&mut self, value: &T, patch: impl FnOnce(&mut T)) -> Result<u64, IpcError>
    where
        T: Copy,
    {
        match self.staged.take() {
            Some(mut sample) => {
                patch(sample.payload_mut());
                self.send(sample)
            }
            None => self.publish_copy(value, patch),
        }
    }

    /// Write the next publish's sample now as [`Outlet::publish`] would (defaulted, then
    /// `fill`), but keep it until [`Outlet::send_staged`]: a payload ready before its deadline,
    /// sent at it.
    pub fn write_staged(&mut self, fill: impl FnOnce(&mut T)) -> Result<(), IpcError> {
        self.staged = Some(self.filled(fill)?);
        Ok(())
    }

    /// Send the sample [`Outlet::write_staged`] (or [`Outlet::stage`]) wrote, if one waits:
    /// its sequence number, or None when none did.
    pub fn send_staged(&mut self) -> Result<Option<u64>, IpcError> {
        match self.staged.take() {
            Some(sample) => self.send(sample).map(Some),
            None => Ok(None),
        }
    }

    /// A sample loaned for writing, its payload uninitialised: the one loaned ahead, or a new
    /// loan (a sample staged and not sent is released first: one is lent at a time).
    fn loan(&mut self) -> Result<Loaned<T>, IpcError> {
        self.staged = None;
        if let Some(sample) = self.ready.take() {
            return Ok(sample);
        }
        let _t = Transport::enter();
        self.publisher
            .loan_uninit()
            .map_err(|e| svc_err(&self.name, "cannot loan a sample", e))
    }

    /// Loan the next publish's sample now, if it is not yet. A failure here is not reported:
    /// the publish loans again and reports its own.
    pub fn loan_ahead(&mut self) {
        if self.ready.is_none() && self.staged.is_none() {
            let _t = Transport::enter();
            self.ready = self.publisher.loan_uninit().ok();
        }
    }

    /// Stamp and send a filled sample, then wake the listeners.
    fn send(&mut self, mut sample: SampleMut<Svc, T, Stamp>) -> Result<u64, IpcError> {
        let _t = Transport::enter();
        let seq = self.seq;
        *sample.user_header_mut() = Stamp {
            seq,
            published_ns: monotonic_ns(),
        };
        sample
            .send()
            .map_err(|e| svc_err(&self.name, "cannot send", e))?;
        self.seq += 1;
        // Only a consumer waking by `event` listens; the others poll. Asking costs a read of a
        // count that changes only when a listener comes or goes, notifying none costs about
        // 0.3 µs in a running set. A listener that comes between the two misses this one
        // wake-up, and its timed wait looks anyway.
        if self.events.dynamic_config().number_of_listeners() > 0 {
            self.notifier
                .notify()
                .map_err(|e| svc_err(&self.name, "cannot notify", e))?;
        }
        Ok(seq)
    }

    /// Connect to every subscriber there is now (what the first send would do): opening the
    /// connections maps shared memory, milliseconds under `mlockall`, which belongs in the
    /// set-up, not in the first period. The first publish's sample is loaned here too.
    pub fn connect(&mut self) -> Result<(), IpcError> {
        self.publisher
            .update_connections()
            .map_err(|e| svc_err(&self.name, "cannot connect to the subscribers", e))?;
        self.loan_ahead();
        Ok(())
    }

    /// Samples sent so far.
    pub fn sent(&self) -> u64 {
        self.seq
    }
}
