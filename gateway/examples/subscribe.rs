//! A Zenoh client of `hand-gateway` in Rust: print every state of a finger as it comes,
//! decoded with `hand-record`'s `wire::decode` (the layout of docs/gateway.md).
//!
//! ```sh
//! cargo run --release -p hand-gateway --example subscribe -- tcp/127.0.0.1:7447 hand thumb
//! ```

use record::rows::Record;

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let mut args = std::env::args().skip(1);
    let endpoint = args.next().unwrap_or_else(|| "tcp/127.0.0.1:7447".into());
    let prefix = args.next().unwrap_or_else(|| "hand".into());
    let finger = args.next().unwrap_or_else(|| "thumb".into());
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"client\"")?;
    config.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))?;
    config.insert_json5("scouting/multicast/enabled", "false")?;
    let session = zenoh::Wait::wait(zenoh::open(config))?;
    let key = format!("hand/{prefix}/{finger}/state");
    let subscriber = zenoh::Wait::wait(session.declare_subscriber(&key))?;
    eprintln!("subscribed to {key}");
    while let Ok(sample) = subscriber.recv() {
        match record::wire::decode(&sample.payload().to_bytes()) {
            Ok((head, Record::State(s))) => println!(
                "k {} t {:.3} s q {:?} rad (sent before: {})",
                s.s.k,
                s.s.t,
                &s.s.q[..head.count],
                head.sent_before
            ),
            Ok(_) => {}
            Err(e) => eprintln!("not the gateway's layout: {e}"),
        }
    }
    Ok(())
}
