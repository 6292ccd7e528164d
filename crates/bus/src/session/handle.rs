//! The [`Session`] handle: opening one on either backend, what it tells about its
//! connection, and closing it. What it declares and sends is in the module of each kind.

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use super::config::Config;
use super::error::BusError;
use super::state::{lock, Inner};
use super::tcp;
#[cfg(feature = "zenoh")]
use super::zenoh_backend;
use crate::endpoint::Endpoint;

/// Closes the session when the last [`Session`] clone is dropped.
struct Owner(Arc<Inner>);

impl Drop for Owner {
    fn drop(&mut self) {
        self.0.shutdown();
    }
}

/// A connection to the bus. Cheap to clone; closed when the last clone is dropped (or by
/// [`Session::close`], which first sends what is queued).
#[derive(Clone)]
pub struct Session {
    pub(super) inner: Arc<Inner>,
    _owner: Arc<Owner>,
}

/// Opens a session: connects, says hello, and starts the background tasks. Fails if the first
/// connection cannot be made (later losses are handled by reconnecting).
///
/// `config.connect` chooses the backend: an address is our TCP router, `zenoh:...` a Zenoh
/// session (an error naming the endpoint if this build has no `zenoh` feature).
pub async fn open(config: Config) -> Result<Session, BusError> {
    match config.endpoint()? {
        Endpoint::Tcp(_) => tcp::open(config).await.map(Session::from_inner),
        #[cfg(feature = "zenoh")]
        Endpoint::Zenoh(z) => zenoh_backend::open(config, z)
            .await
            .map(Session::from_inner),
        #[cfg(not(feature = "zenoh"))]
        Endpoint::Zenoh(_) => Err(BusError::ZenohNotBuilt {
            spec: config.connect,
        }),
    }
}

impl Session {
    /// The handle on a newly opened session's state; the session closes when the last clone
    /// of it is dropped.
    fn from_inner(inner: Arc<Inner>) -> Session {
        Session {
            _owner: Arc::new(Owner(inner.clone())),
            inner,
        }
    }

    /// Whether this session runs on the Zenoh backend (a `zenoh:...` endpoint).
    pub fn is_zenoh(&self) -> bool {
        #[cfg(feature = "zenoh")]
        return self.inner.zenoh.is_some();
        #[cfg(not(feature = "zenoh"))]
        false
    }

    /// Whether the session is connected to a router right now.
    pub fn is_connected(&self) -> bool {
        self.inner.link.is_connected.load(Ordering::Acquire)
    }

    /// Waits until connected (with declarations re-sent); false on timeout or close.
    pub async fn wait_connected(&self, timeout: Duration) -> bool {
        let mut rx = self.inner.connected.subscribe();
        let result = tokio::time::timeout(timeout, rx.wait_for(|c| *c)).await;
        matches!(result, Ok(Ok(_)))
    }

    /// The id the router gave this session on its latest connection.
    pub fn session_id(&self) -> u64 {
        self.inner.session_id.load(Ordering::Relaxed)
    }

    /// Puts discarded because the router was unreachable at the time.
    pub fn dropped_while_disconnected(&self) -> u64 {
        self.inner.dropped_disconnected.load(Ordering::Relaxed)
    }

    /// Puts dropped (oldest first) because the outgoing queue was full.
    pub fn dropped_outgoing(&self) -> u64 {
        self.inner.link.out.dropped()
    }

    /// Sends what is queued (waiting at most two seconds), then closes the session.
    pub async fn close(self) {
        #[cfg(feature = "zenoh")]
        if let Some(z) = self.inner.zenoh() {
            self.inner.closed.store(true, Ordering::Release);
            if let Err(e) = z.close().await {
                tracing::debug!("closing the Zenoh session: {e}");
            }
            self.inner.shutdown();
            return;
        }
        self.inner.closed.store(true, Ordering::Release);
        self.inner.link.out.close();
        let writer = lock(&self.inner.writer).take();
        if let Some(mut w) = writer {
            if tokio::time::timeout(Duration::from_secs(2), &mut w)
                .await
                .is_err()
            {
                w.abort();
            }
        }
        self.inner.shutdown();
    }

    /// A fresh id for a declaration or a get, unless the session is closed.
    pub(super) fn next_id(&self) -> Result<u32, BusError> {
        if self.inner.closed.load(Ordering::Acquire) {
            return Err(BusError::Closed);
        }
        Ok(self.inner.next_id.fetch_add(1, Ordering::Relaxed))
    }
}
