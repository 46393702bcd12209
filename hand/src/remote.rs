//! A set seen from another machine through `hand gateway`: a Zenoh client session subscribed to
//! `hand/<prefix>/…` (samples in the gateway's binary layout) and to its liveliness tokens
//! (which processes run, whether the gateway does). Used by `hand record --zenoh` and
//! `hand monitor --zenoh`; it declares nothing a gateway would take input from.

use std::collections::BTreeSet;
use std::time::Duration;

use anyhow::{anyhow, Result};
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use record::keys;
use record::rows::Record;
use record::wire::{self, Head};

pub use record::keys::client_config;

/// Samples queued between the network and the reader (a second of four streams at 2 kHz).
const QUEUE: usize = 8192;

/// One sample of a remote set.
pub struct RemoteSample {
    pub finger: String,
    pub head: Head,
    pub row: Record,
}

pub struct RemoteSet {
    _session: Session,
    samples: Subscriber<FifoChannelHandler<Sample>>,
    alive: Subscriber<FifoChannelHandler<Sample>>,
    prefix: String,
    /// Liveliness tokens alive under `hand/<prefix>/`.
    tokens: BTreeSet<String>,
    /// Messages that were not samples of the documented layout, and why the first was not.
    pub undecodable: u64,
    pub first_error: Option<String>,
    /// Samples refused as untrusted (no gateway alive, a value that is not finite, a message
    /// out of the gateway's sequence on its key), and why the first was.
    pub rejected: u64,
    pub first_rejection: Option<String>,
    /// Per key, the `sent_before` of the last sample taken.
    last_sent: std::collections::HashMap<String, u64>,
    waited_for_gateway: bool,
}

impl RemoteSet {
    /// Connect and subscribe to the samples of `finger` (every finger for None).
    pub fn open(
        config: zenoh::Config,
        endpoint: &str,
        prefix: &str,
        finger: Option<&str>,
    ) -> Result<Self> {
        let session = zenoh::open(config).wait().map_err(|e| {
            anyhow!("cannot reach a Zenoh peer at {endpoint} ({e}): is `hand gateway` running there, and listening on that address?")
        })?;
        let key = keys::samples_of(prefix, finger);
        let samples = session
            .declare_subscriber(key.clone())
            .with(FifoChannel::new(QUEUE))
            .wait()
            .map_err(|e| anyhow!("cannot subscribe to {key}: {e}"))?;
        let alive = session
            .liveliness()
            .declare_subscriber(keys::all_of(prefix))
            .history(true)
            .wait()
            .map_err(|e| anyhow!("cannot subscribe to the liveliness of hand/{prefix}: {e}"))?;
        Ok(RemoteSet {
            _session: session,
            samples,
            alive,
            prefix: prefix.to_string(),
            tokens: BTreeSet::new(),
            undecodable: 0,
            first_error: None,
            rejected: 0,
            first_rejection: None,
            last_sent: std::collections::HashMap::new(),
            waited_for_gateway: false,
        })
    }

    /// The next sample (waiting up to `timeout`); the gateway's status and anything that does
    /// not decode are passed over (counted), and so is anything untrusted (see
    /// [`rejected`](Self::rejected)): a sample is taken only while the gateway's token is
    /// alive, with finite values, and later in the gateway's sequence on its key than the last.
    pub fn next(&mut self, timeout: Duration) -> Option<RemoteSample> {
        self.update_alive();
        let mut wait = timeout;
        loop {
            let sample = self.samples.recv_timeout(wait).ok().flatten()?;
            wait = Duration::ZERO;
            let key = sample.key_expr().as_str().to_string();
            let Some(finger) = keys::finger_of(&self.prefix, &key) else {
                continue;
            };
            match wire::decode(&sample.payload().to_bytes()) {
                Ok((head, row)) => match self.trusted(&key, &head) {
                    Ok(()) => return Some(RemoteSample { finger, head, row }),
                    Err(why) => self.reject(format!("{key}: {why}")),
                },
                Err(e @ wire::WireError::NonFinite(_)) => self.reject(format!("{key}: {e}")),
                Err(e) => {
                    self.undecodable += 1;
                    self.first_error
                        .get_or_insert_with(|| format!("{key}: {e}"));
                }
            }
        }
    }

    fn reject(&mut self, why: String) {
        self.rejected += 1;
        self.first_rejection.get_or_insert(why);
    }

    /// Whether a decoded sample can be taken: the gateway is alive and the sample comes after
    /// the last one taken on its key (a replay or a second publisher is out of sequence).
    fn trusted(&mut self, key: &str, head: &Head) -> Result<(), String> {
        if !self.gateway_alive() && !self.await_first_gateway() {
            return Err("no gateway is alive on this prefix".into());
        }
        match self.last_sent.get_mut(key) {
            Some(last) if head.sent_before <= *last => Err(format!(
                "out of the gateway's sequence ({} after {last})",
                head.sent_before
            )),
            Some(last) => {
                *last = head.sent_before;
                Ok(())
            }
            None => {
                self.last_sent.insert(key.to_string(), head.sent_before);
                Ok(())
            }
        }
    }

    /// Take the liveliness changes that came.
    fn update_alive(&mut self) {
        while let Ok(Some(s)) = self.alive.try_recv() {
            let key = s.key_expr().as_str().to_string();
            match s.kind() {
                SampleKind::Put => self.tokens.insert(key),
                SampleKind::Delete => self.tokens.remove(&key),
            };
        }
    }

    /// Once, before any gateway has been seen: wait up to 200 ms for its token (a sample can
    /// overtake the token's announcement at start). Whether it is alive.
    fn await_first_gateway(&mut self) -> bool {
        if std::mem::replace(&mut self.waited_for_gateway, true) {
            return false;
        }
        let start = std::time::Instant::now();
        while start.elapsed() < Duration::from_millis(200) {
            if self.gateway_alive() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    /// Whether the gateway's own token is alive.
    pub fn gateway_alive(&mut self) -> bool {
        self.update_alive();
        self.tokens.contains(&keys::gateway_token(&self.prefix))
    }

    /// The processes alive behind `finger` (their tokens' last chunk).
    pub fn processes(&mut self, finger: &str) -> Vec<String> {
        self.update_alive();
        self.tokens
            .iter()
            .filter_map(|t| keys::process_of(&self.prefix, finger, t))
            .map(str::to_string)
            .collect()
    }

    /// The fingers with a process alive: the five-finger hand's in anatomical order, then any
    /// others by name.
    pub fn fingers(&mut self) -> Vec<String> {
        self.update_alive();
        let mut out: Vec<String> = self
            .tokens
            .iter()
            .filter_map(|t| keys::finger_of_token(&self.prefix, t))
            .map(str::to_string)
            .collect();
        record::fingers::rank_fingers(&mut out);
        out
    }
}
