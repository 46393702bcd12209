//! fault-fixture: a misbehaving process for the tests (like dora's misbehaving nodes). It plays
//! reference-gen, plant-sim or the controller on a set's prefix, speaking iceoryx2 directly (so
//! it can stamp what it likes), and mixes into a valid stream, period by period: NaN,
//! infinities, out-of-range values, stale periods, and repeated sequence numbers. It watches
//! the stream its consumer publishes and prints, as JSON on stdout, what it sent and what came
//! out: the consumer's own count of rejected samples, and any output that is not finite or
//! out of range.
//!
//! `fault-fixture --config C --prefix P --role reference|state|command|hijack`, or
//! `fault-fixture --role stuck-node --timeout S`
//!
//! `hijack` races a restarting controller for the command stream's free publisher slot: it
//! tries to take it (reclaiming dead nodes) until it has it, then publishes forged commands
//! (periods from [`FORGED_K`]) for a second and prints `{"took": true, "sent": N}`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use shared::check::{Limits, NO_LIMIT};
use shared::clock::monotonic_ns;
use shared::config::Config;
use shared::ipc::{Bus, Inlet, Stream, Svc};
use shared::msg::{blank, CommandSample, ReferenceSample, Stamp, StateSample};

/// The first period of a hijacker's forged commands (no run has that many).
const FORGED_K: u64 = 900_000_000;

/// `--role hijack`: take the command publisher as soon as it is free, then forge commands.
fn hijack(node: &Node<Svc>, bus: &Bus, cfg: &Config) -> serde_json::Value {
    let name = bus.service_name(Stream::Command);
    let sname = ServiceName::new(&name).expect("service name");
    let service = node
        .service_builder(&sname)
        .publish_subscribe::<CommandSample>()
        .user_header::<Stamp>()
        .open()
        .expect("the command service");
    let event = node.service_builder(&sname).event().open().expect("events");
    let start = Instant::now();
    let publisher = loop {
        if let Ok(p) = service.publisher_builder().create() {
            break p;
        }
        if start.elapsed() > Duration::from_secs(15) {
            return serde_json::json!({ "took": false });
        }
        shared::ipc::reclaim_dead_nodes();
        std::thread::sleep(Duration::from_millis(1));
    };
    eprintln!("fault-fixture: took the command publisher");
    let mut raw = Raw {
        publisher,
        notifier: event.notifier_builder().create().expect("notifier"),
        seq: 0,
    };
    let n = cfg.joints() as u32;
    let periods = (1.0 / cfg.period) as u64;
    for i in 0..periods {
        let mut c: CommandSample = blank();
        (c.k, c.t, c.joints) = (FORGED_K + i, 0.0, n);
        raw.send(c, None);
        std::thread::sleep(Duration::from_secs_f64(cfg.period));
    }
    serde_json::json!({ "took": true, "sent": periods })
}

/// What the fixture does to period k (after 20 good ones, in a cycle of 10).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    Nan,
    Infinity,
    OutOfRange,
    Stale,
    Repeated,
}

fn fault_of(k: u64) -> Fault {
    if k < 20 {
        return Fault::None;
    }
    match k % 10 {
        1 => Fault::Nan,
        3 => Fault::Infinity,
        5 => Fault::OutOfRange,
        7 => Fault::Stale,
        9 => Fault::Repeated,
        _ => Fault::None,
    }
}

