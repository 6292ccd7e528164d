//! The client session: what every agent uses to talk on the bus.
//!
//! The API follows the `zenoh` crate's shape — [`open`] a [`Session`], then `put`, `delete`,
//! `declare_publisher`, `declare_subscriber`, `declare_queryable`, `get`, and `liveliness()`
//! with `declare_token`, `declare_subscriber` and `get`; builders are awaited; dropping a
//! declaration undeclares it — and names no transport type, so a Zenoh backend can sit behind
//! it later.
//!
//! One task per connection reads and dispatches; another writes the outgoing queue in batches.
//! When the router goes away the session reconnects by itself (back-off up to one second) and
//! re-declares its subscribers, queryables, tokens and liveliness subscribers. While it is
//! disconnected, puts are discarded (counted in [`Session::dropped_while_disconnected`]) and
//! pending gets end.
//!
//! With the `zenoh` feature, an endpoint `zenoh:...` (see [`crate::endpoint`]) opens a Zenoh
//! session instead: the same types, with the `zenoh` crate underneath (`zenoh_backend.rs`).
//!
//! One module per idea, as mini-redis has one per command: `handle` is the [`Session`]
//! itself; `config` and `error` what it is opened with and fails with; `state` what its
//! tasks share and `link` its sending side; `tcp` the connection to our router and `dispatch`
//! what arrives on it; `builder` the mechanism every awaited builder shares and `declaration`
//! what every declaration shares; `sample` what is received; then one module per kind:
//! `publisher` (put, delete, publishers), `subscriber`, `queryable` (and `query`, what it
//! receives), `get` and `liveliness`.

mod builder;
mod config;
mod declaration;
mod dispatch;
mod error;
mod get;
mod handle;
mod link;
mod liveliness;
mod publisher;
mod query;
mod queryable;
mod sample;
mod state;
mod subscriber;
mod tcp;
#[cfg(feature = "zenoh")]
mod zenoh_backend;

pub use config::{Config, DEFAULT_ROUTER, ROUTER_ENV};
pub use error::{BusError, RecvError};
pub use get::{GetBuilder, Replies};
pub use handle::{open, Session};
pub use liveliness::{Liveliness, LivelinessToken, TokenBuilder};
pub use publisher::{Publisher, PublisherBuilder, PutBuilder};
pub use query::Query;
pub use queryable::{Queryable, QueryableBuilder};
pub use sample::{Reply, ReplyError, Sample};
pub use subscriber::{Subscriber, SubscriberBuilder};
#[cfg(feature = "zenoh")]
pub use zenoh_backend::ZenohRouter;
