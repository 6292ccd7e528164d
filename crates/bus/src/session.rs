//! The client session: what every agent uses to talk on the bus.
//!
//! The API follows the `zenoh` crate's shape — [`open`] a [`Session`], then `put`, `delete`,
//! `declare_publisher`, `declare_subscriber`, `declare_queryable`, `get`, and `liveliness()`
//! with `declare_token`, `declare_subscriber` and `get`; builders are awaited; dropping a
//! declaration undeclares it — and names no transport type, so a Zenoh backend can sit behind
//! it later.
//!
//! One task per connection reads and dispatches; another writes the outgoing queue in batches.
//! When the router goes away the session reconnects by itself (back-off up to one second) and
//! re-declares its subscribers, queryables, tokens and liveliness subscribers. While it is
//! disconnected, puts are discarded (counted in [`Session::dropped_while_disconnected`]) and
//! pending gets end.
//!
//! With the `zenoh` feature, an endpoint `zenoh:...` (see [`crate::endpoint`]) opens a Zenoh
//! session instead: the same types, with the `zenoh` crate underneath (`zenoh_backend.rs`).

use std::collections::HashMap;
use std::future::{Future, IntoFuture};
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use bytes::Bytes;
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::TcpStream;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tracing::{debug, info, warn};

use crate::connection::{write_loop, ConnectionError, FrameReader, Outgoing};
use crate::endpoint::{Endpoint, EndpointError};
use crate::frame::{
    CongestionControl, DataRef, DeclKind, FrameError, Message, SampleKind, DEFAULT_MAX_FRAME,
    PROTOCOL_VERSION,
};
use crate::keyexpr::{IntoKeyExpr, KeyExpr, KeyExprError};
use crate::queue::{PushError, Queue};

#[cfg(feature = "zenoh")]
#[path = "zenoh_backend.rs"]
mod zenoh_backend;
#[cfg(feature = "zenoh")]
pub use zenoh_backend::ZenohRouter;

/// The router's address when neither `--connect` nor `UMR_BUS` says otherwise.
pub const DEFAULT_ROUTER: &str = "127.0.0.1:7450";
/// Environment variable naming the router's address.
pub const ROUTER_ENV: &str = "UMR_BUS";

type BoxFuture<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

/// How to reach the bus and how to behave on it.
#[derive(Debug, Clone)]
pub struct Config {
    /// Where to connect: `host:port` or `tcp/host:port` (our router), or `zenoh:...` (a Zenoh
    /// session; see [`crate::endpoint`]).
    pub connect: String,
    /// Shown by the router in its logs and in `umr bus list`.
    pub name: String,
    /// Reconnect (and re-declare) when the router goes away.
    pub reconnect: bool,
    pub max_frame: usize,
    /// Outgoing frames queued before the congestion policy applies.
    pub queue_capacity: usize,
    /// Default capacity of a subscriber's queue.
    pub subscriber_capacity: usize,
    /// How long a blocking sample waits for a subscriber that does not read before it is dropped
    /// (so one stuck consumer cannot freeze the whole session).
    pub block_timeout: Duration,
    pub connect_timeout: Duration,
    pub write_timeout: Duration,
}

impl Default for Config {
    /// Connects to `UMR_BUS` if set, else to [`DEFAULT_ROUTER`].
    fn default() -> Self {
        Config {
            connect: std::env::var(ROUTER_ENV).unwrap_or_else(|_| DEFAULT_ROUTER.to_string()),
            name: std::env::current_exe()
                .ok()
                .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| "umr".to_string()),
            reconnect: true,
            max_frame: DEFAULT_MAX_FRAME,
            queue_capacity: 8192,
            subscriber_capacity: 1024,
            block_timeout: Duration::from_secs(10),
            connect_timeout: Duration::from_secs(5),
            write_timeout: Duration::from_secs(10),
        }
    }
}

impl Config {
    /// The default configuration, connecting to `endpoint`.
    pub fn connect(endpoint: impl Into<String>) -> Config {
        Config {
            connect: endpoint.into(),
            ..Config::default()
        }
    }

    pub fn name(mut self, name: impl Into<String>) -> Config {
        self.name = name.into();
        self
    }

    fn address(&self) -> &str {
        self.connect.strip_prefix("tcp/").unwrap_or(&self.connect)
    }

    /// The backend and endpoints [`Config::connect`] names.
    pub fn endpoint(&self) -> Result<Endpoint, EndpointError> {
        Endpoint::parse(&self.connect)
    }
}

