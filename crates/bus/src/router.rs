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

use std::collections::{BTreeMap, HashMap};
use std::io;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bytes::Bytes;
use serde_json::json;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Notify;
use tokio::task::JoinSet;
use tracing::{debug, info, warn};

use crate::connection::{write_loop, ConnectionError, FrameReader, Outgoing, RawFrame};
use crate::frame::{
    CongestionControl, Data, DeclKind, Message, DEFAULT_MAX_FRAME, PROTOCOL_VERSION,
};
use crate::keyexpr::KeyExpr;
use crate::queue::{PushError, Queue};

/// Limits and timeouts of a router.
#[derive(Debug, Clone)]
pub struct RouterConfig {
    /// Largest frame body accepted or sent.
    pub max_frame: usize,
    /// Outgoing frames queued per session before the congestion policy applies.
    pub queue_capacity: usize,
    /// How long a blocking publisher waits on a full session before that session is dropped.
    pub block_timeout: Duration,
    /// How long a write may make no progress before the session is dropped as not reading.
    pub write_timeout: Duration,
    /// How long a new connection has to say hello.
    pub hello_timeout: Duration,
    /// Default timeout of a get that names none.
    pub default_query_timeout: Duration,
}

impl Default for RouterConfig {
    fn default() -> Self {
        RouterConfig {
            max_frame: DEFAULT_MAX_FRAME,
            queue_capacity: 8192,
            block_timeout: Duration::from_secs(5),
            write_timeout: Duration::from_secs(10),
            hello_timeout: Duration::from_secs(5),
            default_query_timeout: Duration::from_secs(10),
        }
    }
}

/// Distinct keys a reader caches, and the router keeps statistics for, before it stops adding:
/// a client inventing keys cannot grow the router without bound.
const MAX_CACHED_KEYS: usize = 4096;
const MAX_STAT_KEYS: usize = 20_000;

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
            shared: Arc::new(Shared {
                config,
                tables: Mutex::new(Tables::default()),
                generation: AtomicU64::new(0),
                next_session: AtomicU64::new(1),
                started: Instant::now(),
            }),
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

struct AbortOnDrop(tokio::task::JoinHandle<()>);
impl Drop for AbortOnDrop {
    fn drop(&mut self) {
        self.0.abort();
    }
}

struct Shared {
    config: RouterConfig,
    tables: Mutex<Tables>,
    generation: AtomicU64,
    next_session: AtomicU64,
    started: Instant,
}

impl Shared {
    fn tables(&self) -> std::sync::MutexGuard<'_, Tables> {
        self.tables.lock().unwrap_or_else(|p| p.into_inner())
    }
    fn now_ns(&self) -> u64 {
        self.started.elapsed().as_nanos() as u64
    }
}

/// One connected session, as the router sees it.
struct Peer {
    id: u64,
    name: String,
    addr: SocketAddr,
    out: Queue<Outgoing>,
    max_frame: usize,
    killed: Notify,
    kill_reason: Mutex<Option<String>>,
}

impl Peer {
    /// Ends the connection (idempotent; the first reason wins).
    fn kill(&self, reason: String) {
        let mut r = self.kill_reason.lock().unwrap_or_else(|p| p.into_inner());
        if r.is_none() {
            *r = Some(reason);
        }
        drop(r);
        self.out.close();
        self.killed.notify_one();
    }

    /// Queues a control message; control messages are never dropped.
    fn send(&self, msg: &Message) {
        match msg.to_frame(self.max_frame) {
            Ok(frame) => {
                self.out.push_force(Outgoing {
                    frame,
                    express: true,
                });
            }
            Err(e) => warn!("not sending {} to session {}: {e}", msg.name(), self.id),
        }
    }
}

/// Statistics of one publisher on one key, for `@router/keys`.
struct PubStats {
    publisher: String,
    session: u64,
    messages: AtomicU64,
    bytes: AtomicU64,
    last_ns: AtomicU64,
    rate_mhz: AtomicU64,
    prev_messages: AtomicU64,
    alive: AtomicBool,
}

