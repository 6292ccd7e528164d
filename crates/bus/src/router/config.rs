//! A router's limits and timeouts.

use std::time::Duration;

use crate::frame::DEFAULT_MAX_FRAME;

/// Limits and timeouts of a router.
#[derive(Debug, Clone)]
pub struct RouterConfig {
    /// Largest frame body accepted or sent.
    pub max_frame: usize,
    /// Outgoing frames queued per session before the congestion policy applies.
    pub queue_capacity: usize,
    /// How long a blocking publisher waits on a full session before that session is dropped.
    pub block_timeout: Duration,
    /// How long a write may make no progress before the session is dropped as not reading.
    pub write_timeout: Duration,
    /// How long a new connection has to say hello.
    pub hello_timeout: Duration,
    /// Default timeout of a get that names none.
    pub default_query_timeout: Duration,
}

impl Default for RouterConfig {
    fn default() -> Self {
        RouterConfig {
            max_frame: DEFAULT_MAX_FRAME,
            queue_capacity: 8192,
            block_timeout: Duration::from_secs(5),
            write_timeout: Duration::from_secs(10),
            hello_timeout: Duration::from_secs(5),
            default_query_timeout: Duration::from_secs(10),
        }
    }
}
