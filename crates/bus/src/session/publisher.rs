//! Samples out: `put` and `delete` on a session, and publishers (one key, validated once, for
//! repeated puts). On our router a sample is one data frame on the outgoing queue, with the
//! publisher's congestion policy deciding what happens when that queue is full.

use std::sync::atomic::Ordering;

use bytes::Bytes;

use super::builder::{Builder, Request};
use super::error::BusError;
use super::handle::Session;
use super::state::now_ns;
use crate::connection::Outgoing;
use crate::frame::{CongestionControl, DataRef, SampleKind};
use crate::keyexpr::{IntoKeyExpr, KeyExpr};

#[cfg(feature = "zenoh")]
use super::zenoh_backend;

/// A put or delete being built.
pub type PutBuilder<'a> = Builder<'a, PutRequest>;
/// A publisher being declared.
pub type PublisherBuilder<'a> = Builder<'a, PublisherRequest>;

/// How a sample travels: what happens when a queue on its way is full, and whether it may
/// wait to be batched with others.
#[derive(Debug, Clone, Copy)]
pub struct Qos {
    congestion: CongestionControl,
    express: bool,
}

impl Default for Qos {
    fn default() -> Self {
        Qos {
            congestion: CongestionControl::Drop,
            express: false,
        }
    }
}

/// A request that publishes, and so takes a [`Qos`].
pub trait Publishes {
    fn qos(&mut self) -> &mut Qos;
}

impl<R: Request + Publishes> Builder<'_, R> {
    pub fn congestion_control(mut self, c: CongestionControl) -> Self {
        self.request.qos().congestion = c;
        self
    }
    /// Send without waiting to batch with other messages.
    pub fn express(mut self, express: bool) -> Self {
        self.request.qos().express = express;
        self
    }
}

/// The options of a put or delete.
pub struct PutRequest {
    payload: Bytes,
    kind: SampleKind,
    qos: Qos,
}

impl Publishes for PutRequest {
    fn qos(&mut self) -> &mut Qos {
        &mut self.qos
    }
}

impl Request for PutRequest {
    type Output = ();
    async fn send(self, session: &Session, key: KeyExpr) -> Result<(), BusError> {
        session
            .send_data(&key, &self.payload, self.kind, self.qos)
            .await
    }
}

/// The options of a publisher.
#[derive(Default)]
pub struct PublisherRequest {
    qos: Qos,
}

impl Publishes for PublisherRequest {
    fn qos(&mut self) -> &mut Qos {
        &mut self.qos
    }
}

impl Request for PublisherRequest {
    type Output = Publisher;
    async fn send(self, session: &Session, key: KeyExpr) -> Result<Publisher, BusError> {
        let qos = self.qos;
        #[cfg(feature = "zenoh")]
        let zpub = match session.inner.zenoh() {
            Some(z) => {
                Some(zenoh_backend::declare_publisher(z, &key, qos.congestion, qos.express).await?)
            }
            None => None,
        };
        Ok(Publisher {
            session: session.clone(),
            key,
            qos,
            #[cfg(feature = "zenoh")]
            zpub,
        })
    }
}

impl Session {
    /// Publishes `payload` on `key` (Zenoh: `session.put(key, payload).await`).
    pub fn put(&self, key: impl IntoKeyExpr, payload: impl Into<Bytes>) -> PutBuilder<'_> {
        let request = PutRequest {
            payload: payload.into(),
            kind: SampleKind::Put,
            qos: Qos::default(),
        };
        Builder::new(self, key, request)
    }

    /// Publishes the deletion of `key`.
    pub fn delete(&self, key: impl IntoKeyExpr) -> PutBuilder<'_> {
        let request = PutRequest {
            payload: Bytes::new(),
            kind: SampleKind::Delete,
            qos: Qos::default(),
        };
        Builder::new(self, key, request)
    }

    /// A publisher on one key: validates the key once, for repeated puts.
    pub fn declare_publisher(&self, key: impl IntoKeyExpr) -> PublisherBuilder<'_> {
        Builder::new(self, key, PublisherRequest::default())
    }

    /// Sends one sample; while disconnected it is discarded and counted.
    async fn send_data(
        &self,
        key: &KeyExpr,
        payload: &[u8],
        kind: SampleKind,
        qos: Qos,
    ) -> Result<(), BusError> {
        let inner = &self.inner;
        if inner.closed.load(Ordering::Acquire) {
            return Err(BusError::Closed);
        }
        #[cfg(feature = "zenoh")]
        if let Some(z) = inner.zenoh() {
            return zenoh_backend::put(z, key, payload, kind, qos.congestion, qos.express).await;
        }
        let frame = DataRef {
            kind,
            congestion: qos.congestion,
            express: qos.express,
            timestamp_ns: now_ns(),
            key: key.as_str(),
            payload,
        }
        .to_frame(inner.config.max_frame)?;
        if !inner.link.is_connected.load(Ordering::Acquire) {
            inner.dropped_disconnected.fetch_add(1, Ordering::Relaxed);
            return Ok(());
        }
        let item = Outgoing {
            frame,
            express: qos.express,
        };
        match qos.congestion {
            CongestionControl::Drop => {
                inner.link.out.push_drop(item);
            }
            CongestionControl::Block => {
                if inner.link.out.push_block(item, None).await.is_err() {
                    return Err(BusError::Closed);
                }
            }
        }
        Ok(())
    }
}

/// Repeated puts on one key, with one congestion policy.
pub struct Publisher {
    session: Session,
    key: KeyExpr,
    qos: Qos,
    /// The Zenoh publisher (key declared once), when this is the Zenoh backend.
    #[cfg(feature = "zenoh")]
    zpub: Option<zenoh::pubsub::Publisher<'static>>,
}

impl Publisher {
    pub fn key_expr(&self) -> &KeyExpr {
        &self.key
    }
    pub async fn put(&self, payload: impl AsRef<[u8]>) -> Result<(), BusError> {
        self.publish(payload.as_ref(), SampleKind::Put).await
    }
    pub async fn delete(&self) -> Result<(), BusError> {
        self.publish(&[], SampleKind::Delete).await
    }

    async fn publish(&self, payload: &[u8], kind: SampleKind) -> Result<(), BusError> {
        #[cfg(feature = "zenoh")]
        if let (Some(p), Some(z)) = (&self.zpub, self.session.inner.zenoh()) {
            return zenoh_backend::publish(z, p, payload, kind).await;
        }
        self.session
            .send_data(&self.key, payload, kind, self.qos)
            .await
    }
}