/// Everything a session call can fail with.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error(transparent)]
    KeyExpr(#[from] KeyExprError),
    #[error(
        "cannot connect to the bus router at {addr}: {detail} (is `umr bus router` running? \
         pass --connect ADDR or set UMR_BUS)"
    )]
    Connect { addr: String, detail: String },
    #[error("the bus router at {addr} refused this session: {reason}")]
    Refused { addr: String, reason: String },
    #[error("handshake with {addr} failed: {detail}")]
    Handshake { addr: String, detail: String },
    #[error("message refused: {0}")]
    Frame(#[from] FrameError),
    #[error("reply key `{key}` does not match the query's key expression `{query}`")]
    ReplyKey { key: String, query: String },
    #[error("the session is closed")]
    Closed,
    #[error(transparent)]
    Endpoint(#[from] EndpointError),
    #[error(
        "`{spec}` asks for the Zenoh backend, but this binary was built without the `zenoh` \
         feature (build with `cargo build -p umr-cli --features zenoh`, or use bus.backend = \"tcp\")"
    )]
    ZenohNotBuilt { spec: String },
    #[error("zenoh: {0}")]
    Zenoh(String),
}

/// The receiving end is closed: the declaration was undeclared, the session closed, or (for
/// replies) every replier finished or the timeout passed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the stream is closed")]
pub struct RecvError;

/// A value (or deletion) received on a key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sample {
    pub(crate) key: KeyExpr,
    payload: Bytes,
    kind: SampleKind,
    timestamp_ns: u64,
    congestion: CongestionControl,
}

impl Sample {
    pub fn key_expr(&self) -> &KeyExpr {
        &self.key
    }
    pub fn payload(&self) -> &Bytes {
        &self.payload
    }
    pub fn kind(&self) -> SampleKind {
        self.kind
    }
    /// The publisher's wall clock when it published, ns since the Unix epoch (0 if unknown).
    pub fn timestamp_ns(&self) -> u64 {
        self.timestamp_ns
    }
    pub fn congestion_control(&self) -> CongestionControl {
        self.congestion
    }
}

/// An error reply to a get.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplyError {
    payload: Bytes,
}

impl ReplyError {
    pub fn payload(&self) -> &Bytes {
        &self.payload
    }
}

/// One reply to a get.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    result: Result<Sample, ReplyError>,
}

impl Reply {
    pub fn result(&self) -> Result<&Sample, &ReplyError> {
        self.result.as_ref()
    }
    pub fn into_result(self) -> Result<Sample, ReplyError> {
        self.result
    }
}

struct Entry<T> {
    kind: DeclKind,
    key: KeyExpr,
    history: bool,
    queue: Arc<Queue<T>>,
}

/// A received key's expression and the queues of the subscribers it matches.
type Route = (KeyExpr, Vec<Arc<Queue<Sample>>>);

#[derive(Default)]
struct State {
    subs: HashMap<u32, Entry<Sample>>,
    live_subs: HashMap<u32, Entry<Sample>>,
    queryables: HashMap<u32, Entry<Query>>,
    tokens: HashMap<u32, KeyExpr>,
    gets: HashMap<u32, Arc<Queue<Reply>>>,
    /// Per received key: its key expression and the queues of the subscribers it matches.
    routes: HashMap<String, Route>,
    /// The Zenoh backend's declarations, by our id (dropping one undeclares it).
    #[cfg(feature = "zenoh")]
    zdecls: HashMap<u32, zenoh_backend::Decl>,
}

struct Inner {
    config: Config,
    out: Queue<Outgoing>,
    state: Mutex<State>,
    connected: watch::Sender<bool>,
    is_connected: AtomicBool,
    closed: AtomicBool,
    next_id: AtomicU32,
    session_id: AtomicU64,
    dropped_disconnected: AtomicU64,
    runtime: Mutex<Option<JoinHandle<()>>>,
    writer: Mutex<Option<JoinHandle<()>>>,
    /// The Zenoh session, when this is the Zenoh backend.
    #[cfg(feature = "zenoh")]
    zenoh: Option<zenoh::Session>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl Inner {
    fn frame(&self, msg: &Message) -> Option<Outgoing> {
        match msg.to_frame(self.config.max_frame) {
            Ok(frame) => Some(Outgoing {
                frame,
                express: true,
            }),
            Err(e) => {
                warn!("not sending {}: {e}", msg.name());
                None
            }
        }
    }

    /// Queues a control message if connected (the state lock must be held by the caller when
    /// ordering with declarations matters).
    fn send_control(&self, msg: &Message) {
        if self.is_connected.load(Ordering::Acquire) {
            if let Some(o) = self.frame(msg) {
                self.out.push_force(o);
            }
        }
    }

    fn declare_msg(id: u32, kind: DeclKind, key: &KeyExpr, history: bool) -> Message {
        Message::Declare {
            kind,
            id,
            key: key.to_string(),
            history,
        }
    }

    fn undeclare(&self, kind: DeclKind, id: u32) {
        let mut st = lock(&self.state);
        let removed = match kind {
            DeclKind::Subscriber => st.subs.remove(&id).map(|e| e.queue.close()).is_some(),
            DeclKind::LivelinessSubscriber => {
                st.live_subs.remove(&id).map(|e| e.queue.close()).is_some()
            }
            DeclKind::Queryable => st.queryables.remove(&id).map(|e| e.queue.close()).is_some(),
            DeclKind::Token => st.tokens.remove(&id).is_some(),
        };
        if kind == DeclKind::Subscriber {
            st.routes.clear();
        }
        #[cfg(feature = "zenoh")]
        if self.zenoh.is_some() {
            let decl = st.zdecls.remove(&id);
            drop(st);
            drop(decl);
            return;
        }
        if removed && !self.closed.load(Ordering::Acquire) {
            self.send_control(&Message::Undeclare { kind, id });
        }
    }

    /// The Zenoh session, if this is the Zenoh backend.
    #[cfg(feature = "zenoh")]
    fn zenoh(&self) -> Option<&zenoh::Session> {
        self.zenoh.as_ref()
    }

    /// Closes everything, without flushing.
    fn shutdown(&self) {
        self.closed.store(true, Ordering::Release);
        self.is_connected.store(false, Ordering::Release);
        self.out.close();
        if let Some(w) = lock(&self.writer).take() {
            w.abort();
        }
        if let Some(r) = lock(&self.runtime).take() {
            r.abort();
        }
        let mut st = lock(&self.state);
        for e in st.subs.values().chain(st.live_subs.values()) {
            e.queue.close();
        }
        for e in st.queryables.values() {
            e.queue.close();
        }
        for q in st.gets.values() {
            q.close();
        }
        st.gets.clear();
        #[cfg(feature = "zenoh")]
        let zdecls = std::mem::take(&mut st.zdecls);
        drop(st);
        #[cfg(feature = "zenoh")]
        {
            drop(zdecls);
            zenoh_backend::close_in_background(self.zenoh.as_ref());
        }
        self.connected.send_replace(false);
    }
}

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
    inner: Arc<Inner>,
    _owner: Arc<Owner>,
}

