//! Queries in: queryables, each a bounded queue of the [`Query`]s its key expression matches,
//! and the query itself, answered by any number of replies and ended when dropped.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use bytes::Bytes;

use super::builder::{Builder, Request};
use super::declaration::Declaration;
use super::error::{BusError, RecvError};
use super::handle::Session;
use super::state::{Entry, Inner};
use crate::connection::Outgoing;
use crate::frame::{DeclKind, Message};
use crate::keyexpr::{IntoKeyExpr, KeyExpr};
use crate::queue::Queue;

#[cfg(feature = "zenoh")]
use super::zenoh_backend;

/// A queryable being declared.
pub type QueryableBuilder<'a> = Builder<'a, QueryableRequest>;

/// A queryable has no options.
pub struct QueryableRequest;

impl Request for QueryableRequest {
    type Output = Queryable;
    async fn send(self, session: &Session, key: KeyExpr) -> Result<Queryable, BusError> {
        let inner = &session.inner;
        let id = session.next_id()?;
        let kind = DeclKind::Queryable;
        let queue = Arc::new(Queue::new(inner.config.subscriber_capacity));
        #[cfg(feature = "zenoh")]
        if let Some(z) = inner.zenoh() {
            let decl = zenoh_backend::declare_queryable(z, &key, &queue, inner).await?;
            let decl = Declaration::on_zenoh(inner, id, kind, key, decl);
            return Ok(Queryable { decl, queue });
        }
        let entry = Entry {
            kind,
            key: key.clone(),
            history: false,
            queue: queue.clone(),
        };
        let decl = Declaration::on_router(inner, id, kind, key, false, |st| {
            st.queryables.insert(id, entry);
        });
        Ok(Queryable { decl, queue })
    }
}

impl Session {
    pub fn declare_queryable(&self, key: impl IntoKeyExpr) -> QueryableBuilder<'_> {
        Builder::new(self, key, QueryableRequest)
    }
}

/// Receives the queries matching its key expression; undeclared when dropped.
pub struct Queryable {
    decl: Declaration,
    queue: Arc<Queue<Query>>,
}

impl Queryable {
    pub fn key_expr(&self) -> &KeyExpr {
        self.decl.key()
    }
    pub async fn recv_async(&self) -> Result<Query, RecvError> {
        self.queue.pop().await.ok_or(RecvError)
    }
    pub fn try_recv(&self) -> Option<Query> {
        self.queue.try_pop()
    }
}

/// A query to answer. Reply any number of times; dropping it tells the querier this
/// queryable is done.
pub struct Query {
    pub(super) inner: Arc<Inner>,
    pub(super) rqid: u64,
    pub(super) key: KeyExpr,
    pub(super) parameters: String,
    pub(super) payload: Option<Bytes>,
    /// The Zenoh query, when this is the Zenoh backend (dropping it sends the final).
    #[cfg(feature = "zenoh")]
    pub(super) zquery: Option<zenoh::query::Query>,
}

impl Query {
    pub fn key_expr(&self) -> &KeyExpr {
        &self.key
    }
    pub fn parameters(&self) -> &str {
        &self.parameters
    }
    pub fn payload(&self) -> Option<&Bytes> {
        self.payload.as_ref()
    }

    /// Replies with a sample on `key` (which must intersect the query's key expression).
    pub async fn reply(
        &self,
        key: impl IntoKeyExpr,
        payload: impl Into<Bytes>,
    ) -> Result<(), BusError> {
        let key = key.into_key_expr()?;
        if !key.intersects(&self.key) {
            return Err(BusError::ReplyKey {
                key: key.to_string(),
                query: self.key.to_string(),
            });
        }
        self.send_reply(true, key.to_string(), payload.into()).await
    }

    /// Replies with an error.
    pub async fn reply_err(&self, payload: impl Into<Bytes>) -> Result<(), BusError> {
        self.send_reply(false, self.key.to_string(), payload.into())
            .await
    }

    async fn send_reply(&self, ok: bool, key: String, payload: Bytes) -> Result<(), BusError> {
        #[cfg(feature = "zenoh")]
        if let Some(q) = &self.zquery {
            return zenoh_backend::reply(q, ok, &key, payload).await;
        }
        let msg = Message::Reply {
            qid: self.rqid,
            ok,
            key,
            payload,
        };
        let frame = msg.to_frame(self.inner.config.max_frame)?;
        if !self.inner.is_connected.load(Ordering::Acquire) {
            return Ok(());
        }
        self.inner
            .out
            .push_block(
                Outgoing {
                    frame,
                    express: true,
                },
                None,
            )
            .await
            .map_err(|_| BusError::Closed)
    }
}

impl Drop for Query {
    fn drop(&mut self) {
        #[cfg(feature = "zenoh")]
        if self.zquery.is_some() {
            return;
        }
        self.inner.send_control(&Message::Final { qid: self.rqid });
    }
}
