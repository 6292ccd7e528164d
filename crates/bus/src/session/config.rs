//! What a session is opened with: where the bus is, and how to behave on it.

use std::time::Duration;

use crate::endpoint::{Endpoint, EndpointError};
use crate::frame::DEFAULT_MAX_FRAME;

/// The router's address when neither `--connect` nor `UMR_BUS` says otherwise.
pub const DEFAULT_ROUTER: &str = "127.0.0.1:7450";
/// Environment variable naming the router's address.
pub const ROUTER_ENV: &str = "UMR_BUS";

/// How to reach the bus and how to behave on it.
#[derive(Debug, Clone)]
pub struct Config {
    /// Where to connect: `host:port` or `tcp/host:port` (our router), or `zenoh:...` (a Zenoh
    /// session; see [`crate::endpoint`]).
    pub connect: String,
    /// Shown by the router in its logs and in `umr bus list`.
    pub name: String,
    /// Reconnect (and re-declare) when the router goes away.
    pub reconnect: bool,
    pub max_frame: usize,
    /// Outgoing frames queued before the congestion policy applies.
    pub queue_capacity: usize,
    /// Default capacity of a subscriber's queue.
    pub subscriber_capacity: usize,
    /// How long a blocking sample waits for a subscriber that does not read before it is dropped
    /// (so one stuck consumer cannot freeze the whole session).
    pub block_timeout: Duration,
    pub connect_timeout: Duration,
    pub write_timeout: Duration,
}

impl Default for Config {
    /// Connects to `UMR_BUS` if set, else to [`DEFAULT_ROUTER`].
    fn default() -> Self {
        Config {
            connect: std::env::var(ROUTER_ENV).unwrap_or_else(|_| DEFAULT_ROUTER.to_string()),
            name: std::env::current_exe()
                .ok()
                .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| "umr".to_string()),
            reconnect: true,
            max_frame: DEFAULT_MAX_FRAME,
            queue_capacity: 8192,
            subscriber_capacity: 1024,
            block_timeout: Duration::from_secs(10),
            connect_timeout: Duration::from_secs(5),
            write_timeout: Duration::from_secs(10),
        }
    }
}

impl Config {
    /// The default configuration, connecting to `endpoint`.
    pub fn connect(endpoint: impl Into<String>) -> Config {
        Config {
            connect: endpoint.into(),
            ..Config::default()
        }
    }

    pub fn name(mut self, name: impl Into<String>) -> Config {
        self.name = name.into();
        self
    }

    pub(super) fn address(&self) -> &str {
        self.connect.strip_prefix("tcp/").unwrap_or(&self.connect)
    }

    /// The backend and endpoints [`Config::connect`] names.
    pub fn endpoint(&self) -> Result<Endpoint, EndpointError> {
        Endpoint::parse(&self.connect)
    }
}