/// Opens a session: connects, says hello, and starts the background tasks. Fails if the first
/// connection cannot be made (later losses are handled by reconnecting).
///
/// `config.connect` chooses the backend: an address is our TCP router, `zenoh:...` a Zenoh
/// session (an error naming the endpoint if this build has no `zenoh` feature).
pub async fn open(config: Config) -> Result<Session, BusError> {
    match config.endpoint()? {
        Endpoint::Tcp(_) => open_tcp(config).await,
        #[cfg(feature = "zenoh")]
        Endpoint::Zenoh(z) => zenoh_backend::open(config, z).await,
        #[cfg(not(feature = "zenoh"))]
        Endpoint::Zenoh(_) => Err(BusError::ZenohNotBuilt {
            spec: config.connect,
        }),
    }
}

async fn open_tcp(config: Config) -> Result<Session, BusError> {
    let (reader, writer, session_id) = connect(&config).await?;
    let (tx, _) = watch::channel(false);
    let inner = Arc::new(Inner {
        out: Queue::new(config.queue_capacity),
        config,
        state: Mutex::new(State::default()),
        connected: tx,
        is_connected: AtomicBool::new(false),
        closed: AtomicBool::new(false),
        next_id: AtomicU32::new(1),
        session_id: AtomicU64::new(session_id),
        dropped_disconnected: AtomicU64::new(0),
        runtime: Mutex::new(None),
        writer: Mutex::new(None),
        #[cfg(feature = "zenoh")]
        zenoh: None,
    });
    // The runtime holds the inner state, not the owner, so dropping the last Session ends it.
    let runtime = tokio::spawn(run(inner.clone(), reader, writer));
    *lock(&inner.runtime) = Some(runtime);
    let mut rx = inner.connected.subscribe();
    // The runtime marks the connection usable after re-declaring (here: nothing yet).
    let _ = tokio::time::timeout(Duration::from_secs(5), rx.wait_for(|c| *c)).await;
    Ok(Session {
        _owner: Arc::new(Owner(inner.clone())),
        inner,
    })
}

async fn connect(
    config: &Config,
) -> Result<(FrameReader<OwnedReadHalf>, OwnedWriteHalf, u64), BusError> {
    use tokio::io::AsyncWriteExt;
    let addr = config.address().to_string();
    let stream = match tokio::time::timeout(config.connect_timeout, TcpStream::connect(&addr)).await
    {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => {
            return Err(BusError::Connect {
                addr,
                detail: e.to_string(),
            })
        }
        Err(_) => {
            return Err(BusError::Connect {
                addr,
                detail: format!("no answer within {:?}", config.connect_timeout),
            })
        }
    };
    let _ = stream.set_nodelay(true);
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
        } if version == PROTOCOL_VERSION => Ok((reader, wr, session_id)),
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

