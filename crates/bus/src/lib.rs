//! The UMR message bus: Zenoh's model (key expressions, put/delete, subscribers, get and
//! queryables, liveliness tokens) over a small TCP protocol of our own.
//!
//! - [`admin`]: what the inspection tools ask the bus about itself, on either backend;
//! - [`endpoint`]: where a session connects, and with which backend (TCP router or Zenoh);
//! - [`keyexpr`]: key expressions, their canonical form and their matching (the pure
//!   `umr-keyexpr` crate, re-exported);
//! - [`frame`]: the wire format (length-prefixed frames, versioned hello);
//! - `connection`: framed reads and batched writes over a stream;
//! - [`router`]: the router process's core (accept loop, tables, routing);
//! - [`session`]: the client session every agent uses, shaped like the `zenoh` crate's.
//!
//! The bus knows nothing of UMR's messages: payloads are bytes (typed publish and subscribe
//! of `umr_msgs` messages is `umr_runtime::typed`).
//!
//! With the `zenoh` cargo feature, the same [`Session`] runs on the `zenoh` crate when its
//! endpoint is `zenoh:...`, and [`ZenohRouter`] routes in-process like `zenohd`.
//!
//! ```no_run
//! # async fn demo() -> Result<(), umr_bus::BusError> {
//! let session = umr_bus::open(umr_bus::Config::connect("127.0.0.1:7450")).await?;
//! let sub = session.declare_subscriber("umr/robot/*/state").await?;
//! session.put("umr/robot/cobot1/state", r#"{"x":1}"#).await?;
//! let sample = sub.recv_async().await.expect("open");
//! println!("{} {:?}", sample.key_expr(), sample.payload());
//! # Ok(()) }
//! ```

pub mod admin;
mod connection;
pub use umr_endpoint as endpoint;
pub mod frame;
pub use umr_keyexpr as keyexpr;
mod queue;
pub mod router;
pub mod session;

pub use endpoint::{Endpoint, EndpointError, ZenohEndpoints, ZenohMode, ZENOH_BUILT};
pub use frame::{CongestionControl, SampleKind, PROTOCOL_VERSION};
pub use keyexpr::{IntoKeyExpr, KeyExpr, KeyExprError};
pub use router::{Router, RouterConfig, RouterHandle};
#[cfg(feature = "zenoh")]
pub use session::ZenohRouter;
pub use session::{
    open, BusError, Config, LivelinessToken, Publisher, Query, Queryable, RecvError, Replies,
    Reply, ReplyError, Sample, Session, Subscriber, DEFAULT_ROUTER, ROUTER_ENV,
};
