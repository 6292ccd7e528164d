//! Queries in: queryables, each a bounded queue of the [`Query`]s its key expression matches.

use std::sync::Arc;

use super::builder::{Builder, Request};
use super::declaration::Declaration;
use super::error::{BusError, RecvError};
use super::handle::Session;
use super::query::Query;
use super::state::Entry;
use crate::frame::DeclKind;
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
