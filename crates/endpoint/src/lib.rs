//! Where a session connects, as one string: the in-house TCP router's address, or a Zenoh
//! session's mode and endpoints.
//!
//! - `HOST:PORT` or `tcp/HOST:PORT`: our TCP router (`umr_bus::router`).
//! - `zenoh:ITEM;ITEM;...`: a Zenoh session (needs the `zenoh` cargo feature). Items:
//!   `client`, `peer` or `router` (the mode, default `client`), `connect=EP,EP` and
//!   `listen=EP,EP` (Zenoh endpoints, `tcp/HOST:PORT`: only the TCP transport is built).
//!   A bare endpoint item is a connect endpoint: `zenoh:tcp/127.0.0.1:7447` is a client of the
//!   router at that address.
//!
//! The string fits in `--connect` and the `UMR_BUS` environment variable, so every tool and
//! every agent chooses its backend the same way. This crate is pure: the bus connects by it
//! (re-exported as `umr_bus::endpoint`), and the system config checks its bus section with it
//! without depending on the bus.

use std::fmt;

/// Whether this build has the Zenoh backend (umr-bus's `zenoh` cargo feature turns on this
/// crate's).
pub const ZENOH_BUILT: bool = cfg!(feature = "zenoh");

/// The port Zenoh routers listen on by default.
pub const ZENOH_DEFAULT_PORT: u16 = 7447;

/// A Zenoh session's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZenohMode {
    /// Talks through a router (what agents do by default).
    Client,
    /// Talks to other peers directly, and to routers.
    Peer,
    /// Routes for clients and peers (what `umr launch` runs in-process).
    Router,
}

impl ZenohMode {
    pub fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Client => "client",
            ZenohMode::Peer => "peer",
            ZenohMode::Router => "router",
        }
    }

    pub fn parse(s: &str) -> Option<ZenohMode> {
        match s {
            "client" => Some(ZenohMode::Client),
            "peer" => Some(ZenohMode::Peer),
            "router" => Some(ZenohMode::Router),
            _ => None,
        }
    }
}

/// A Zenoh session's mode and endpoints.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohEndpoints {
    pub mode: ZenohMode,
    /// Endpoints to connect to (`tcp/HOST:PORT`).
    pub connect: Vec<String>,
    /// Endpoints to listen on (`tcp/HOST:PORT`; port 0 picks a free one).
    pub listen: Vec<String>,
}

impl ZenohEndpoints {
    /// A client of the router at `endpoint`.
    pub fn client(endpoint: impl Into<String>) -> ZenohEndpoints {
        ZenohEndpoints {
            mode: ZenohMode::Client,
            connect: vec![endpoint.into()],
            listen: Vec::new(),
        }
    }
}

impl fmt::Display for ZenohEndpoints {
    /// The `zenoh:` form [`Endpoint::parse`] reads back.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "zenoh:{}", self.mode.as_str())?;
        if !self.connect.is_empty() {
            write!(f, ";connect={}", self.connect.join(","))?;
        }
        if !self.listen.is_empty() {
            write!(f, ";listen={}", self.listen.join(","))?;
        }
        Ok(())
    }
}

/// Which backend a session uses, and where it connects.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// Our TCP router at `HOST:PORT`.
    Tcp(String),
    Zenoh(ZenohEndpoints),
}

/// An endpoint string that does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad bus endpoint `{spec}`: {detail}")]
pub struct EndpointError {
    pub spec: String,
    pub detail: String,
}

impl Endpoint {
    /// Parses `HOST:PORT`, `tcp/HOST:PORT` or `zenoh:...` (see the module docs).
    pub fn parse(spec: &str) -> Result<Endpoint, EndpointError> {
        let err = |detail: String| EndpointError {
            spec: spec.to_string(),
            detail,
        };
        let spec = spec.trim();
        if let Some(rest) = spec.strip_prefix("zenoh:") {
            let mut z = ZenohEndpoints {
                mode: ZenohMode::Client,
                connect: Vec::new(),
                listen: Vec::new(),
            };
            let mut mode_seen = false;
            for item in rest.split(';').map(str::trim).filter(|i| !i.is_empty()) {
                if let Some(mode) = ZenohMode::parse(item) {
                    if mode_seen {
                        return Err(err("the mode is given twice".into()));
                    }
                    mode_seen = true;
                    z.mode = mode;
                } else if let Some(list) = item.strip_prefix("connect=") {
                    for ep in list.split(',').map(str::trim).filter(|e| !e.is_empty()) {
                        z.connect.push(check_zenoh_endpoint(ep).map_err(err)?);
                    }
                } else if let Some(list) = item.strip_prefix("listen=") {
                    for ep in list.split(',').map(str::trim).filter(|e| !e.is_empty()) {
                        z.listen.push(check_zenoh_endpoint(ep).map_err(err)?);
                    }
                } else if item.contains('/') {
                    z.connect.push(check_zenoh_endpoint(item).map_err(err)?);
                } else {
                    return Err(err(format!(
                        "unknown item `{item}` (expected client, peer, router, connect=..., \
                         listen=... or an endpoint like tcp/127.0.0.1:7447)"
                    )));
                }
            }
            if z.mode == ZenohMode::Client && z.connect.is_empty() {
                return Err(err(
                    "a Zenoh client needs a router to connect to (connect=tcp/HOST:PORT)".into(),
                ));
            }
            if z.mode == ZenohMode::Router && z.listen.is_empty() {
                return Err(err(
                    "a Zenoh router needs an endpoint to listen on (listen=tcp/HOST:PORT)".into(),
                ));
            }
            return Ok(Endpoint::Zenoh(z));
        }
        let addr = spec.strip_prefix("tcp/").unwrap_or(spec);
        check_host_port(addr).map_err(err)?;
        Ok(Endpoint::Tcp(addr.to_string()))
    }

