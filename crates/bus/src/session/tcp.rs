//! The TCP backend's link to our router: the handshake, then one task that serves the
//! connection and, when it is lost, reconnects and re-declares everything.

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::TcpStream;
use tracing::{debug, info, warn};

use super::config::Config;
use super::dispatch::read_loop;
use super::error::BusError;
use super::state::{lock, Inner};
use crate::connection::{write_loop, FrameReader};
use crate::frame::{DeclKind, Message, PROTOCOL_VERSION};

type Connection = (FrameReader<OwnedReadHalf>, OwnedWriteHalf);

/// Opens a session on our router (`open` for a `host:port` endpoint): connected, with its
/// connection task running.
pub(super) async fn open(config: Config) -> Result<Arc<Inner>, BusError> {
    let ((reader, writer), session_id) = connect(&config).await?;
    let out_capacity = config.queue_capacity;
    let inner = Arc::new(Inner::new(config, out_capacity, session_id));
    // The runtime holds the inner state, not the owner, so dropping the last Session ends it.
    let runtime = tokio::spawn(run(inner.clone(), reader, writer));
    *lock(&inner.runtime) = Some(runtime);
    let mut rx = inner.connected.subscribe();
    // The runtime marks the connection usable after re-declaring (here: nothing yet).
    let _ = tokio::time::timeout(Duration::from_secs(5), rx.wait_for(|c| *c)).await;
    Ok(inner)
}

/// Connects and shakes hands: our hello, the router's welcome (with this session's id).
async fn connect(config: &Config) -> Result<(Connection, u64), BusError> {
    use tokio::io::AsyncWriteExt;
    let addr = config.address().to_string();
    let stream = dial(config, &addr).await?;
    let (rd, mut wr) = stream.into_split();
    let hello = Message::Hello {
        version: PROTOCOL_VERSION,
        name: config.name.chars().take(200).collect(),
    }
    .to_frame(config.max_frame)?;
    let handshake_err = |detail: String| BusError::Handshake {
        addr: addr.clone(),
        detail,
    };
    wr.write_all(&hello)
        .await
        .map_err(|e| handshake_err(e.to_string()))?;
    let mut reader = FrameReader::new(rd, config.max_frame);
    let first = tokio::time::timeout(config.connect_timeout, reader.read_frame())
        .await
        .map_err(|_| handshake_err(format!("no welcome within {:?}", config.connect_timeout)))?
        .map_err(|e| handshake_err(e.to_string()))?
        .ok_or_else(|| handshake_err("the router closed the connection".to_string()))?;
    match Message::parse(&first.body()).map_err(|e| handshake_err(e.to_string()))? {
        Message::Welcome {
            version,
            session_id,
        } if version == PROTOCOL_VERSION => Ok(((reader, wr), session_id)),
        Message::Welcome { version, .. } => Err(handshake_err(format!(
            "protocol version mismatch: the router speaks version {version}, this client \
             speaks version {PROTOCOL_VERSION}"
        ))),
        Message::Refuse { reason } => Err(BusError::Refused { addr, reason }),
        other => Err(handshake_err(format!(
            "expected welcome, got a {} frame",
            other.name()
        ))),
    }
}

/// The TCP connection to `addr`, within the connect timeout.
async fn dial(config: &Config, addr: &str) -> Result<TcpStream, BusError> {
    let connect_err = |detail: String| BusError::Connect {
        addr: addr.to_string(),
        detail,
    };
    let stream = tokio::time::timeout(config.connect_timeout, TcpStream::connect(addr))
        .await
        .map_err(|_| connect_err(format!("no answer within {:?}", config.connect_timeout)))?
        .map_err(|e| connect_err(e.to_string()))?;
    let _ = stream.set_nodelay(true);
    Ok(stream)
}

/// The connection loop: serve a connection, and when it ends, reconnect and re-declare.
async fn run(inner: Arc<Inner>, reader: FrameReader<OwnedReadHalf>, writer: OwnedWriteHalf) {
    let mut conn = Some((reader, writer));
    loop {
        let (reader, writer) = match conn.take() {
            Some(c) => c,
            None => reconnect(&inner).await,
        };
        redeclare(&inner);
        // send_replace: `send` drops the value while nobody is subscribed yet (open() subscribes
        // after spawning this task), which left open() waiting out its 5 s timeout.
        inner.connected.send_replace(true);
        start_writer(&inner, writer);
        let reason = read_loop(&inner, reader).await;
        disconnected(&inner);
        if inner.closed.load(Ordering::Acquire) {
            return;
        }
        if !inner.config.reconnect {
            warn!("lost the bus router at {}: {reason}", inner.config.connect);
            inner.shutdown();
            return;
        }
        warn!(
            "lost the bus router at {}: {reason}; reconnecting",
            inner.config.connect
        );
    }
}

/// Connects again, retrying with a back-off from 20 ms doubling up to one second.
async fn reconnect(inner: &Inner) -> Connection {
    let mut backoff = Duration::from_millis(20);
    loop {
        match connect(&inner.config).await {
            Ok((conn, id)) => {
                inner.session_id.store(id, Ordering::Relaxed);
                info!("reconnected to the bus router at {}", inner.config.connect);
                return conn;
            }
            Err(e) => {
                debug!("reconnect failed: {e}");
                tokio::time::sleep(backoff).await;
                backoff = (backoff * 2).min(Duration::from_secs(1));
            }
        }
    }
}

/// Re-declares everything before any new put can be queued behind the declarations, then
/// marks the connection usable.
fn redeclare(inner: &Inner) {
    let mut st = lock(&inner.state);
    inner.link.out.clear();
    let mut decls = Vec::new();
    for (id, e) in &st.subs {
        decls.push(Inner::declare_msg(*id, e.kind, &e.key, false));
    }
    for (id, e) in &st.live_subs {
        decls.push(Inner::declare_msg(*id, e.kind, &e.key, e.history));
    }
    for (id, e) in &st.queryables {
        decls.push(Inner::declare_msg(*id, e.kind, &e.key, false));
    }
    for (id, key) in &st.tokens {
        decls.push(Inner::declare_msg(*id, DeclKind::Token, key, false));
    }
    for d in &decls {
        if let Some(o) = inner.link.frame(d) {
            inner.link.out.push_force(o);
        }
    }
    st.routes.clear();
    inner.link.is_connected.store(true, Ordering::Release);
}

/// The writer task of this connection: sends the outgoing queue in batches.
fn start_writer(inner: &Arc<Inner>, writer: OwnedWriteHalf) {
    let w_inner = inner.clone();
    let write_timeout = inner.config.write_timeout;
    let writer_task = tokio::spawn(async move {
        if let Err(e) = write_loop(writer, &w_inner.link.out, write_timeout).await {
            debug!("writer ended: {e}");
        }
    });
    *lock(&inner.writer) = Some(writer_task);
}

/// The connection is lost: stop writing, forget what was queued for it, end pending gets.
fn disconnected(inner: &Inner) {
    inner.link.is_connected.store(false, Ordering::Release);
    inner.connected.send_replace(false);
    if let Some(w) = lock(&inner.writer).take() {
        w.abort();
    }
    inner.link.out.clear();
    lock(&inner.state).end_gets();
}
