//! `hand bench ipc`: one-way and round-trip latency between two processes carrying the project's
//! real sample types, for iceoryx2 and, in the same run, a Unix domain socket and UDP on loopback,
//! each with event (blocking) and spin wake-up.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};

use crate::latency::{Stage, StageSummary};
use anyhow::{anyhow, Context, Result};
use clap::Args;
use serde::Serialize;
use shared::clock::monotonic_ns;
use shared::config::Wake;
use shared::msg::{CommandSample, ReferenceSample};

use super::transport::{Bare, Endpoint, Iox, Kind, Payload, Socket, STOP};
use crate::machine::{self, Machine};

#[derive(Debug, Args, Serialize)]
pub struct IpcArgs {
    /// Measured round trips per case (after the warm-up).
    #[arg(long, default_value_t = 100_000)]
    pub samples: usize,
    /// Warm-up round trips per case (not measured).
    #[arg(long, default_value_t = 5_000)]
    pub warmup: usize,
    /// Sample type carried: `command` (a CommandSample) or `reference` (a ReferenceSample with
    /// its preview window).
    #[arg(long, default_value = "command")]
    pub payload: String,
    /// Transports to measure (comma separated): iceoryx2, unix-socket, udp-loopback.
    #[arg(long, default_value = "iceoryx2,unix-socket,udp-loopback")]
    pub transports: String,
    /// Wake-up strategies (comma separated): event, spin.
    #[arg(long, default_value = "event,spin")]
    pub wake: String,
    /// SCHED_FIFO priority for both processes (0: normal scheduling).
    #[arg(long, default_value_t = 0)]
    pub priority: u8,
    /// Also measure the floor: iceoryx2 bare (its own services, no user header, no checks, no
    /// events in spin; `iceoryx2-bare`), in alternation with the project's transport.
    #[arg(long)]
    pub floor: bool,
    /// With --floor: how many times iceoryx2 and iceoryx2-bare run in turn, per wake-up, 1 to
    /// 20 (each time with --samples round trips; the ratio is given per round and its median).
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Pin the client to CPU 0 and the peer to CPU 1.
    #[arg(long)]
    pub pin: bool,
    /// Also write the results as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
pub struct Case {
    pub transport: String,
    pub wake: String,
    pub payload: String,
    pub payload_bytes: usize,
    pub one_way: StageSummary,
    pub round_trip: StageSummary,
}

#[derive(Debug, Serialize)]
pub struct IpcReport {
    #[serde(flatten)]
    pub meta: crate::meta::BenchMeta,
    pub machine: Machine,
    pub scheduling: Vec<String>,
    pub cases: Vec<Case>,
}

fn measure(ep: &mut dyn Endpoint, warmup: usize, samples: usize) -> Result<(Stage, Stage)> {
    let mut one = Stage::new("one-way", "sent until the peer received it");
    let mut rtt = Stage::new("round trip", "sent until the echo came back");
    for i in 0..warmup + samples {
        let sent = monotonic_ns();
        ep.send((sent, 0))?;
        let (s, echo) = ep
            .recv()?
            .ok_or_else(|| anyhow!("no echo for 5 s after {i} round trips"))?;
        let back = monotonic_ns();
        if s != sent {
            return Err(anyhow!("echo out of order after {i} round trips"));
        }
        if i >= warmup {
            one.record(sent, echo);
            rtt.record(sent, back);
        }
    }
    Ok((one, rtt))
}

/// Wait up to 5 s for the iceoryx2 peer to connect.
fn connect(connected: impl Fn() -> bool) -> Result<()> {
    let start = std::time::Instant::now();
    while !connected() {
        if start.elapsed().as_secs() > 5 {
            return Err(anyhow!("the iceoryx2 bench peer did not connect"));
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    Ok(())
}

/// The client's side of one case against a started peer: the one-way and round-trip
/// latencies.
fn client<P: Payload>(
    args: &IpcArgs,
    kind: Kind,
    wake: Wake,
    name: &str,
    ready: &str,
) -> Result<(Stage, Stage)> {
    let size = std::mem::size_of::<P>();
    match kind {
        Kind::Iceoryx2 => {
            let mut ep = Iox::<P>::open(name, true, wake)?;
            connect(|| ep.connected())?;
            let r = measure(&mut ep, args.warmup, args.samples);
            ep.send(STOP)?;
            r
        }
        Kind::Bare => {
            let mut ep = Bare::<P>::open(name, true, wake)?;
            connect(|| ep.connected())?;
            let r = measure(&mut ep, args.warmup, args.samples);
            ep.send(STOP)?;
            r
        }
        Kind::Uds => {
            let dir = PathBuf::from(name);
            let mut ep = Socket::unix(
                &dir.join("client.sock"),
                Some(&dir.join("peer.sock")),
                size,
                wake,
            )?;
            let r = measure(&mut ep, args.warmup, args.samples);
            ep.send(STOP)?;
            r
        }
        Kind::Udp => {
            let port: u16 = ready
                .split_whitespace()
                .nth(1)
                .and_then(|p| p.parse().ok())
                .ok_or_else(|| anyhow!("the UDP peer did not say its port"))?;
            let mut ep = Socket::udp(Some(([127, 0, 0, 1], port).into()), size, wake)?;
            let r = measure(&mut ep, args.warmup, args.samples);
            ep.send(STOP)?;
            r
        }
    }
}

fn run_case<P: Payload>(
    args: &IpcArgs,
    kind: Kind,
    wake: Wake,
    scheduling: &mut Vec<String>,
) -> Result<Case> {
    let exe = std::env::current_exe().context("locating the hand executable")?;
    let name = match kind {
        Kind::Iceoryx2 | Kind::Bare => format!("bench-{}", std::process::id()),
        _ => {
            let d = std::env::temp_dir().join(format!("hand-bench-{}", std::process::id()));
            std::fs::create_dir_all(&d)?;
            d.display().to_string()
        }
    };
    let mut cmd = Command::new(exe);
    cmd.args([
        "bench-peer",
        "--transport",
        kind.name(),
        "--wake",
        wake.name(),
        "--payload",
        P::NAME,
        "--name",
        &name,
        "--priority",
        &args.priority.to_string(),
    ]);
    if args.pin {
        cmd.args(["--cpu", "1"]);
    }
    let mut peer = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting the bench peer")?;
    let mut ready = String::new();
    if let Some(out) = peer.stdout.take() {
        BufReader::new(out).read_line(&mut ready)?;
    }
    if !ready.starts_with("ready") {
        let _ = peer.kill();
        let _ = peer.wait();
        return Err(anyhow!("the bench peer did not start ({})", ready.trim()));
    }
    if let Some(err) = peer.stderr.take() {
        let mut line = String::new();
        BufReader::new(err).read_line(&mut line)?;
        let line = line.trim().to_string();
        if !scheduling.contains(&line) {
            scheduling.push(line);
        }
    }
    let size = std::mem::size_of::<P>();
    let result = client::<P>(args, kind, wake, &name, &ready);
    let status = peer.wait()?;
    if !matches!(kind, Kind::Iceoryx2 | Kind::Bare) {
        let _ = std::fs::remove_dir_all(&name);
    }
    let (one, rtt) = result?;
    if !status.success() {
        return Err(anyhow!(
            "the bench peer {}",
            crate::supervise::describe(&status)
        ));
    }
    Ok(Case {
        transport: kind.name().to_string(),
        wake: wake.name().to_string(),
        payload: P::NAME.to_string(),
        payload_bytes: size,
        one_way: one.summary(),
        round_trip: rtt.summary(),
    })
}

/// The arguments' problems, before anything starts (bad usage: exit 2).
pub fn check(args: &IpcArgs) -> Result<()> {
    if args.samples == 0 {
        return Err(anyhow!("--samples must be at least 1"));
    }
    if !(1..=20).contains(&args.rounds) {
        return Err(anyhow!("--rounds must be 1 to 20, got {}", args.rounds));
    }
    if args.priority > 99 {
        return Err(anyhow!(
            "--priority must be 0 (normal scheduling) or 1 to 99, got {}",
            args.priority
        ));
    }
    for s in args.transports.split(',') {
        Kind::parse(s.trim())?;
    }
    for s in args.wake.split(',') {
        s.trim().parse::<Wake>().map_err(|e| anyhow!(e))?;
    }
    if !matches!(args.payload.as_str(), "command" | "reference") {
        return Err(anyhow!(
            "unknown payload `{}`; expected command or reference",
            args.payload
        ));
    }
    Ok(())
}

/// The cases in the order they run: with --floor, iceoryx2 and iceoryx2-bare in alternation,
/// `--rounds` times per wake-up (so a drift of the machine falls on both alike), then the rest.
fn order(kinds: &[Kind], wakes: &[Wake], args: &IpcArgs) -> Vec<(Kind, Wake)> {
    let mut out = Vec::new();
    let paired = |k: &Kind| args.floor && matches!(k, Kind::Iceoryx2 | Kind::Bare);
    if args.floor {
        for _ in 0..args.rounds {
            for &w in wakes {
                out.push((Kind::Iceoryx2, w));
                out.push((Kind::Bare, w));
            }
        }
    }
    for k in kinds.iter().filter(|k| !paired(k)) {
        for &w in wakes {
            out.push((*k, w));
        }
    }
    out
}

pub fn run(args: &IpcArgs) -> Result<IpcReport> {
    check(args)?;
    let meta = crate::meta::BenchMeta::bench("ipc", args);
    let kinds: Vec<Kind> = args
        .transports
        .split(',')
        .map(|s| Kind::parse(s.trim()))
        .collect::<Result<_>>()?;
    let wakes: Vec<Wake> = args
        .wake
        .split(',')
        .map(|s| match s.trim().parse::<Wake>() {
            Ok(Wake::Hybrid) => Err(anyhow!(
                "--wake hybrid needs a periodic schedule (hand bench loop); a ping-pong has none: use event or spin"
            )),
            r => r.map_err(|e| anyhow!(e)),
        })
        .collect::<Result<_>>()?;
    if !matches!(args.payload.as_str(), "command" | "reference") {
        return Err(anyhow!(
            "unknown payload `{}`; expected command or reference",
            args.payload
        ));
    }
    let machine = machine::describe();
    println!("{}", machine.line());
    let own = shared::rt::apply(
        "bench-client",
        &shared::rt::RtRequest {
            priority: (args.priority > 0).then_some(args.priority),
            cpus: args.pin.then(|| vec![0]),
            lock_memory: None,
        },
    );
    println!("{}", own.line);
    let mut scheduling = vec![own.line.clone()];
    let mut cases = Vec::new();
    for (kind, wake) in order(&kinds, &wakes, args) {
        eprintln!(
            "  {} / {}: {} round trips after {} warm-up…",
            kind.name(),
            wake.name(),
            args.samples,
            args.warmup
        );
        let case = match args.payload.as_str() {
            "reference" => run_case::<ReferenceSample>(args, kind, wake, &mut scheduling)?,
            _ => run_case::<CommandSample>(args, kind, wake, &mut scheduling)?,
        };
        cases.push(case);
    }
    for line in scheduling.iter().skip(1) {
        println!("{line}");
    }
    Ok(IpcReport {
        meta,
        machine,
        scheduling,
        cases,
    })
}

impl IpcReport {
    /// iceoryx2 / iceoryx2-bare one-way, round by round (the cases ran in alternation) and the
    /// median; empty without the floor.
    fn floor_ratio(&self, wake: &str) -> String {
        let of = |t: &str| -> Vec<&Case> {
            self.cases
                .iter()
                .filter(|c| c.transport == t && c.wake == wake)
                .collect()
        };
        let (ours, bare) = (of("iceoryx2"), of("iceoryx2-bare"));
        if bare.is_empty() {
            return String::new();
        }
        let ratios = |q: fn(&StageSummary) -> f64| -> (String, f64) {
            let mut r: Vec<f64> = ours
                .iter()
                .zip(&bare)
                .map(|(i, b)| q(&i.one_way) / q(&b.one_way))
                .collect();
            let each = r
                .iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(", ");
            r.sort_by(f64::total_cmp);
            (each, r.get(r.len() / 2).copied().unwrap_or(f64::NAN))
        };
        let (p50, m50) = ratios(|s| s.p50_us);
        let (p99, m99) = ratios(|s| s.p99_us);
        format!(
            "{wake}: iceoryx2 (the project's transport) / iceoryx2-bare (the floor) one-way, in alternation: {m50:.2}× at p50 (rounds {p50}), {m99:.2}× at p99 (rounds {p99})\n"
        )
    }

    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<13} {:<6} {:>7}  {:>46}  {:>46}\n",
            "transport",
            "wake",
            "bytes",
            "one-way [µs] p50 / p90 / p99 / p99.9 / p99.99 / max",
            "round trip [µs] p50 / p99 / max"
        );
        for c in &self.cases {
            let o = &c.one_way;
            let r = &c.round_trip;
            s += &format!(
                "{:<13} {:<6} {:>7}  {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>8.2}  {:>8.2} {:>8.2} {:>9.2}\n",
                c.transport, c.wake, c.payload_bytes, o.p50_us, o.p90_us, o.p99_us, o.p99_9_us, o.p99_99_us, o.max_us, r.p50_us, r.p99_us, r.max_us
            );
        }
        // The comparison the targets ask for: iceoryx2 against the Unix socket, same wake-up.
        for wake in ["event", "spin"] {
            let find = |t: &str| {
                self.cases
                    .iter()
                    .find(|c| c.transport == t && c.wake == wake)
            };
            s += &self.floor_ratio(wake);
            if let (Some(i), Some(u)) = (find("iceoryx2"), find("unix-socket")) {
                s += &format!(
                    "{wake}: unix-socket / iceoryx2 one-way: {:.2}× at p50, {:.2}× at p99\n",
                    u.one_way.p50_us / i.one_way.p50_us,
                    u.one_way.p99_us / i.one_way.p99_us
                );
            }
        }
        s
    }
}