    pub fn is_zenoh(&self) -> bool {
        matches!(self, Endpoint::Zenoh(_))
    }
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Endpoint::Tcp(a) => f.write_str(a),
            Endpoint::Zenoh(z) => z.fmt(f),
        }
    }
}

/// Checks a Zenoh endpoint: `tcp/HOST:PORT` (the only transport built).
pub fn check_zenoh_endpoint(ep: &str) -> Result<String, String> {
    let Some(addr) = ep.strip_prefix("tcp/") else {
        return Err(format!(
            "Zenoh endpoint `{ep}` is not `tcp/HOST:PORT` (only the TCP transport is built)"
        ));
    };
    check_host_port(addr).map_err(|e| format!("Zenoh endpoint `{ep}`: {e}"))?;
    Ok(ep.to_string())
}

fn check_host_port(addr: &str) -> Result<(), String> {
    let Some((host, port)) = addr.rsplit_once(':') else {
        return Err(format!("`{addr}` has no port (expected HOST:PORT)"));
    };
    if host.is_empty() || host.contains(|c: char| c.is_whitespace() || c == '/' || c == ',') {
        return Err(format!("`{addr}` has no valid host (expected HOST:PORT)"));
    }
    if port.parse::<u16>().is_err() {
        return Err(format!("`{addr}`: port `{port}` is not a number 0..=65535"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tcp_addresses() {
        assert_eq!(
            Endpoint::parse("127.0.0.1:7450").unwrap(),
            Endpoint::Tcp("127.0.0.1:7450".into())
        );
        assert_eq!(
            Endpoint::parse("tcp/localhost:1").unwrap(),
            Endpoint::Tcp("localhost:1".into())
        );
        for bad in ["", "127.0.0.1", "127.0.0.1:x", ":80", "127.0.0.1:70000"] {
            assert!(Endpoint::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn zenoh_specs_round_trip() {
        let z = Endpoint::parse("zenoh:tcp/127.0.0.1:7447").unwrap();
        assert_eq!(
            z,
            Endpoint::Zenoh(ZenohEndpoints::client("tcp/127.0.0.1:7447"))
        );
        assert_eq!(z.to_string(), "zenoh:client;connect=tcp/127.0.0.1:7447");
        let p = Endpoint::parse(
            "zenoh:peer;connect=tcp/10.0.0.1:7447, tcp/10.0.0.2:7447;listen=tcp/0.0.0.0:0",
        )
        .unwrap();
        let Endpoint::Zenoh(zp) = &p else {
            panic!("{p:?}")
        };
        assert_eq!(zp.mode, ZenohMode::Peer);
        assert_eq!(zp.connect.len(), 2);
        assert_eq!(zp.listen, vec!["tcp/0.0.0.0:0".to_string()]);
        assert_eq!(Endpoint::parse(&p.to_string()).unwrap(), p);
    }

    #[test]
    fn bad_zenoh_specs_say_why() {
        let cases = [
            ("zenoh:client", "needs a router"),
            ("zenoh:router", "needs an endpoint to listen"),
            ("zenoh:udp/1.2.3.4:5", "only the TCP transport"),
            ("zenoh:client;peer;connect=tcp/a:1", "twice"),
            ("zenoh:bogus", "unknown item `bogus`"),
            ("zenoh:connect=tcp/a:port", "not a number"),
        ];
        for (spec, want) in cases {
            let e = Endpoint::parse(spec).unwrap_err().to_string();
            assert!(e.contains(want), "{spec}: {e}");
            assert!(e.contains(spec), "{spec}: {e}");
        }
    }
}
