//! The router: accepts sessions, keeps the declaration tables, routes data, queries and
//! liveliness between them.
//!
//! One task reads each connection and one writes it; the tables are shared under a mutex held
//! only for short, non-blocking sections. Routing a put copies nothing: the frame's bytes are
//! forwarded as they arrived to every session with a matching subscriber, through that
//! session's bounded outgoing queue, with the publisher's congestion policy. Each reader keeps
//! a cache of routes per key, invalidated by a generation counter that every declaration
//! change bumps.
//!
//! A connection is dropped, with its reason logged, when it sends a bad frame or a frame over
//! the limit, when its outgoing queue stays full for `block_timeout` under a blocking
//! publisher, or when a write to it makes no progress for `write_timeout`. Dropping it ends its
//! liveliness tokens. Nobody else waits on it: a full drop-policy queue just drops its oldest.
//!
//! The router answers gets on `@router/sessions`, `@router/keys` and
//! `@router/subscribers?key=K` itself (see `docs/bus.md`).
//!
//! One module per idea: `config` (limits and timeouts), `peer` (a connected session),
//! `tables` (what the router knows), `serve` (one connection's life), `routing` (what each
//! frame does) and `admin` (the `@router/` answers).

mod admin;
mod config;
mod peer;
mod routing;
mod serve;
mod tables;

use std::io;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::net::TcpListener;
use tokio::task::JoinSet;
use tracing::warn;

use serve::{serve, AbortOnDrop};
use tables::Shared;

pub use config::RouterConfig;

/// A bound router, ready to [`Router::run`].
pub struct Router {
    listener: TcpListener,
    shared: Arc<Shared>,
}

/// A router running on a tokio task; dropping the handle leaves it running, [`shutdown`]
/// stops it and closes every connection.
///
/// [`shutdown`]: RouterHandle::shutdown
pub struct RouterHandle {
    addr: SocketAddr,
    task: tokio::task::JoinHandle<io::Result<()>>,
}

impl RouterHandle {
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }
    /// Stops accepting and closes every session's connection.
    pub async fn shutdown(self) {
        self.task.abort();
        let _ = self.task.await;
    }
}

impl Router {
    /// Binds the listening socket (`host:port`, port 0 picks a free one).
    pub async fn bind(addr: &str, config: RouterConfig) -> io::Result<Router> {
        let listener = TcpListener::bind(addr)
            .await
            .map_err(|e| io::Error::new(e.kind(), format!("cannot listen on {addr}: {e}")))?;
        Ok(Router {
            listener,
            shared: Arc::new(Shared::new(config)),
        })
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Runs on a new task.
    pub fn spawn(self) -> io::Result<RouterHandle> {
        let addr = self.local_addr()?;
        Ok(RouterHandle {
            addr,
            task: tokio::spawn(self.run()),
        })
    }

    /// Serves until the future is dropped (which closes every connection) or accept fails
    /// unrecoverably.
    pub async fn run(self) -> io::Result<()> {
        let mut sessions = JoinSet::new();
        let ticker = tokio::spawn(tick(self.shared.clone()));
        let _stop_ticker = AbortOnDrop(ticker);
        loop {
            tokio::select! {
                accepted = self.listener.accept() => match accepted {
                    Ok((stream, addr)) => {
                        sessions.spawn(serve(self.shared.clone(), stream, addr));
                    }
                    Err(e) => {
                        // Out of file descriptors and the like: wait and keep serving the others.
                        warn!("accept failed: {e}");
                        tokio::time::sleep(Duration::from_millis(50)).await;
                    }
                },
                Some(_) = sessions.join_next(), if !sessions.is_empty() => {}
            }
        }
    }
}

/// Timers: expired queries and publication rates.
async fn tick(shared: Arc<Shared>) {
    let mut interval = tokio::time::interval(Duration::from_millis(250));
    let mut last_rates = Instant::now();
    loop {
        interval.tick().await;
        let now = Instant::now();
        let mut t = shared.tables();
        t.expire_queries(now);
        let dt = now.duration_since(last_rates).as_secs_f64();
        if dt >= 1.0 {
            last_rates = now;
            t.update_rates(dt);
        }
    }
}