/// The connection loop: serve a connection, and when it ends, reconnect and re-declare.
async fn run(inner: Arc<Inner>, reader: FrameReader<OwnedReadHalf>, writer: OwnedWriteHalf) {
    let mut conn = Some((reader, writer));
    let mut backoff = Duration::from_millis(20);
    loop {
        let (reader, writer) = match conn.take() {
            Some(c) => c,
            None => match connect(&inner.config).await {
                Ok((r, w, id)) => {
                    inner.session_id.store(id, Ordering::Relaxed);
                    info!("reconnected to the bus router at {}", inner.config.connect);
                    backoff = Duration::from_millis(20);
                    (r, w)
                }
                Err(e) => {
                    debug!("reconnect failed: {e}");
                    tokio::time::sleep(backoff).await;
                    backoff = (backoff * 2).min(Duration::from_secs(1));
                    continue;
                }
            },
        };
        {
            // Re-declare everything before any new put can be queued behind the declarations.
            let mut st = lock(&inner.state);
            inner.out.clear();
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
                if let Some(o) = inner.frame(d) {
                    inner.out.push_force(o);
                }
            }
            st.routes.clear();
            inner.is_connected.store(true, Ordering::Release);
        }
        // send_replace: `send` drops the value while nobody is subscribed yet (open() subscribes
        // after spawning this task), which left open() waiting out its 5 s timeout.
        inner.connected.send_replace(true);
        let w_inner = inner.clone();
        let write_timeout = inner.config.write_timeout;
        let writer_task = tokio::spawn(async move {
            if let Err(e) = write_loop(writer, &w_inner.out, write_timeout).await {
                debug!("writer ended: {e}");
            }
        });
        *lock(&inner.writer) = Some(writer_task);
        let reason = read_loop(&inner, reader).await;
        inner.is_connected.store(false, Ordering::Release);
        inner.connected.send_replace(false);
        if let Some(w) = lock(&inner.writer).take() {
            w.abort();
        }
        inner.out.clear();
        {
            let mut st = lock(&inner.state);
            for q in st.gets.values() {
                q.close();
            }
            st.gets.clear();
        }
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

/// Reads and dispatches until the connection ends; returns why it ended.
async fn read_loop(inner: &Arc<Inner>, mut reader: FrameReader<OwnedReadHalf>) -> String {
    loop {
        let frame = match reader.read_frame().await {
            Ok(Some(f)) => f,
            Ok(None) => return "the router closed the connection".to_string(),
            Err(ConnectionError::Io(e)) => return format!("i/o error: {e}"),
            Err(e) => return e.to_string(),
        };
        let msg = match Message::parse(&frame.body()) {
            Ok(m) => m,
            Err(e) => return format!("bad frame from the router: {e}"),
        };
        if let Err(reason) = dispatch(inner, msg).await {
            return reason;
        }
    }
}

async fn dispatch(inner: &Arc<Inner>, msg: Message) -> Result<(), String> {
    match msg {
        Message::Data(d) => {
            let (key, queues) = {
                let mut st = lock(&inner.state);
                if let Some((k, q)) = st.routes.get(&d.key) {
                    (k.clone(), q.clone())
                } else {
                    let key = match KeyExpr::new(&d.key) {
                        Ok(k) => k,
                        Err(e) => {
                            warn!("sample from the router ignored: {e}");
                            return Ok(());
                        }
                    };
                    let queues: Vec<_> = st
                        .subs
                        .values()
                        .filter(|e| e.key.intersects(&key))
                        .map(|e| e.queue.clone())
                        .collect();
                    if st.routes.len() > 4096 {
                        st.routes.clear();
                    }
                    st.routes
                        .insert(d.key.clone(), (key.clone(), queues.clone()));
                    (key, queues)
                }
            };
            let sample = Sample {
                key,
                payload: d.payload,
                kind: d.kind,
                timestamp_ns: d.timestamp_ns,
                congestion: d.congestion,
            };
            deliver(inner, &queues, sample).await;
        }
        Message::Liveliness { sub, alive, key } => {
            let Ok(key) = KeyExpr::new(&key) else {
                warn!("liveliness event with a bad key `{key}` ignored");
                return Ok(());
            };
            let sample = Sample {
                key,
                payload: Bytes::new(),
                kind: if alive {
                    SampleKind::Put
                } else {
                    SampleKind::Delete
                },
                timestamp_ns: now_ns(),
                congestion: CongestionControl::Block,
            };
            let st = lock(&inner.state);
            for (id, e) in &st.live_subs {
                if (sub == 0 || sub == *id) && e.key.intersects(&sample.key) {
                    e.queue.push_force(sample.clone());
                }
            }
        }
        Message::Query {
            rqid,
            queryable,
            key,
            parameters,
            payload,
        } => {
            let queue = lock(&inner.state)
                .queryables
                .get(&queryable)
                .map(|e| e.queue.clone());
            let Ok(key) = KeyExpr::new(&key) else {
                warn!("query with a bad key `{key}` ignored");
                inner.send_control(&Message::Final { qid: rqid });
                return Ok(());
            };
            let query = Query {
                inner: inner.clone(),
                rqid,
                key,
                parameters,
                payload,
                #[cfg(feature = "zenoh")]
                zquery: None,
            };
            match queue {
                Some(q) => {
                    if q.push_block(query, Some(inner.config.block_timeout))
                        .await
                        .is_err()
                    {
                        // Dropping the query sends its final.
                        warn!("queryable {queryable} did not take a query in time");
                    }
                }
                None => drop(query),
            }
        }
        Message::Reply {
            qid,
            ok,
            key,
            payload,
        } => {
            let queue = lock(&inner.state).gets.get(&(qid as u32)).cloned();
            if let Some(q) = queue {
                let result = if ok {
                    match KeyExpr::new(&key) {
                        Ok(key) => Ok(Sample {
                            key,
                            payload,
                            kind: SampleKind::Put,
                            timestamp_ns: 0,
                            congestion: CongestionControl::Block,
                        }),
                        Err(e) => {
                            warn!("reply with a bad key ignored: {e}");
                            return Ok(());
                        }
                    }
                } else {
                    Err(ReplyError { payload })
                };
                q.push_force(Reply { result });
            }
        }
        Message::Final { qid } => {
            if let Some(q) = lock(&inner.state).gets.remove(&(qid as u32)) {
                q.close();
            }
        }
        other => {
            return Err(format!(
                "protocol error: the router sent a {} frame",
                other.name()
            ))
        }
    }
    Ok(())
}

async fn deliver(inner: &Inner, queues: &[Arc<Queue<Sample>>], sample: Sample) {
    for q in queues {
        match sample.congestion {
            CongestionControl::Drop => {
                q.push_drop(sample.clone());
            }
            CongestionControl::Block => {
                if let Err(PushError::Timeout) = q
                    .push_block(sample.clone(), Some(inner.config.block_timeout))
                    .await
                {
                    warn!(
                        "a subscriber did not read for {:?}: dropped a blocking sample on `{}`",
                        inner.config.block_timeout, sample.key
                    );
                }
            }
        }
    }
}

impl Session {
    /// Publishes `payload` on `key` (Zenoh: `session.put(key, payload).await`).
    pub fn put(&self, key: impl IntoKeyExpr, payload: impl Into<Bytes>) -> PutBuilder<'_> {
        PutBuilder {
            session: self,
            key: key.into_key_expr(),
            payload: payload.into(),
            kind: SampleKind::Put,
            congestion: CongestionControl::Drop,
            express: false,
        }
    }

    /// Publishes the deletion of `key`.
    pub fn delete(&self, key: impl IntoKeyExpr) -> PutBuilder<'_> {
        PutBuilder {
            session: self,
            key: key.into_key_expr(),
            payload: Bytes::new(),
            kind: SampleKind::Delete,
            congestion: CongestionControl::Drop,
            express: false,
        }
    }

    /// A publisher on one key: validates the key once, for repeated puts.
    pub fn declare_publisher(&self, key: impl IntoKeyExpr) -> PublisherBuilder<'_> {
        PublisherBuilder {
            session: self,
            key: key.into_key_expr(),
            congestion: CongestionControl::Drop,
            express: false,
        }
    }

    pub fn declare_subscriber(&self, key: impl IntoKeyExpr) -> SubscriberBuilder<'_> {
        SubscriberBuilder {
            session: self,
            key: key.into_key_expr(),
            capacity: self.inner.config.subscriber_capacity,
            liveliness: false,
            history: false,
        }
    }

    pub fn declare_queryable(&self, key: impl IntoKeyExpr) -> QueryableBuilder<'_> {
        QueryableBuilder {
            session: self,
            key: key.into_key_expr(),
        }
    }

    /// Queries the queryables matching `selector` (`keyexpr` or `keyexpr?parameters`).
    pub fn get(&self, selector: &str) -> GetBuilder<'_> {
        let (key, parameters) = match selector.split_once('?') {
            Some((k, p)) => (k, p.to_string()),
            None => (selector, String::new()),
        };
        GetBuilder {
            session: self,
            key: key.into_key_expr(),
            parameters,
            payload: None,
            timeout: Duration::from_secs(10),
            liveliness: false,
        }
    }

    pub fn liveliness(&self) -> Liveliness<'_> {
        Liveliness { session: self }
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
        self.inner.is_connected.load(Ordering::Acquire)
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
        self.inner.out.dropped()
    }

    /// Sends what is queued (waiting at most two seconds), then closes the session.
    pub async fn close(self) {
        #[cfg(feature = "zenoh")]
        if let Some(z) = self.inner.zenoh() {
            self.inner.closed.store(true, Ordering::Release);
            if let Err(e) = z.close().await {
                debug!("closing the Zenoh session: {e}");
            }
            self.inner.shutdown();
            return;
        }
        self.inner.closed.store(true, Ordering::Release);
        self.inner.out.close();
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

    fn next_id(&self) -> u32 {
        self.inner.next_id.fetch_add(1, Ordering::Relaxed)
    }

    async fn send_data(
        &self,
        key: &KeyExpr,
        payload: &[u8],
        kind: SampleKind,
        congestion: CongestionControl,
        express: bool,
    ) -> Result<(), BusError> {
        let inner = &self.inner;
        if inner.closed.load(Ordering::Acquire) {
            return Err(BusError::Closed);
        }
        #[cfg(feature = "zenoh")]
        if let Some(z) = inner.zenoh() {
            return zenoh_backend::put(z, key, payload, kind, congestion, express).await;
        }
        let frame = DataRef {
            kind,
            congestion,
            express,
            timestamp_ns: now_ns(),
            key: key.as_str(),
            payload,
        }
        .to_frame(inner.config.max_frame)?;
        if !inner.is_connected.load(Ordering::Acquire) {
            inner.dropped_disconnected.fetch_add(1, Ordering::Relaxed);
            return Ok(());
        }
        let item = Outgoing { frame, express };
        match congestion {
            CongestionControl::Drop => {
                inner.out.push_drop(item);
            }
            CongestionControl::Block => {
                if inner.out.push_block(item, None).await.is_err() {
                    return Err(BusError::Closed);
                }
            }
        }
        Ok(())
    }
}

