//! One session's connection: the handshake, the writer task, reading its frames until it
//! ends, and forgetting what it declared.

use std::io;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::TcpStream;
use tokio::sync::Notify;
use tracing::{info, warn};

use super::config::RouterConfig;
use super::peer::Peer;
use super::routing::Connection;
use super::tables::Shared;
use crate::connection::{write_loop, ConnectionError, FrameReader, RawFrame};
use crate::frame::{Message, PROTOCOL_VERSION};
use crate::queue::Queue;

/// A task that ends when this handle is dropped.
pub(super) struct AbortOnDrop(pub(super) tokio::task::JoinHandle<()>);
impl Drop for AbortOnDrop {
    fn drop(&mut self) {
        self.0.abort();
    }
}

/// Serves one session's connection, from its hello until it ends.
pub(super) async fn serve(shared: Arc<Shared>, stream: TcpStream, addr: SocketAddr) {
    let _ = stream.set_nodelay(true);
    let (rd, mut wr) = stream.into_split();
    let config = &shared.config;
    let mut reader = FrameReader::new(rd, config.max_frame);
    let Some(name) = handshake(config, &mut reader, &mut wr, addr).await else {
        return;
    };
    let peer = admit(&shared, name, addr);
    let writer = start_writer(&peer, wr, config.write_timeout);
    let mut conn = Connection::new(shared.clone(), peer.clone());
    if let Some(reason) = read_frames(&mut conn, &mut reader).await {
        peer.kill(reason);
    }
    let reason = peer.kill_reason();
    shared.tables().remove_peer(peer.id);
    shared.generation.fetch_add(1, Ordering::Release);
    drop(writer);
    let id = peer.id;
    if reason == CLOSED_BY_CLIENT {
        info!("session {id} `{}` ({addr}) closed by the client", peer.name);
    } else {
        warn!("dropped session {id} `{}` ({addr}): {reason}", peer.name);
    }
}

const CLOSED_BY_CLIENT: &str = "closed by the client";

/// The session's name from its hello (the first frame, of our version); `None` once anything
/// else has been refused.
async fn handshake(
    config: &RouterConfig,
    reader: &mut FrameReader<OwnedReadHalf>,
    wr: &mut OwnedWriteHalf,
    addr: SocketAddr,
) -> Option<String> {
    let first = tokio::time::timeout(config.hello_timeout, reader.read_frame()).await;
    match hello(first, config.hello_timeout) {
        Ok(name) => Some(name),
        Err(reason) => {
            warn!("refused connection from {addr}: {reason}");
            refuse(wr, &reason, config.max_frame).await;
            // Closing with unread input would reset the connection and lose the refusal.
            reader.drain(Duration::from_millis(500)).await;
            None
        }
    }
}

/// Welcomes the session under a new id and enters it in the tables.
fn admit(shared: &Shared, name: String, addr: SocketAddr) -> Arc<Peer> {
    let config = &shared.config;
    let id = shared.next_session.fetch_add(1, Ordering::Relaxed);
    let peer = Arc::new(Peer {
        id,
        name,
        addr,
        out: Queue::new(config.queue_capacity),
        max_frame: config.max_frame,
        killed: Notify::new(),
        kill_reason: Mutex::new(None),
    });
    peer.send(&Message::Welcome {
        version: PROTOCOL_VERSION,
        session_id: id,
    });
    shared.tables().peers.insert(id, peer.clone());
    info!("session {id} `{}` connected from {addr}", peer.name);
    peer
}

/// The task writing the session's outgoing queue; a write that fails ends the session.
fn start_writer(peer: &Arc<Peer>, wr: OwnedWriteHalf, write_timeout: Duration) -> AbortOnDrop {
    let writer_peer = peer.clone();
    // Aborted with this task too (router shutdown), so that the socket really closes.
    AbortOnDrop(tokio::spawn(async move {
        if let Err(e) = write_loop(wr, &writer_peer.out, write_timeout).await {
            writer_peer.kill(e.to_string());
        }
    }))
}

/// Handles the session's frames until it closes or sends one that ends it (the reason), or
/// until it is killed elsewhere (`None`: the killer gave the reason).
async fn read_frames(
    conn: &mut Connection,
    reader: &mut FrameReader<OwnedReadHalf>,
) -> Option<String> {
    let peer = conn.peer.clone();
    loop {
        let frame = tokio::select! {
            biased;
            _ = peer.killed.notified() => return None,
            f = reader.read_frame() => f,
        };
        match frame {
            Ok(Some(frame)) => {
                if let Err(reason) = conn.handle(frame).await {
                    return Some(reason);
                }
            }
            Ok(None) => return Some(CLOSED_BY_CLIENT.to_string()),
            Err(e) => return Some(describe(&e)),
        }
    }
}

fn describe(e: &ConnectionError) -> String {
    match e {
        ConnectionError::Io(io) if io.kind() == io::ErrorKind::ConnectionReset => {
            "connection reset by the client".to_string()
        }
        other => other.to_string(),
    }
}

fn hello(
    first: Result<Result<Option<RawFrame>, ConnectionError>, tokio::time::error::Elapsed>,
    timeout: Duration,
) -> Result<String, String> {
    let frame = match first {
        Err(_) => return Err(format!("no hello within {timeout:?}")),
        Ok(Err(e)) => return Err(format!("bad hello: {e}")),
        Ok(Ok(None)) => return Err("closed before saying hello".to_string()),
        Ok(Ok(Some(f))) => f,
    };
    match Message::parse(&frame.body()) {
        Ok(Message::Hello { version, name }) if version == PROTOCOL_VERSION => Ok(name),
        Ok(Message::Hello { version, .. }) => Err(format!(
            "protocol version mismatch: the client speaks version {version}, this router \
             speaks version {PROTOCOL_VERSION}"
        )),
        Ok(other) => Err(format!("expected hello, got a {} frame", other.name())),
        Err(e) => Err(format!("bad hello: {e}")),
    }
}

async fn refuse(wr: &mut OwnedWriteHalf, reason: &str, max_frame: usize) {
    use tokio::io::AsyncWriteExt;
    let msg = Message::Refuse {
        reason: reason.to_string(),
    };
    if let Ok(frame) = msg.to_frame(max_frame) {
        let _ = tokio::time::timeout(Duration::from_secs(1), wr.write_all(&frame)).await;
        let _ = wr.shutdown().await;
    }
}