struct PendingQuery {
    querier: Arc<Peer>,
    qid: u32,
    key: KeyExpr,
    /// One entry per queryable still to send its final (a session's id, repeated per queryable).
    waiting: Vec<u64>,
    deadline: Instant,
}

#[derive(Default)]
struct Tables {
    peers: HashMap<u64, Arc<Peer>>,
    subs: HashMap<(u64, u32), KeyExpr>,
    queryables: HashMap<(u64, u32), KeyExpr>,
    tokens: HashMap<(u64, u32), KeyExpr>,
    token_counts: BTreeMap<KeyExpr, usize>,
    live_subs: HashMap<(u64, u32), KeyExpr>,
    queries: HashMap<u64, PendingQuery>,
    next_rqid: u64,
    publications: HashMap<String, Vec<Arc<PubStats>>>,
    stat_keys: usize,
}

impl Tables {
    /// Sessions with at least one subscriber matching `key`.
    fn subscribers_of(&self, key: &KeyExpr) -> Vec<Arc<Peer>> {
        let mut ids: Vec<u64> = self
            .subs
            .iter()
            .filter(|(_, ke)| ke.intersects(key))
            .map(|((peer, _), _)| *peer)
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids.iter()
            .filter_map(|id| self.peers.get(id).cloned())
            .collect()
    }

    fn count_subscribers(&self, key: &KeyExpr) -> usize {
        self.subs.values().filter(|ke| ke.intersects(key)).count()
    }

    fn notify_liveliness(&self, key: &KeyExpr, alive: bool) {
        let mut ids: Vec<u64> = self
            .live_subs
            .iter()
            .filter(|(_, ke)| ke.intersects(key))
            .map(|((peer, _), _)| *peer)
            .collect();
        ids.sort_unstable();
        ids.dedup();
        let msg = Message::Liveliness {
            sub: 0,
            alive,
            key: key.to_string(),
        };
        for id in ids {
            if let Some(p) = self.peers.get(&id) {
                p.send(&msg);
            }
        }
    }

    fn add_token(&mut self, slot: (u64, u32), key: KeyExpr) {
        if let Some(old) = self.tokens.insert(slot, key.clone()) {
            self.release_token(&old);
        }
        let n = self.token_counts.entry(key.clone()).or_insert(0);
        *n += 1;
        if *n == 1 {
            self.notify_liveliness(&key, true);
        }
    }

    fn release_token(&mut self, key: &KeyExpr) {
        if let Some(n) = self.token_counts.get_mut(key) {
            *n -= 1;
            if *n == 0 {
                self.token_counts.remove(key);
                self.notify_liveliness(key, false);
            }
        }
    }

    /// Removes one queryable's pending final for `rqid`; answers the querier when none is left.
    fn finish_one(&mut self, rqid: u64, peer: u64) {
        let Some(q) = self.queries.get_mut(&rqid) else {
            return;
        };
        if let Some(i) = q.waiting.iter().position(|p| *p == peer) {
            q.waiting.swap_remove(i);
        }
        if q.waiting.is_empty() {
            let q = self.queries.remove(&rqid).expect("present above");
            q.querier.send(&Message::Final { qid: q.qid as u64 });
        }
    }

