//! Names on Zenoh, as the gateway publishes them and its viewers subscribe to them, and the two
//! sides' session configurations (feature `zenoh`): one module, so that neither side spells a
//! key by hand.
//!
//! | key | what |
//! |---|---|
//! | `hand/<prefix>/<finger>/<stream>` | a finger's samples ([`crate::wire`]) |
//! | `hand/<prefix>/<finger>/alive/<process>` | liveliness: a process of the finger runs |
//! | `hand/<prefix>/gateway` | liveliness: the gateway runs |
//! | `hand/<prefix>/gateway/status` | the gateway's counts, once a second (JSON) |

use shared::ipc::Stream;

/// Where the gateway listens unless `--listen` or a configuration says otherwise: loopback only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// The last chunk of the gateway's keys (no finger is called so).
const GATEWAY: &str = "gateway";

/// The key of a finger's stream.
pub fn stream_key(prefix: &str, finger: &str, stream: Stream) -> String {
    format!("hand/{prefix}/{finger}/{}", stream.name())
}

/// The samples of `finger` (every finger for None).
pub fn samples_of(prefix: &str, finger: Option<&str>) -> String {
    format!("hand/{prefix}/{}/*", finger.unwrap_or("*"))
}

/// Every key of the set (the viewers' liveliness subscription).
pub fn all_of(prefix: &str) -> String {
    format!("hand/{prefix}/**")
}

/// The gateway's liveliness token.
pub fn gateway_token(prefix: &str) -> String {
    format!("hand/{prefix}/{GATEWAY}")
}

/// The gateway's status key.
pub fn gateway_status(prefix: &str) -> String {
    format!("hand/{prefix}/{GATEWAY}/status")
}

/// The liveliness token of a finger's process ([`alive::NAMES`]).
pub fn process_token(prefix: &str, finger: &str, process: &str) -> String {
    format!("hand/{prefix}/{finger}/alive/{process}")
}

/// The process a token of `finger` stands for (None for any other token).
pub fn process_of<'a>(prefix: &str, finger: &str, token: &'a str) -> Option<&'a str> {
    token.strip_prefix(&format!("hand/{prefix}/{finger}/alive/"))
}

/// The finger a process token belongs to (None for any other token).
pub fn finger_of_token<'a>(prefix: &str, token: &'a str) -> Option<&'a str> {
    let rest = token.strip_prefix(&format!("hand/{prefix}/"))?;
    rest.split_once("/alive/").map(|(f, _)| f)
}

/// The finger of a sample key `hand/<prefix>/<finger>/<stream>` (None for the gateway's own).
pub fn finger_of(prefix: &str, key: &str) -> Option<String> {
    let rest = key.strip_prefix(&format!("hand/{prefix}/"))?;
    let (finger, _) = rest.split_once('/')?;
    (finger != GATEWAY).then(|| finger.to_string())
}

/// Bits of the processes a finger's streams show alive, and their tokens' names.
pub mod alive {
    pub const REFERENCE_GEN: u8 = 1;
    pub const CONTROLLER: u8 = 2;
    /// The plant simulator, or the servo bridge when the finger has a servo stream.
    pub const PLANT: u8 = 4;
    pub const SERVO_BRIDGE: u8 = 8;
    /// Each bit's process name (the liveliness token's last chunk).
    pub const NAMES: [(u8, &str); 4] = [
        (REFERENCE_GEN, "reference-gen"),
        (CONTROLLER, "controller"),
        (PLANT, "plant-sim"),
        (SERVO_BRIDGE, "servo-bridge"),
    ];
}

/// The access-control list built into the gateway's default configuration (the shipped TLS
/// configuration carries the same rules): deny by default; let the gateway's own samples, status
/// and liveliness tokens out on `hand/**`, and let viewers subscribe to them and ask which
/// tokens are alive. No put, delete, query or liveliness token from any other session is taken
/// in, so nobody can forge a finger's samples or processes through the gateway.
pub const ACCESS_CONTROL: &str = r#"{
  enabled: true,
  default_permission: "deny",
  rules: [
    { id: "views-out", messages: ["put", "liveliness_token"], flows: ["egress"],
      key_exprs: ["hand/**"], permission: "allow" },
    { id: "views-in",
      messages: ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
      flows: ["ingress"], key_exprs: ["hand/**"], permission: "allow" },
  ],
  subjects: [{ id: "every-link", link_protocols: ["tcp", "tls"] }],
  policies: [{ rules: ["views-out", "views-in"], subjects: ["every-link"] }],
}"#;

#[cfg(feature = "zenoh")]
mod session;
#[cfg(feature = "zenoh")]
pub use session::{client_config, gateway_config};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_tokens_name_the_set_the_finger_and_the_process() {
        assert_eq!(
            stream_key("p", "thumb", Stream::State),
            "hand/p/thumb/state"
        );
        assert_eq!(samples_of("p", None), "hand/p/*/*");
        assert_eq!(samples_of("p", Some("index")), "hand/p/index/*");
        let t = process_token("p", "thumb", "controller");
        assert_eq!(t, "hand/p/thumb/alive/controller");
        assert_eq!(process_of("p", "thumb", &t), Some("controller"));
        assert_eq!(process_of("p", "index", &t), None);
        assert_eq!(finger_of_token("p", &t), Some("thumb"));
        assert_eq!(finger_of_token("p", &gateway_token("p")), None);
        assert_eq!(
            finger_of("p", "hand/p/thumb/state").as_deref(),
            Some("thumb")
        );
        assert_eq!(finger_of("p", &gateway_status("p")), None);
        assert_eq!(finger_of("p", "hand/q/thumb/state"), None);
    }
}
