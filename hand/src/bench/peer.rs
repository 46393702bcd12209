//! The echo side of `hand bench ipc`, started by the client as `hand bench-peer …`.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use shared::clock::monotonic_ns;
use shared::config::Wake;
use shared::msg::{CommandSample, ReferenceSample};

use super::transport::{Bare, Endpoint, Iox, Kind, Payload, Socket, STOP};

#[derive(Debug, Args)]
pub struct PeerArgs {
    #[arg(long)]
    pub transport: String,
    #[arg(long)]
    pub wake: Wake,
    #[arg(long)]
    pub payload: String,
    /// iceoryx2 prefix, or directory for the Unix sockets.
    #[arg(long)]
    pub name: String,
    /// SCHED_FIFO priority (0: none).
    #[arg(long, default_value_t = 0)]
    pub priority: u8,
    /// CPU to pin to.
    #[arg(long)]
    pub cpu: Option<usize>,
}

fn echo(ep: &mut dyn Endpoint) -> Result<()> {
    loop {
        match ep.recv()? {
            Some(m) if m == STOP => return Ok(()),
            Some((send_ns, _)) => ep.send((send_ns, monotonic_ns()))?,
            None => return Err(anyhow::anyhow!("bench peer: no message for 5 s, giving up")),
        }
    }
}

fn run_typed<P: Payload>(args: &PeerArgs, kind: Kind) -> Result<()> {
    let size = std::mem::size_of::<P>();
    match kind {
        Kind::Iceoryx2 => {
            let mut ep = Iox::<P>::open(&args.name, false, args.wake)?;
            println!("ready");
            std::io::stdout().flush()?;
            echo(&mut ep)
        }
        Kind::Bare => {
            let mut ep = Bare::<P>::open(&args.name, false, args.wake)?;
            println!("ready");
            std::io::stdout().flush()?;
            echo(&mut ep)
        }
        Kind::Uds => {
            let own = PathBuf::from(&args.name).join("peer.sock");
            let mut ep = Socket::unix(&own, None, size, args.wake)?;
            println!("ready");
            std::io::stdout().flush()?;
            echo(&mut ep)
        }
        Kind::Udp => {
            let mut ep = Socket::udp(None, size, args.wake)?;
            println!("ready {}", ep.local_port().unwrap_or(0));
            std::io::stdout().flush()?;
            echo(&mut ep)
        }
    }
}

pub fn run(args: &PeerArgs) -> Result<()> {
    let req = shared::rt::RtRequest {
        priority: (args.priority > 0).then_some(args.priority),
        cpus: args.cpu.map(|c| vec![c]),
        lock_memory: None,
    };
    let outcome = shared::rt::apply("bench-peer", &req);
    eprintln!("{}", outcome.line);
    let kind = Kind::parse(&args.transport)?;
    match args.payload.as_str() {
        "reference" => run_typed::<ReferenceSample>(args, kind),
        _ => run_typed::<CommandSample>(args, kind),
    }
}