    /// Forgets everything a session declared; ends its tokens and its part in queries.
    fn remove_peer(&mut self, id: u64) {
        self.peers.remove(&id);
        self.subs.retain(|(p, _), _| *p != id);
        self.queryables.retain(|(p, _), _| *p != id);
        self.live_subs.retain(|(p, _), _| *p != id);
        let gone: Vec<KeyExpr> = self
            .tokens
            .iter()
            .filter(|((p, _), _)| *p == id)
            .map(|(_, k)| k.clone())
            .collect();
        self.tokens.retain(|(p, _), _| *p != id);
        for key in gone {
            self.release_token(&key);
        }
        self.queries.retain(|_, q| q.querier.id != id);
        let waiting: Vec<u64> = self
            .queries
            .iter()
            .filter(|(_, q)| q.waiting.contains(&id))
            .map(|(rqid, _)| *rqid)
            .collect();
        for rqid in waiting {
            if let Some(q) = self.queries.get_mut(&rqid) {
                q.waiting.retain(|p| *p != id);
            }
            self.finish_one(rqid, id);
        }
        for stats in self.publications.values().flatten() {
            if stats.session == id {
                stats.alive.store(false, Ordering::Relaxed);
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
        let expired: Vec<u64> = t
            .queries
            .iter()
            .filter(|(_, q)| q.deadline <= now)
            .map(|(id, _)| *id)
            .collect();
        for rqid in expired {
            if let Some(q) = t.queries.remove(&rqid) {
                debug!("query {} on `{}` timed out", q.qid, q.key);
                q.querier.send(&Message::Final { qid: q.qid as u64 });
            }
        }
        let dt = now.duration_since(last_rates).as_secs_f64();
        if dt >= 1.0 {
            last_rates = now;
            for s in t.publications.values().flatten() {
                let n = s.messages.load(Ordering::Relaxed);
                let prev = s.prev_messages.swap(n, Ordering::Relaxed);
                let rate = (n - prev) as f64 / dt;
                s.rate_mhz.store((rate * 1000.0) as u64, Ordering::Relaxed);
            }
        }
    }
}

async fn serve(shared: Arc<Shared>, stream: TcpStream, addr: SocketAddr) {
    let _ = stream.set_nodelay(true);
    let (rd, mut wr) = stream.into_split();
    let config = &shared.config;
    let mut reader = FrameReader::new(rd, config.max_frame);

    // Handshake: the first frame must be a hello of our version.
    let first = tokio::time::timeout(config.hello_timeout, reader.read_frame()).await;
    let name = match hello(first, config.hello_timeout) {
        Ok(name) => name,
        Err(reason) => {
            warn!("refused connection from {addr}: {reason}");
            refuse(&mut wr, &reason, config.max_frame).await;
            // Closing with unread input would reset the connection and lose the refusal.
            reader.drain(Duration::from_millis(500)).await;
            return;
        }
    };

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

    let writer_peer = peer.clone();
    let write_timeout = config.write_timeout;
    // Aborted with this task too (router shutdown), so that the socket really closes.
    let writer = AbortOnDrop(tokio::spawn(async move {
        if let Err(e) = write_loop(wr, &writer_peer.out, write_timeout).await {
            writer_peer.kill(e.to_string());
        }
    }));

    let mut conn = Connection {
        shared: shared.clone(),
        peer: peer.clone(),
        routes: HashMap::new(),
        stats: HashMap::new(),
        generation: u64::MAX,
    };
    let reason = loop {
        let frame = tokio::select! {
            biased;
            _ = peer.killed.notified() => break None,
            f = reader.read_frame() => f,
        };
        match frame {
            Ok(Some(frame)) => {
                if let Err(reason) = conn.handle(frame).await {
                    break Some(reason);
                }
            }
            Ok(None) => break Some("closed by the client".to_string()),
            Err(e) => break Some(describe(&e)),
        }
    };
    if let Some(reason) = reason {
        peer.kill(reason);
    }
    let reason = peer
        .kill_reason
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .clone()
        .unwrap_or_default();
    {
        let mut t = shared.tables();
        t.remove_peer(id);
    }
    shared.generation.fetch_add(1, Ordering::Release);
    drop(writer);
    if reason == "closed by the client" {
        info!("session {id} `{}` ({addr}) closed by the client", peer.name);
    } else {
        warn!("dropped session {id} `{}` ({addr}): {reason}", peer.name);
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

async fn refuse(wr: &mut tokio::net::tcp::OwnedWriteHalf, reason: &str, max_frame: usize) {
    use tokio::io::AsyncWriteExt;
    let msg = Message::Refuse {
        reason: reason.to_string(),
    };
    if let Ok(frame) = msg.to_frame(max_frame) {
        let _ = tokio::time::timeout(Duration::from_secs(1), wr.write_all(&frame)).await;
        let _ = wr.shutdown().await;
    }
}

/// A reader's state: its peer and its route cache.
struct Connection {
    shared: Arc<Shared>,
    peer: Arc<Peer>,
    routes: HashMap<String, Vec<Arc<Peer>>>,
    stats: HashMap<String, Arc<PubStats>>,
    generation: u64,
}

impl Connection {
    /// Handles one frame; an error is the reason to drop the connection.
    async fn handle(&mut self, frame: RawFrame) -> Result<(), String> {
        let msg = Message::parse(&frame.body()).map_err(|e| format!("bad frame: {e}"))?;
        match msg {
            Message::Data(d) => self.data(frame, d).await,
            Message::Declare {
                kind,
                id,
                key,
                history,
            } => self.declare(kind, id, &key, history),
            Message::Undeclare { kind, id } => {
                self.undeclare(kind, id);
                Ok(())
            }
            Message::Get {
                qid,
                liveliness,
                timeout_ms,
                key,
                parameters,
                payload,
            } => self.get(qid, liveliness, timeout_ms, &key, parameters, payload),
            Message::Reply {
                qid,
                ok,
                key,
                payload,
            } => {
                self.reply(qid, ok, key, payload);
                Ok(())
            }
            Message::Final { qid } => {
                self.shared.tables().finish_one(qid, self.peer.id);
                Ok(())
            }
            other => Err(format!(
                "protocol error: a client may not send a {} frame",
                other.name()
            )),
        }
    }

    async fn data(&mut self, frame: RawFrame, d: Data) -> Result<(), String> {
        let generation = self.shared.generation.load(Ordering::Acquire);
        if generation != self.generation {
            self.routes.clear();
            self.generation = generation;
        }
        if !self.routes.contains_key(&d.key) {
            let key = KeyExpr::new(&d.key).map_err(|e| format!("data frame: {e}"))?;
            let targets = {
                let mut t = self.shared.tables();
                if !self.stats.contains_key(&d.key)
                    && self.stats.len() < MAX_CACHED_KEYS
                    && t.stat_keys < MAX_STAT_KEYS
                {
                    let s = Arc::new(PubStats {
                        publisher: self.peer.name.clone(),
                        session: self.peer.id,
                        messages: AtomicU64::new(0),
                        bytes: AtomicU64::new(0),
                        last_ns: AtomicU64::new(0),
                        rate_mhz: AtomicU64::new(0),
                        prev_messages: AtomicU64::new(0),
                        alive: AtomicBool::new(true),
                    });
                    t.stat_keys += 1;
                    t.publications
                        .entry(d.key.clone())
                        .or_default()
                        .push(s.clone());
                    self.stats.insert(d.key.clone(), s);
                }
                t.subscribers_of(&key)
            };
            if self.routes.len() >= MAX_CACHED_KEYS {
                self.routes.clear();
            }
            self.routes.insert(d.key.clone(), targets);
        }
        if let Some(s) = self.stats.get(&d.key) {
            s.messages.fetch_add(1, Ordering::Relaxed);
            s.bytes.fetch_add(d.payload.len() as u64, Ordering::Relaxed);
            s.last_ns.store(self.shared.now_ns(), Ordering::Relaxed);
        }
        let targets = &self.routes[&d.key];
        for target in targets {
            let item = Outgoing {
                frame: frame.0.clone(),
                express: d.express,
            };
            match d.congestion {
                CongestionControl::Drop => {
                    target.out.push_drop(item);
                }
                CongestionControl::Block => {
                    match target
                        .out
                        .push_block(item, Some(self.shared.config.block_timeout))
                        .await
                    {
                        Ok(()) | Err(PushError::Closed) => {}
                        Err(PushError::Timeout) => target.kill(format!(
                            "stopped reading: its queue of {} frames stayed full for {:?} \
                             under a blocking publisher",
                            self.shared.config.queue_capacity, self.shared.config.block_timeout
                        )),
                    }
                }
            }
        }
        Ok(())
    }

    fn declare(&mut self, kind: DeclKind, id: u32, key: &str, history: bool) -> Result<(), String> {
        let key = KeyExpr::new(key).map_err(|e| format!("declare frame: {e}"))?;
        let slot = (self.peer.id, id);
        let mut t = self.shared.tables();
        match kind {
            DeclKind::Subscriber => {
                t.subs.insert(slot, key);
                self.shared.generation.fetch_add(1, Ordering::Release);
            }
            DeclKind::Queryable => {
                t.queryables.insert(slot, key);
            }
            DeclKind::Token => t.add_token(slot, key),
            DeclKind::LivelinessSubscriber => {
                if history {
                    for token in t.token_counts.keys().filter(|k| k.intersects(&key)) {
                        self.peer.send(&Message::Liveliness {
                            sub: id,
                            alive: true,
                            key: token.to_string(),
                        });
                    }
                }
                t.live_subs.insert(slot, key);
            }
        }
        Ok(())
    }

    fn undeclare(&mut self, kind: DeclKind, id: u32) {
        let slot = (self.peer.id, id);
        let mut t = self.shared.tables();
        match kind {
            DeclKind::Subscriber => {
                t.subs.remove(&slot);
                self.shared.generation.fetch_add(1, Ordering::Release);
            }
            DeclKind::Queryable => {
                t.queryables.remove(&slot);
            }
            DeclKind::Token => {
                if let Some(key) = t.tokens.remove(&slot) {
                    t.release_token(&key);
                }
            }
            DeclKind::LivelinessSubscriber => {
                t.live_subs.remove(&slot);
            }
        }
    }

    fn get(
        &mut self,
        qid: u32,
        liveliness: bool,
        timeout_ms: u32,
        key: &str,
        parameters: String,
        payload: Option<Bytes>,
    ) -> Result<(), String> {
        let key = KeyExpr::new(key).map_err(|e| format!("get frame: {e}"))?;
        let mut t = self.shared.tables();
        if liveliness {
            for token in t.token_counts.keys().filter(|k| k.intersects(&key)) {
                self.peer.send(&Message::Reply {
                    qid: qid as u64,
                    ok: true,
                    key: token.to_string(),
                    payload: Bytes::new(),
                });
            }
            self.peer.send(&Message::Final { qid: qid as u64 });
            return Ok(());
        }
        admin_replies(&t, &self.shared, &self.peer, qid, &key, &parameters);
        t.next_rqid += 1;
        let rqid = t.next_rqid;
        let mut waiting = Vec::new();
        for ((peer_id, qbl), qke) in &t.queryables {
            if !qke.intersects(&key) {
                continue;
            }
            if let Some(p) = t.peers.get(peer_id) {
                p.send(&Message::Query {
                    rqid,
                    queryable: *qbl,
                    key: key.to_string(),
                    parameters: parameters.clone(),
                    payload: payload.clone(),
                });
                waiting.push(*peer_id);
            }
        }
        if waiting.is_empty() {
            self.peer.send(&Message::Final { qid: qid as u64 });
            return Ok(());
        }
        let timeout = if timeout_ms == 0 {
            self.shared.config.default_query_timeout
        } else {
            Duration::from_millis(timeout_ms as u64)
        };
        t.queries.insert(
            rqid,
            PendingQuery {
                querier: self.peer.clone(),
                qid,
                key,
                waiting,
                deadline: Instant::now() + timeout,
            },
        );
        Ok(())
    }

    fn reply(&mut self, rqid: u64, ok: bool, key: String, payload: Bytes) {
        let t = self.shared.tables();
        let Some(q) = t.queries.get(&rqid) else {
            debug!(
                "reply to finished query {rqid} from session {}",
                self.peer.id
            );
            return;
        };
        if !q.waiting.contains(&self.peer.id) {
            warn!(
                "session {} replied to query {rqid} it was not asked",
                self.peer.id
            );
            return;
        }
        if ok {
            match KeyExpr::new(&key) {
                Ok(k) if k.intersects(&q.key) => {}
                Ok(_) => {
                    warn!(
                        "session {}: reply key `{key}` does not match query `{}`; dropped",
                        self.peer.id, q.key
                    );
                    return;
                }
                Err(e) => {
                    warn!("session {}: reply dropped: {e}", self.peer.id);
                    return;
                }
            }
        }
        q.querier.send(&Message::Reply {
            qid: q.qid as u64,
            ok,
            key,
            payload,
        });
    }
}

/// The router's own answers, under `@router/`.
fn admin_replies(
    t: &Tables,
    shared: &Shared,
    querier: &Peer,
    qid: u32,
    key: &KeyExpr,
    parameters: &str,
) {
    let admin = |leaf: &str| KeyExpr::new(&format!("@router/{leaf}")).expect("admin keys valid");
    let reply = |k: KeyExpr, body: serde_json::Value| {
        querier.send(&Message::Reply {
            qid: qid as u64,
            ok: true,
            key: k.to_string(),
            payload: Bytes::from(serde_json::to_vec(&body).expect("json values serialise")),
        });
    };
    let sessions = admin("sessions");
    if sessions.intersects(key) {
        let mut list: Vec<_> = t.peers.values().collect();
        list.sort_by_key(|p| p.id);
        let body: Vec<_> = list
            .iter()
            .map(|p| {
                let count = |m: &HashMap<(u64, u32), KeyExpr>| {
                    m.keys().filter(|(id, _)| *id == p.id).count()
                };
                json!({
                    "session": p.id,
                    "name": p.name,
                    "addr": p.addr.to_string(),
                    "subscribers": count(&t.subs),
                    "queryables": count(&t.queryables),
                    "tokens": count(&t.tokens),
                    "queued": p.out.len(),
                    "dropped": p.out.dropped(),
                })
            })
            .collect();
        reply(sessions, json!(body));
    }
    let keys = admin("keys");
    if keys.intersects(key) {
        let now = shared.now_ns();
        let mut names: Vec<&String> = t.publications.keys().collect();
        names.sort();
        let body: Vec<_> = names
            .into_iter()
            .map(|name| {
                let pubs = &t.publications[name];
                let messages: u64 = pubs
                    .iter()
                    .map(|s| s.messages.load(Ordering::Relaxed))
                    .sum();
                let bytes: u64 = pubs.iter().map(|s| s.bytes.load(Ordering::Relaxed)).sum();
                let rate: f64 = pubs
                    .iter()
                    .filter(|s| s.alive.load(Ordering::Relaxed))
                    .map(|s| s.rate_mhz.load(Ordering::Relaxed) as f64 / 1000.0)
                    .sum();
                let last = pubs.iter().map(|s| s.last_ns.load(Ordering::Relaxed)).max();
                let subscribers = KeyExpr::new(name).map_or(0, |k| t.count_subscribers(&k));
                json!({
                    "key": name,
                    "publishers": pubs.iter().map(|s| json!({
                        "name": s.publisher,
                        "session": s.session,
                        "connected": s.alive.load(Ordering::Relaxed),
                        "messages": s.messages.load(Ordering::Relaxed),
                    })).collect::<Vec<_>>(),
                    "messages": messages,
                    "bytes": bytes,
                    "rate_hz": rate,
                    "last_seen_s_ago": last.map(|l| now.saturating_sub(l) as f64 / 1e9),
                    "subscribers": subscribers,
                })
            })
            .collect();
        reply(keys, json!(body));
    }
    let subscribers = admin("subscribers");
    if subscribers.intersects(key) {
        let asked = parameters
            .split('&')
            .find_map(|p| p.strip_prefix("key="))
            .unwrap_or("**");
        let body = match KeyExpr::autocanonize(asked) {
            Ok(k) => json!({ "key": k.as_str(), "subscribers": t.count_subscribers(&k) }),
            Err(e) => json!({ "key": asked, "error": e.to_string() }),
        };
        reply(subscribers, body);
    }
}