/// A raw publisher on an existing stream (the consumer created it) and its notifier.
struct Raw<T: std::fmt::Debug + ZeroCopySend + 'static> {
    publisher: Publisher<Svc, T, Stamp>,
    notifier: Notifier<Svc>,
    seq: u64,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Raw<T> {
    fn open(node: &Node<Svc>, name: &str) -> Self {
        let sname = ServiceName::new(name).expect("service name");
        let start = Instant::now();
        loop {
            let pubsub = node
                .service_builder(&sname)
                .publish_subscribe::<T>()
                .user_header::<Stamp>()
                .open();
            let event = node.service_builder(&sname).event().open();
            if let (Ok(p), Ok(e)) = (pubsub, event) {
                return Raw {
                    publisher: p.publisher_builder().create().expect("publisher"),
                    notifier: e.notifier_builder().create().expect("notifier"),
                    seq: 0,
                };
            }
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "{name} never appeared"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Send `value` stamped `seq` (the next one unless given).
    fn send(&mut self, value: T, seq: Option<u64>) {
        let s = self.publisher.loan_uninit().expect("loan");
        let mut s = s.write_payload(value);
        *s.user_header_mut() = Stamp {
            seq: seq.unwrap_or(self.seq),
            published_ns: monotonic_ns(),
        };
        s.send().expect("send");
        if seq.is_none() {
            self.seq += 1;
        }
        let _ = self.notifier.notify();
    }
}

/// What was sent, by fault.
#[derive(Default, serde::Serialize)]
struct Sent {
    good: u64,
    non_finite: u64,
    out_of_range: u64,
    stale: u64,
    repeated: u64,
}

/// What came out of the consumer.
#[derive(Default, serde::Serialize)]
struct Seen {
    samples: u64,
    /// Samples with a non-finite or out-of-range value.
    bad: u64,
    /// The consumer's count of rejected samples, from its newest output.
    rejected: u64,
}

/// Corrupt a value in place for `fault`: NaN, infinity or far out of range.
fn spoil(v: &mut f64, fault: Fault) {
    match fault {
        Fault::Nan => *v = f64::NAN,
        Fault::Infinity => *v = f64::INFINITY,
        Fault::OutOfRange => *v = 10.0 * NO_LIMIT,
        _ => {}
    }
}

/// The period's sample (stale ones are an earlier period's), corrupted per `fault`.
fn sample<T: Copy>(
    k: u64,
    fault: Fault,
    make: &impl Fn(u64) -> T,
    corrupt: &impl Fn(&mut T, Fault),
) -> T {
    let mut v = make(if fault == Fault::Stale { k - 5 } else { k });
    corrupt(&mut v, fault);
    v
}

fn tally(sent: &mut Sent, fault: Fault) {
    match fault {
        Fault::None => sent.good += 1,
        Fault::Nan | Fault::Infinity => sent.non_finite += 1,
        Fault::OutOfRange => sent.out_of_range += 1,
        Fault::Stale => sent.stale += 1,
        Fault::Repeated => sent.repeated += 1,
    }
}

/// Play one stream for every period of the run, at the period, watching `out` after each.
fn play<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
    cfg: &Config,
    raw: &mut Raw<T>,
    make: impl Fn(u64) -> T,
    corrupt: impl Fn(&mut T, Fault),
    mut watch: impl FnMut(),
) -> Sent {
    let mut sent = Sent::default();
    let period = Duration::from_secs_f64(cfg.period);
    let start = Instant::now();
    for k in 0..=cfg.steps() as u64 {
        let fault = fault_of(k);
        tally(&mut sent, fault);
        let seq = (fault == Fault::Repeated).then(|| raw.seq.saturating_sub(2));
        raw.send(sample(k, fault, &make, &corrupt), seq);
        if seq.is_some() {
            raw.seq += 1; // the period's own sequence number is skipped
        }
        watch();
        let next = start + period * (k as u32 + 1);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    // The consumer's answers to the last samples.
    let end = Instant::now() + Duration::from_millis(300);
    while Instant::now() < end {
        watch();
        std::thread::sleep(Duration::from_millis(5));
    }
    sent
}

fn arg(name: &str) -> String {
    let args: Vec<String> = std::env::args().collect();
    let i = args
        .iter()
        .position(|a| a == name)
        .unwrap_or_else(|| panic!("{name} missing"));
    args[i + 1].clone()
}

fn main() {
    if std::env::args().any(|a| a == "stuck-node") {
        stuck_node();
    }
    let cfg = shared::config::load(&PathBuf::from(arg("--config"))).expect("configuration");
    let role = arg("--role");
    let bus = Bus {
        prefix: arg("--prefix"),
        lossless: false,
        ..Bus::of(&cfg)
    };
    let (node, _) =
        shared::ipc::named_node(&format!("{}/fault-fixture", bus.prefix)).expect("node");
    let lim = Limits::of(&cfg.finger);
    let n = cfg.joints();
    let mut seen = Seen::default();
    if role == "hijack" {
        println!("{}", hijack(&node, &bus, &cfg));
        return;
    }
    let sent = match role.as_str() {
        "reference" => {
            let gen = reference_gen::RefGen::new(&cfg);
            let mut raw = Raw::<ReferenceSample>::open(&node, &bus.service_name(Stream::Reference));
            let mut cmds =
                Inlet::<CommandSample>::open(&node, &bus, Stream::Command, 64).expect("commands");
            let make = |k| {
                let mut r: ReferenceSample = blank();
                gen.fill(k, 0, 0, &mut r);
                r
            };
            play(
                &cfg,
                &mut raw,
                make,
                |r, f| spoil(&mut r.preview[0].q[0], f),
                || watch_commands(&mut cmds, n, &mut seen, true),
            )
        }
        "state" => {
            let mut raw = Raw::<StateSample>::open(&node, &bus.service_name(Stream::State));
            let mut cmds =
                Inlet::<CommandSample>::open(&node, &bus, Stream::Command, 64).expect("commands");
            let make = |k| {
                let mut s: StateSample = blank();
                (s.k, s.t, s.joints, s.command_seq) =
                    (k, k as f64 * cfg.period, n as u32, u64::MAX);
                s
            };
            play(
                &cfg,
                &mut raw,
                make,
                |s, f| spoil(&mut s.q[0], f),
                || watch_commands(&mut cmds, n, &mut seen, false),
            )
        }
        "command" => {
            let mut raw = Raw::<CommandSample>::open(&node, &bus.service_name(Stream::Command));
            let mut states =
                Inlet::<StateSample>::open(&node, &bus, Stream::State, 64).expect("states");
            let make = |k| {
                let mut c: CommandSample = blank();
                (c.k, c.t, c.joints) = (k, k as f64 * cfg.period, n as u32);
                c
            };
            // An out-of-range command is one for another number of joints.
            let corrupt = |c: &mut CommandSample, f| match f {
                Fault::OutOfRange => c.joints = 99,
                _ => spoil(&mut c.tau[0], f),
            };
            play(&cfg, &mut raw, make, corrupt, || {
                let _ = states.drain(|_, s| {
                    seen.samples += 1;
                    let fine = shared::check::state(s, &lim).is_ok();
                    seen.bad += (!fine) as u64;
                    seen.rejected = s.commands_rejected;
                });
            })
        }
        other => panic!("unknown role {other}"),
    };
    let out = serde_json::json!({ "sent": sent, "seen": seen });
    println!("{out}");
}

/// `--role stuck-node --timeout S`: a node creation that never finishes (as on a truncated
/// management segment) under the project's watchdog, which must end the process (exit 1).
fn stuck_node() -> ! {
    let timeout: f64 = arg("--timeout").parse().expect("--timeout seconds");
    shared::ipc::set_node_timeout(Duration::from_secs_f64(timeout));
    shared::ipc::within_node_timeout("stuck/fault-fixture", || {
        std::thread::sleep(Duration::from_secs(3600))
    });
    // The watchdog did not fire.
    std::process::exit(0)
}

/// The controller's commands: finite torques; its count of rejected references or states.
fn watch_commands(cmds: &mut Inlet<CommandSample>, n: usize, seen: &mut Seen, references: bool) {
    let _ = cmds.drain(|_, c| {
        seen.samples += 1;
        seen.bad += (!c.tau[..n].iter().all(|t| t.is_finite())) as u64;
        seen.rejected = if references {
            c.references_rejected
        } else {
            c.states_rejected
        };
    });
}
