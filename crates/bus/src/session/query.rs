//! A query to answer: its key expression, parameters and payload, any number of replies, and
//! the end of them (its final) when it is dropped.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use bytes::Bytes;

use super::error::BusError;
use super::link::Link;
use crate::connection::Outgoing;
use crate::frame::Message;
use crate::keyexpr::{IntoKeyExpr, KeyExpr};

#[cfg(feature = "zenoh")]
use super::zenoh_backend;

/// A query to answer. Reply any number of times; dropping it tells the querier this
/// queryable is done.
pub struct Query {
    pub(super) link: Arc<Link>,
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
        let frame = msg.to_frame(self.link.max_frame)?;
        if !self.link.is_connected.load(Ordering::Acquire) {
            return Ok(());
        }
        self.link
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
        self.link.send_control(&Message::Final { qid: self.rqid });
    }
}
