//! Queries out: `get` (and the liveliness get, the same on the token set) and the stream of
//! [`Reply`]s it yields until every replier is done or its timeout passes.

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use bytes::Bytes;

use super::builder::{Builder, Request};
use super::error::{BusError, RecvError};
use super::handle::Session;
use super::sample::Reply;
use super::state::{lock, Inner};
use crate::connection::Outgoing;
use crate::frame::Message;
use crate::keyexpr::KeyExpr;
use crate::queue::Queue;

#[cfg(feature = "zenoh")]
use super::zenoh_backend;

/// A get (or liveliness get) being built.
pub type GetBuilder<'a> = Builder<'a, GetRequest>;

/// The options of a get.
pub struct GetRequest {
    parameters: String,
    payload: Option<Bytes>,
    timeout: Duration,
    liveliness: bool,
}

impl GetRequest {
    /// A get of the queryables, or (`liveliness`) of the tokens alive now; 10 s to answer.
    pub(super) fn new(parameters: String, liveliness: bool) -> GetRequest {
        GetRequest {
            parameters,
            payload: None,
            timeout: Duration::from_secs(10),
            liveliness,
        }
    }

    /// Asks our router; the replies come back through the dispatcher to `queue`. While
    /// disconnected, the get ends at once with no reply.
    fn send_to_router(
        self,
        inner: &Inner,
        qid: u32,
        key: &KeyExpr,
        queue: &Arc<Queue<Reply>>,
    ) -> Result<(), BusError> {
        let msg = Message::Get {
            qid,
            liveliness: self.liveliness,
            timeout_ms: self.timeout.as_millis().clamp(1, u32::MAX as u128) as u32,
            key: key.to_string(),
            parameters: self.parameters,
            payload: self.payload,
        };
        let frame = msg.to_frame(inner.config.max_frame)?;
        let mut st = lock(&inner.state);
        if inner.link.is_connected.load(Ordering::Acquire) {
            st.gets.insert(qid, queue.clone());
            inner.link.out.push_force(Outgoing {
                frame,
                express: true,
            });
        } else {
            queue.close();
        }
        Ok(())
    }
}

impl GetBuilder<'_> {
    pub fn payload(mut self, payload: impl Into<Bytes>) -> Self {
        self.request.payload = Some(payload.into());
        self
    }
    /// How long to wait for replies (default 10 s).
    pub fn timeout(mut self, timeout: Duration) -> Self {
        self.request.timeout = timeout;
        self
    }
}

impl Request for GetRequest {
    type Output = Replies;
    async fn send(self, session: &Session, key: KeyExpr) -> Result<Replies, BusError> {
        let inner = &session.inner;
        let qid = session.next_id()?;
        let queue = Arc::new(Queue::new(usize::MAX));
        let timeout = self.timeout;
        #[cfg(feature = "zenoh")]
        if let Some(z) = inner.zenoh() {
            zenoh_backend::get(
                z,
                &key,
                &self.parameters,
                self.payload,
                self.timeout,
                self.liveliness,
                &queue,
            )
            .await?;
            return Ok(Replies::new(inner, qid, queue, timeout));
        }
        self.send_to_router(inner, qid, &key, &queue)?;
        Ok(Replies::new(inner, qid, queue, timeout))
    }
}

impl Session {
    /// Queries the queryables matching `selector` (`keyexpr` or `keyexpr?parameters`).
    pub fn get(&self, selector: &str) -> GetBuilder<'_> {
        let (key, parameters) = match selector.split_once('?') {
            Some((k, p)) => (k, p.to_string()),
            None => (selector, String::new()),
        };
        Builder::new(self, key, GetRequest::new(parameters, false))
    }
}

/// The replies to a get, as they stream in; ends when every replier is done or at the timeout.
pub struct Replies {
    inner: Arc<Inner>,
    qid: u32,
    queue: Arc<Queue<Reply>>,
    deadline: tokio::time::Instant,
}

impl Replies {
    /// The replies of get `qid`, arriving on `queue`, until `timeout` from now.
    fn new(inner: &Arc<Inner>, qid: u32, queue: Arc<Queue<Reply>>, timeout: Duration) -> Self {
        Replies {
            inner: inner.clone(),
            qid,
            queue,
            deadline: tokio::time::Instant::now() + timeout,
        }
    }

    pub async fn recv_async(&self) -> Result<Reply, RecvError> {
        match tokio::time::timeout_at(self.deadline, self.queue.pop()).await {
            Ok(Some(r)) => Ok(r),
            Ok(None) | Err(_) => Err(RecvError),
        }
    }
}

impl Drop for Replies {
    fn drop(&mut self) {
        lock(&self.inner.state).gets.remove(&self.qid);
    }
}