/// A put or delete being built.
pub struct PutBuilder<'a> {
    session: &'a Session,
    key: Result<KeyExpr, KeyExprError>,
    payload: Bytes,
    kind: SampleKind,
    congestion: CongestionControl,
    express: bool,
}

impl PutBuilder<'_> {
    pub fn congestion_control(mut self, c: CongestionControl) -> Self {
        self.congestion = c;
        self
    }
    /// Send without waiting to batch with other messages.
    pub fn express(mut self, express: bool) -> Self {
        self.express = express;
        self
    }
}

impl<'a> IntoFuture for PutBuilder<'a> {
    type Output = Result<(), BusError>;
    type IntoFuture = BoxFuture<'a, Self::Output>;
    fn into_future(self) -> Self::IntoFuture {
        Box::pin(async move {
            let key = self.key?;
            self.session
                .send_data(
                    &key,
                    &self.payload,
                    self.kind,
                    self.congestion,
                    self.express,
                )
                .await
        })
    }
}

pub struct PublisherBuilder<'a> {
    session: &'a Session,
    key: Result<KeyExpr, KeyExprError>,
    congestion: CongestionControl,
    express: bool,
}

impl PublisherBuilder<'_> {
    pub fn congestion_control(mut self, c: CongestionControl) -> Self {
        self.congestion = c;
        self
    }
    pub fn express(mut self, express: bool) -> Self {
        self.express = express;
        self
    }
}

