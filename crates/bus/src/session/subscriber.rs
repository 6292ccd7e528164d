//! Samples in: subscribers (and liveliness subscribers, the same handle on the token set),
//! each a bounded queue of the [`Sample`]s whose keys its key expression matches.

use std::sync::Arc;

use super::builder::{Builder, Request};
use super::declaration::Declaration;
use super::error::{BusError, RecvError};
use super::handle::Session;
use super::sample::Sample;
use super::state::Entry;
use crate::frame::DeclKind;
use crate::keyexpr::{IntoKeyExpr, KeyExpr};
use crate::queue::Queue;

#[cfg(feature = "zenoh")]
use super::zenoh_backend;

/// A subscriber (or liveliness subscriber) being declared.
pub type SubscriberBuilder<'a> = Builder<'a, SubscriberRequest>;

/// The options of a subscriber.
pub struct SubscriberRequest {
    capacity: usize,
    liveliness: bool,
    history: bool,
}

impl SubscriberRequest {
    /// A subscriber to samples, or (`liveliness`) to tokens coming and going.
    pub(super) fn new(session: &Session, liveliness: bool) -> SubscriberRequest {
        SubscriberRequest {
            capacity: session.inner.config.subscriber_capacity,
            liveliness,
            history: false,
        }
    }
}

impl SubscriberBuilder<'_> {
    /// Samples queued before the publisher's congestion policy applies.
    pub fn capacity(mut self, capacity: usize) -> Self {
        self.request.capacity = capacity;
        self
    }
    /// For a liveliness subscriber: start with the tokens alive now.
    pub fn history(mut self, history: bool) -> Self {
        self.request.history = history;
        self
    }
}

impl Request for SubscriberRequest {
    type Output = Subscriber;
    async fn send(self, session: &Session, key: KeyExpr) -> Result<Subscriber, BusError> {
        let inner = &session.inner;
        let id = session.next_id()?;
        let kind = if self.liveliness {
            DeclKind::LivelinessSubscriber
        } else {
            DeclKind::Subscriber
        };
        let queue = Arc::new(Queue::new(self.capacity));
        #[cfg(feature = "zenoh")]
        if let Some(z) = inner.zenoh() {
            let decl = if self.liveliness {
                zenoh_backend::declare_liveliness_subscriber(z, &key, self.history, &queue).await?
            } else {
                zenoh_backend::declare_subscriber(z, &key, &queue, inner.config.block_timeout)
                    .await?
            };
            let decl = Declaration::on_zenoh(inner, id, kind, key, decl);
            return Ok(Subscriber { decl, queue });
        }
        let entry = Entry {
            kind,
            key: key.clone(),
            history: self.history,
            queue: queue.clone(),
        };
        let decl = Declaration::on_router(inner, id, kind, key, self.history, |st| {
            if self.liveliness {
                st.live_subs.insert(id, entry);
            } else {
                st.subs.insert(id, entry);
                st.routes.clear();
            }
        });
        Ok(Subscriber { decl, queue })
    }
}

impl Session {
    pub fn declare_subscriber(&self, key: impl IntoKeyExpr) -> SubscriberBuilder<'_> {
        Builder::new(self, key, SubscriberRequest::new(self, false))
    }
}

/// Receives the samples of the keys it matches; undeclared when dropped.
pub struct Subscriber {
    decl: Declaration,
    queue: Arc<Queue<Sample>>,
}

impl Subscriber {
    pub fn key_expr(&self) -> &KeyExpr {
        self.decl.key()
    }
    /// The next sample; an error once undeclared or the session is closed.
    pub async fn recv_async(&self) -> Result<Sample, RecvError> {
        self.queue.pop().await.ok_or(RecvError)
    }
    /// A queued sample, if any.
    pub fn try_recv(&self) -> Option<Sample> {
        self.queue.try_pop()
    }
    /// Samples dropped (oldest first) because this subscriber's queue was full.
    pub fn dropped(&self) -> u64 {
        self.queue.dropped()
    }
}
