//! The streams of a finger and where a set's services live ([`Bus`]).

/// The streams of one finger.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    Reference,
    State,
    Command,
    /// What the servo bridge wrote to the board.
    Servo,
}

impl Stream {
    pub fn name(self) -> &'static str {
        match self {
            Stream::Reference => "reference",
            Stream::State => "state",
            Stream::Command => "command",
            Stream::Servo => "servo",
        }
    }
}

/// Where the services of a run live and how they behave.
#[derive(Debug, Clone)]
pub struct Bus {
    pub prefix: String,
    pub finger: String,
    /// Lockstep: nothing is ever dropped (publishers wait for room); realtime: newest wins.
    pub lossless: bool,
    /// Subscribers each stream admits (`ipc.max_subscribers`; the same in every process of a
    /// set, since the first to open a service creates it).
    pub max_subscribers: usize,
    /// The finger's joints and period, which the set's services carry as attributes and every
    /// member requires; a tool attaching to a set it did not start knows neither (`None`) and
    /// requires only the sample layout.
    pub shape: Option<Shape>,
}

/// What a set's services say about the samples beyond their types (iceoryx2 attributes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    pub joints: usize,
    /// Seconds.
    pub period: f64,
}

impl Bus {
    /// The bus of a tool attaching to a running set it did not start (`hand record`, the
    /// monitor, the gateway): newest wins, room for the default number of subscribers, and no
    /// shape required of the services.
    pub fn passive(prefix: &str, finger: &str) -> Bus {
        Bus {
            prefix: prefix.to_string(),
            finger: finger.to_string(),
            lossless: false,
            max_subscribers: super::DEFAULT_MAX_SUBSCRIBERS,
            shape: None,
        }
    }

    /// The bus of a finger's configuration (its prefix, mode, subscribers and shape).
    pub fn of(cfg: &crate::config::Config) -> Bus {
        Bus {
            prefix: cfg.prefix.clone(),
            finger: cfg.finger_name.clone(),
            lossless: cfg.mode == crate::config::Mode::Lockstep,
            max_subscribers: cfg.max_subscribers,
            shape: Some(Shape {
                joints: cfg.finger.joints(),
                period: cfg.period,
            }),
        }
    }

    pub fn service_name(&self, stream: Stream) -> String {
        format!("{}/{}/{}", self.prefix, self.finger, stream.name())
    }
}