impl<'a> IntoFuture for PublisherBuilder<'a> {
    type Output = Result<Publisher, BusError>;
    type IntoFuture = BoxFuture<'a, Self::Output>;
    fn into_future(self) -> Self::IntoFuture {
        Box::pin(async move {
            let key = self.key?;
            #[cfg(feature = "zenoh")]
            let zpub = match self.session.inner.zenoh() {
                Some(z) => Some(
                    zenoh_backend::declare_publisher(z, &key, self.congestion, self.express)
                        .await?,
                ),
                None => None,
            };
            Ok(Publisher {
                session: self.session.clone(),
                key,
                congestion: self.congestion,
                express: self.express,
                #[cfg(feature = "zenoh")]
                zpub,
            })
        })
    }
}

/// Repeated puts on one key, with one congestion policy.
pub struct Publisher {
    session: Session,
    key: KeyExpr,
    congestion: CongestionControl,
    express: bool,
    /// The Zenoh publisher (key declared once), when this is the Zenoh backend.
    #[cfg(feature = "zenoh")]
    zpub: Option<zenoh::pubsub::Publisher<'static>>,
}

impl Publisher {
    pub fn key_expr(&self) -> &KeyExpr {
        &self.key
    }
    pub async fn put(&self, payload: impl AsRef<[u8]>) -> Result<(), BusError> {
        #[cfg(feature = "zenoh")]
        if let (Some(p), Some(z)) = (&self.zpub, self.session.inner.zenoh()) {
            return zenoh_backend::publish(z, p, payload.as_ref(), SampleKind::Put).await;
        }
        self.session
            .send_data(
                &self.key,
                payload.as_ref(),
                SampleKind::Put,
                self.congestion,
                self.express,
            )
            .await
    }
    pub async fn delete(&self) -> Result<(), BusError> {
        #[cfg(feature = "zenoh")]
        if let (Some(p), Some(z)) = (&self.zpub, self.session.inner.zenoh()) {
            return zenoh_backend::publish(z, p, &[], SampleKind::Delete).await;
        }
        self.session
            .send_data(
                &self.key,
                &[],
                SampleKind::Delete,
                self.congestion,
                self.express,
            )
            .await
    }
}

pub struct SubscriberBuilder<'a> {
    session: &'a Session,
    key: Result<KeyExpr, KeyExprError>,
    capacity: usize,
    liveliness: bool,
    history: bool,
}

impl SubscriberBuilder<'_> {
    /// Samples queued before the publisher's congestion policy applies.
    pub fn capacity(mut self, capacity: usize) -> Self {
        self.capacity = capacity;
        self
    }
    /// For a liveliness subscriber: start with the tokens alive now.
    pub fn history(mut self, history: bool) -> Self {
        self.history = history;
        self
    }
}

