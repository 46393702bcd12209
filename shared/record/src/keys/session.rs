//! The Zenoh sessions of both sides: the gateway's (a peer that only publishes) and a viewer's
//! (a client of one gateway).

use std::path::Path;

use anyhow::{anyhow, Result};

use super::ACCESS_CONTROL;

/// Set `key` of a configuration to a JSON5 value.
fn set(c: &mut zenoh::Config, what: &str, key: &str, value: &str) -> Result<()> {
    c.insert_json5(key, value)
        .map_err(|e| anyhow!("{what}: zenoh configuration {key}: {e}"))
}

/// An endpoint is `PROTOCOL/HOST:PORT`, with nothing JSON would have to escape.
fn is_endpoint(e: &str) -> bool {
    e.split_once('/')
        .is_some_and(|(proto, addr)| !proto.is_empty() && !addr.is_empty())
        && !e.contains(['"', '\\'])
}

/// A viewer's configuration: a Zenoh JSON5 file when `endpoint` names one, otherwise a client
/// connecting to `endpoint` (`tcp/HOST:PORT`, `tls/HOST:PORT`) with scouting off.
pub fn client_config(endpoint: &str) -> Result<zenoh::Config> {
    if Path::new(endpoint).is_file() {
        return zenoh::Config::from_file(endpoint)
            .map_err(|e| anyhow!("--zenoh {endpoint}: not a Zenoh configuration ({e})"));
    }
    if !endpoint.contains('/') {
        return Err(anyhow!(
            "--zenoh {endpoint}: neither a file nor an endpoint like tcp/192.168.1.10:7447"
        ));
    }
    if !is_endpoint(endpoint) {
        return Err(anyhow!(
            "--zenoh {endpoint}: an endpoint is PROTOCOL/HOST:PORT, like tcp/192.168.1.10:7447"
        ));
    }
    let what = format!("--zenoh {endpoint}");
    let mut c = zenoh::Config::default();
    set(&mut c, &what, "mode", "\"client\"")?;
    set(
        &mut c,
        &what,
        "connect/endpoints",
        &format!("[\"{endpoint}\"]"),
    )?;
    set(&mut c, &what, "scouting/multicast/enabled", "false")?;
    Ok(c)
}

/// The gateway's configuration: the file's, taken as it is, or a peer listening on `listen`
/// (loopback by default) with scouting off (nothing leaves the box unless a configuration says
/// so) and [`ACCESS_CONTROL`] built in. The second value is a warning for a file whose access
/// control is off.
pub fn gateway_config(
    file: Option<&Path>,
    listen: &str,
) -> Result<(zenoh::Config, Option<String>)> {
    if let Some(path) = file {
        let c = zenoh::Config::from_file(path).map_err(|e| {
            anyhow!(
                "{}: not a Zenoh configuration ({e}); see configs/zenoh-gateway-tls.json5",
                path.display()
            )
        })?;
        let acl = c.get_json("access_control/enabled").unwrap_or_default();
        let warning = (acl.trim() != "true").then(|| {
            format!(
                "{}: access_control is not enabled: any Zenoh session that reaches this gateway \
                 can put forged samples on hand/** for viewers (see docs/gateway.md, \"Trust\")",
                path.display()
            )
        });
        return Ok((c, warning));
    }
    if !is_endpoint(listen) {
        return Err(anyhow!(
            "--listen {listen}: an endpoint is PROTOCOL/HOST:PORT, like tcp/127.0.0.1:7447"
        ));
    }
    let what = format!("--listen {listen}");
    let mut c = zenoh::Config::default();
    set(&mut c, &what, "mode", "\"peer\"")?;
    set(
        &mut c,
        &what,
        "listen/endpoints",
        &format!("[\"{listen}\"]"),
    )?;
    set(&mut c, &what, "scouting/multicast/enabled", "false")?;
    set(&mut c, &what, "access_control", ACCESS_CONTROL)?;
    Ok((c, None))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endpoint_or_a_file_makes_the_client_configuration() {
        let c = client_config("tcp/10.0.0.2:7447").unwrap();
        assert!(c
            .get_json("connect/endpoints")
            .unwrap()
            .contains("tcp/10.0.0.2:7447"));
        assert!(c.get_json("mode").unwrap().contains("client"));
        for bad in ["10.0.0.2:7447", "tcp/", "/x", "tcp/\"a"] {
            assert!(client_config(bad).is_err(), "{bad}");
        }
    }
}
