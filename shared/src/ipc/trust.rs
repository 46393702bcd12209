//! Whose samples an inlet takes. iceoryx2 lets any process of the same user publish on a
//! service whose publisher slot is free (while a supervisor restarts the process that held
//! it, say). A recorder of a set therefore takes samples only from the set's own processes:
//! each sample's publisher is looked up once (its node's PID, from the service's list of
//! publishers) and a sample from any other process is dropped and counted, never recorded.

use std::fmt::Debug;

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::prelude::*;

use super::{Inlet, Svc};
use crate::probe::Transport;

/// The PIDs an inlet takes samples from, and the last publisher vetted.
#[derive(Debug, Default)]
pub(super) struct Trust {
    pids: Option<Vec<u32>>,
    vetted: Option<(UniquePublisherId, bool)>,
    /// Samples dropped for a publisher outside `pids`.
    pub(super) foreign: u64,
}

impl<T: Debug + ZeroCopySend + 'static> Inlet<T> {
    /// Take samples only from publishers of these processes (a set's members); the others are
    /// dropped and counted ([`Inlet::foreign`]). Without a call, every publisher is taken.
    pub fn trust_only(&mut self, pids: &[u32]) {
        self.trust.pids = Some(pids.to_vec());
        self.trust.vetted = None;
    }

    /// Samples dropped for coming from a process outside those trusted.
    pub fn foreign(&self) -> u64 {
        self.trust.foreign
    }

    /// The PIDs of the stream's publishers (a dead one's too, until its node is reclaimed).
    pub fn publisher_pids(&self) -> Vec<u32> {
        let _t = Transport::enter();
        let mut pids = Vec::new();
        self.service.dynamic_config().list_publishers(|p| {
            if let Ok(pid) = p.node_id.pid::<Svc>() {
                pids.push(pid.value() as u32);
            }
            CallbackProgression::Continue
        });
        pids
    }

    /// Whether a sample from `origin` is taken (counted when not). A publisher that has left
    /// the service before its first sample was vetted cannot be told apart: not taken.
    pub(super) fn vet(&mut self, origin: UniquePublisherId) -> bool {
        let Some(pids) = &self.trust.pids else {
            return true;
        };
        let ok = match self.trust.vetted {
            Some((o, ok)) if o == origin => ok,
            _ => {
                let _t = Transport::enter();
                let mut pid = None;
                self.service.dynamic_config().list_publishers(|p| {
                    if p.publisher_id == origin {
                        pid = p.node_id.pid::<Svc>().ok().map(|p| p.value() as u32);
                        return CallbackProgression::Stop;
                    }
                    CallbackProgression::Continue
                });
                let ok = pid.is_some_and(|p| pids.contains(&p));
                self.trust.vetted = Some((origin, ok));
                ok
            }
        };
        self.trust.foreign += !ok as u64;
        ok
    }
}
