//! The gateway's Zenoh side: one publisher per finger and stream on
//! `hand/<prefix>/<finger>/<stream>`, a liveliness token per running process on
//! `hand/<prefix>/<finger>/alive/<process>` and one for the gateway on `hand/<prefix>/gateway`,
//! and its counts once a second on `hand/<prefix>/gateway/status` (JSON). Every put drops
//! rather than waits when the network is congested. It declares no subscriber and no
//! queryable: nothing from the network reaches the set through it.

use anyhow::{anyhow, Context, Result};
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

use record::keys::{self, alive};
use record::rows::stream_index;
use record::rows::Record;
use record::wire;

/// One finger's publishers and tokens.
struct Finger {
    name: String,
    publishers: [Option<Publisher<'static>>; 4],
    /// Messages put on each stream's key.
    sent: [u64; 4],
    tokens: Vec<LivelinessToken>,
}

pub struct ZenohOut {
    session: Session,
    /// The configured listening endpoints (JSON), for the start line.
    pub listen: String,
    prefix: String,
    json: bool,
    rate_hz: u32,
    fingers: Vec<Option<Finger>>,
    _token: LivelinessToken,
    buf: Vec<u8>,
    /// Messages put, and puts Zenoh refused.
    pub published: u64,
    pub failed: u64,
}

impl ZenohOut {
    pub fn open(config: zenoh::Config, prefix: &str, rate_hz: u32, json: bool) -> Result<Self> {
        let listen = config
            .get_json("listen/endpoints")
            .unwrap_or_else(|_| "[]".into());
        let session = zenoh::open(config).wait().map_err(|e| {
            anyhow!(
                "cannot open the Zenoh session on {listen} ({e}): is another gateway listening \
                 there? Give this one another address with --listen tcp/127.0.0.1:PORT"
            )
        })?;
        let token = session
            .liveliness()
            .declare_token(keys::gateway_token(prefix))
            .wait()
            .map_err(|e| anyhow!("cannot declare the gateway's liveliness token: {e}"))?;
        Ok(ZenohOut {
            session,
            listen,
            prefix: prefix.to_string(),
            json,
            rate_hz,
            fingers: Vec::new(),
            _token: token,
            buf: Vec::with_capacity(1024),
            published: 0,
            failed: 0,
        })
    }

    pub fn finger(&mut self, slot: usize, name: &str) {
        if self.fingers.len() <= slot {
            self.fingers.resize_with(slot + 1, || None);
        }
        self.fingers[slot] = Some(Finger {
            name: name.to_string(),
            publishers: [None, None, None, None],
            sent: [0; 4],
            tokens: Vec::new(),
        });
    }

    pub fn gone(&mut self, slot: usize) {
        if let Some(f) = self.fingers.get_mut(slot) {
            *f = None; // undeclares its publishers and tokens
        }
    }

    /// Declare the tokens of the processes alive, undeclaring the others.
    pub fn alive(&mut self, slot: usize, mask: u8) -> Result<()> {
        let Some(Some(f)) = self.fingers.get_mut(slot) else {
            return Ok(());
        };
        f.tokens.clear();
        for (bit, process) in alive::NAMES {
            if mask & bit != 0 {
                let key = keys::process_token(&self.prefix, &f.name, process);
                let t = self
                    .session
                    .liveliness()
                    .declare_token(key)
                    .wait()
                    .map_err(|e| anyhow!("liveliness token: {e}"))?;
                f.tokens.push(t);
            }
        }
        Ok(())
    }

    /// Put one row on its stream's key.
    pub fn row(&mut self, slot: usize, joints: usize, row: &Record) -> Result<()> {
        let Some(Some(f)) = self.fingers.get_mut(slot) else {
            return Ok(());
        };
        let i = stream_index(row.stream());
        if f.publishers[i].is_none() {
            let key = keys::stream_key(&self.prefix, &f.name, row.stream());
            let encoding = match self.json {
                true => Encoding::APPLICATION_JSON,
                false => Encoding::APPLICATION_OCTET_STREAM,
            };
            let p = self
                .session
                .declare_publisher(key.clone())
                .congestion_control(CongestionControl::Drop)
                .encoding(encoding)
                .wait()
                .map_err(|e| anyhow!("cannot declare the publisher of {key}: {e}"))?;
            f.publishers[i] = Some(p);
        }
        if self.json {
            self.buf = wire::encode_json(row, joints, self.rate_hz, f.sent[i]);
        } else {
            wire::encode(row, joints, self.rate_hz, f.sent[i], &mut self.buf);
        }
        f.sent[i] += 1;
        let put = f.publishers[i]
            .as_ref()
            .map(|p| p.put(self.buf.clone()).wait());
        match put {
            Some(Ok(())) => self.published += 1,
            _ => self.failed += 1,
        }
        Ok(())
    }

    /// Put the gateway's counts (JSON) on `hand/<prefix>/gateway/status`.
    pub fn status(&mut self, status: &serde_json::Value) -> Result<()> {
        let key = keys::gateway_status(&self.prefix);
        self.session
            .put(key.clone(), status.to_string())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| anyhow!("cannot put {key}: {e}"))
            .context("gateway status")
    }
}
