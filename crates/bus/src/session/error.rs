//! What a session call fails with.

use crate::endpoint::EndpointError;
use crate::frame::FrameError;
use crate::keyexpr::KeyExprError;

/// Everything a session call can fail with.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error(transparent)]
    KeyExpr(#[from] KeyExprError),
    #[error(
        "cannot connect to the bus router at {addr}: {detail} (is `umr bus router` running? \
         pass --connect ADDR or set UMR_BUS)"
    )]
    Connect { addr: String, detail: String },
    #[error("the bus router at {addr} refused this session: {reason}")]
    Refused { addr: String, reason: String },
    #[error("handshake with {addr} failed: {detail}")]
    Handshake { addr: String, detail: String },
    #[error("message refused: {0}")]
    Frame(#[from] FrameError),
    #[error("reply key `{key}` does not match the query's key expression `{query}`")]
    ReplyKey { key: String, query: String },
    #[error("the session is closed")]
    Closed,
    #[error(transparent)]
    Endpoint(#[from] EndpointError),
    #[error(
        "`{spec}` asks for the Zenoh backend, but this binary was built without the `zenoh` \
         feature (build with `cargo build -p umr-cli --features zenoh`, or use bus.backend = \"tcp\")"
    )]
    ZenohNotBuilt { spec: String },
    #[error("zenoh: {0}")]
    Zenoh(String),
}

/// The receiving end is closed: the declaration was undeclared, the session closed, or (for
/// replies) every replier finished or the timeout passed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the stream is closed")]
pub struct RecvError;