impl<'a> IntoFuture for SubscriberBuilder<'a> {
    type Output = Result<Subscriber, BusError>;
    type IntoFuture = BoxFuture<'a, Self::Output>;
    fn into_future(self) -> Self::IntoFuture {
        Box::pin(async move {
            let key = self.key?;
            let inner = &self.session.inner;
            if inner.closed.load(Ordering::Acquire) {
                return Err(BusError::Closed);
            }
            let id = self.session.next_id();
            let kind = if self.liveliness {
                DeclKind::LivelinessSubscriber
            } else {
                DeclKind::Subscriber
            };
            let queue = Arc::new(Queue::new(self.capacity));
            #[cfg(feature = "zenoh")]
            if let Some(z) = inner.zenoh() {
                let decl = if self.liveliness {
                    zenoh_backend::declare_liveliness_subscriber(z, &key, self.history, &queue)
                        .await?
                } else {
                    zenoh_backend::declare_subscriber(z, &key, &queue, inner.config.block_timeout)
                        .await?
                };
                lock(&inner.state).zdecls.insert(id, decl);
                return Ok(Subscriber {
                    inner: inner.clone(),
                    id,
                    kind,
                    key,
                    queue,
                });
            }
            let entry = Entry {
                kind,
                key: key.clone(),
                history: self.history,
                queue: queue.clone(),
            };
            let mut st = lock(&inner.state);
            if self.liveliness {
                st.live_subs.insert(id, entry);
            } else {
                st.subs.insert(id, entry);
                st.routes.clear();
            }
            inner.send_control(&Inner::declare_msg(id, kind, &key, self.history));
            drop(st);
            Ok(Subscriber {
                inner: inner.clone(),
                id,
                kind,
                key,
                queue,
            })
        })
    }
}

/// Receives the samples of the keys it matches; undeclared when dropped.
pub struct Subscriber {
    inner: Arc<Inner>,
    id: u32,
    kind: DeclKind,
    key: KeyExpr,
    queue: Arc<Queue<Sample>>,
}

impl Subscriber {
    pub fn key_expr(&self) -> &KeyExpr {
        &self.key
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

impl Drop for Subscriber {
    fn drop(&mut self) {
        self.inner.undeclare(self.kind, self.id);
    }
}

pub struct QueryableBuilder<'a> {
    session: &'a Session,
    key: Result<KeyExpr, KeyExprError>,
}

impl<'a> IntoFuture for QueryableBuilder<'a> {
    type Output = Result<Queryable, BusError>;
    type IntoFuture = BoxFuture<'a, Self::Output>;
    fn into_future(self) -> Self::IntoFuture {
        Box::pin(async move {
            let key = self.key?;
            let inner = &self.session.inner;
            if inner.closed.load(Ordering::Acquire) {
                return Err(BusError::Closed);
            }
            let id = self.session.next_id();
            let queue = Arc::new(Queue::new(inner.config.subscriber_capacity));
            #[cfg(feature = "zenoh")]
            if let Some(z) = inner.zenoh() {
                let decl = zenoh_backend::declare_queryable(z, &key, &queue, inner).await?;
                lock(&inner.state).zdecls.insert(id, decl);
                return Ok(Queryable {
                    inner: inner.clone(),
                    id,
                    key,
                    queue,
                });
            }
            let mut st = lock(&inner.state);
            st.queryables.insert(
                id,
                Entry {
                    kind: DeclKind::Queryable,
                    key: key.clone(),
                    history: false,
                    queue: queue.clone(),
                },
            );
            inner.send_control(&Inner::declare_msg(id, DeclKind::Queryable, &key, false));
            drop(st);
            Ok(Queryable {
                inner: inner.clone(),
                id,
                key,
                queue,
            })
        })
    }
}

/// Receives the queries matching its key expression; undeclared when dropped.
pub struct Queryable {
    inner: Arc<Inner>,
    id: u32,
    key: KeyExpr,
    queue: Arc<Queue<Query>>,
}

impl Queryable {
    pub fn key_expr(&self) -> &KeyExpr {
        &self.key
    }
    pub async fn recv_async(&self) -> Result<Query, RecvError> {
        self.queue.pop().await.ok_or(RecvError)
    }
    pub fn try_recv(&self) -> Option<Query> {
        self.queue.try_pop()
    }
}

impl Drop for Queryable {
    fn drop(&mut self) {
        self.inner.undeclare(DeclKind::Queryable, self.id);
    }
}

/// A query to answer. Reply any number of times; dropping it tells the querier this
/// queryable is done.
pub struct Query {
    inner: Arc<Inner>,
    rqid: u64,
    key: KeyExpr,
    parameters: String,
    payload: Option<Bytes>,
    /// The Zenoh query, when this is the Zenoh backend (dropping it sends the final).
    #[cfg(feature = "zenoh")]
    zquery: Option<zenoh::query::Query>,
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
        let frame = msg.to_frame(self.inner.config.max_frame)?;
        if !self.inner.is_connected.load(Ordering::Acquire) {
            return Ok(());
        }
        self.inner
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
        self.inner.send_control(&Message::Final { qid: self.rqid });
    }
}

pub struct GetBuilder<'a> {
    session: &'a Session,
    key: Result<KeyExpr, KeyExprError>,
    parameters: String,
    payload: Option<Bytes>,
    timeout: Duration,
    liveliness: bool,
}

impl GetBuilder<'_> {
    pub fn payload(mut self, payload: impl Into<Bytes>) -> Self {
        self.payload = Some(payload.into());
        self
    }
    /// How long to wait for replies (default 10 s).
    pub fn timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout;
        self
    }
}

impl<'a> IntoFuture for GetBuilder<'a> {
    type Output = Result<Replies, BusError>;
    type IntoFuture = BoxFuture<'a, Self::Output>;
    fn into_future(self) -> Self::IntoFuture {
        Box::pin(async move {
            let key = self.key?;
            let inner = &self.session.inner;
            if inner.closed.load(Ordering::Acquire) {
                return Err(BusError::Closed);
            }
            let qid = self.session.next_id();
            let queue = Arc::new(Queue::new(usize::MAX));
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
                return Ok(Replies {
                    inner: inner.clone(),
                    qid,
                    queue,
                    deadline: tokio::time::Instant::now() + self.timeout,
                });
            }
            let msg = Message::Get {
                qid,
                liveliness: self.liveliness,
                timeout_ms: self.timeout.as_millis().clamp(1, u32::MAX as u128) as u32,
                key: key.to_string(),
                parameters: self.parameters,
                payload: self.payload,
            };
            let frame = msg.to_frame(inner.config.max_frame)?;
            {
                let mut st = lock(&inner.state);
                if inner.is_connected.load(Ordering::Acquire) {
                    st.gets.insert(qid, queue.clone());
                    inner.out.push_force(Outgoing {
                        frame,
                        express: true,
                    });
                } else {
                    queue.close();
                }
            }
            Ok(Replies {
                inner: inner.clone(),
                qid,
                queue,
                deadline: tokio::time::Instant::now() + self.timeout,
            })
        })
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

/// Liveliness: tokens that live as long as their session's connection.
pub struct Liveliness<'a> {
    session: &'a Session,
}

impl<'a> Liveliness<'a> {
    pub fn declare_token(&self, key: impl IntoKeyExpr) -> TokenBuilder<'a> {
        TokenBuilder {
            session: self.session,
            key: key.into_key_expr(),
        }
    }
    /// Samples of kind `Put` when a matching token appears, `Delete` when it vanishes.
    pub fn declare_subscriber(&self, key: impl IntoKeyExpr) -> SubscriberBuilder<'a> {
        SubscriberBuilder {
            session: self.session,
            key: key.into_key_expr(),
            capacity: self.session.inner.config.subscriber_capacity,
            liveliness: true,
            history: false,
        }
    }
    /// One reply per matching token alive now.
    pub fn get(&self, key: impl IntoKeyExpr) -> GetBuilder<'a> {
        GetBuilder {
            session: self.session,
            key: key.into_key_expr(),
            parameters: String::new(),
            payload: None,
            timeout: Duration::from_secs(10),
            liveliness: true,
        }
    }
}

pub struct TokenBuilder<'a> {
    session: &'a Session,
    key: Result<KeyExpr, KeyExprError>,
}

impl<'a> IntoFuture for TokenBuilder<'a> {
    type Output = Result<LivelinessToken, BusError>;
    type IntoFuture = BoxFuture<'a, Self::Output>;
    fn into_future(self) -> Self::IntoFuture {
        Box::pin(async move {
            let key = self.key?;
            let inner = &self.session.inner;
            if inner.closed.load(Ordering::Acquire) {
                return Err(BusError::Closed);
            }
            let id = self.session.next_id();
            #[cfg(feature = "zenoh")]
            if let Some(z) = inner.zenoh() {
                let decl = zenoh_backend::declare_token(z, &key).await?;
                lock(&inner.state).zdecls.insert(id, decl);
                return Ok(LivelinessToken {
                    inner: inner.clone(),
                    id,
                    key,
                });
            }
            let mut st = lock(&inner.state);
            st.tokens.insert(id, key.clone());
            inner.send_control(&Inner::declare_msg(id, DeclKind::Token, &key, false));
            drop(st);
            Ok(LivelinessToken {
                inner: inner.clone(),
                id,
                key,
            })
        })
    }
}

/// Present on the bus while it lives (and while its session is connected).
pub struct LivelinessToken {
    inner: Arc<Inner>,
    id: u32,
    key: KeyExpr,
}

impl LivelinessToken {
    pub fn key_expr(&self) -> &KeyExpr {
        &self.key
    }
}

impl Drop for LivelinessToken {
    fn drop(&mut self) {
        self.inner.undeclare(DeclKind::Token, self.id);
    }
}
