//! The Zenoh backend (cargo feature `zenoh`): the session API of [`super`] on the `zenoh` crate.
//!
//! A session opened on a `zenoh:...` endpoint keeps the same [`Session`](super::Session),
//! [`Subscriber`](super::Subscriber), [`Queryable`](super::Queryable),
//! [`Replies`](super::Replies) and [`LivelinessToken`](super::LivelinessToken) types; underneath, each declaration is a
//! Zenoh declaration whose callback feeds the same bounded queues as the TCP backend's (so
//! `capacity`, `dropped`, `recv_async` and `try_recv` behave alike). Dropping ours drops Zenoh's,
//! which undeclares it. A get asks every matching queryable (`QueryTarget::All`) without
//! consolidation, so replies stream in as they come, as with our router; its reply stream ends
//! when Zenoh drops the get's callback (every queryable finished, or the timeout).
//!
//! The publisher's wall clock travels as the sample's Zenoh timestamp. Zenoh needs a
//! multi-thread tokio runtime (it blocks in place when a session closes); opening on a
//! current-thread runtime is refused with an error saying so.

use std::sync::atomic::Ordering;
use std::sync::{Arc, Weak};
use std::time::Duration;

use bytes::Bytes;
use tracing::{debug, warn};
use zenoh::qos::CongestionControl as ZCongestion;
use zenoh::query::{ConsolidationMode, QueryTarget};
use zenoh::sample::SampleKind as ZKind;

use super::config::Config;
use super::error::BusError;
use super::query::Query;
use super::sample::{Reply, ReplyError, Sample};
use super::state::{lock, now_ns, Inner};
use crate::endpoint::{ZenohEndpoints, ZenohMode};
use crate::frame::{CongestionControl, SampleKind};
use crate::keyexpr::KeyExpr;
use crate::queue::{PushError, Queue};

/// A Zenoh declaration held for as long as ours lives.
pub(super) type Decl = Box<dyn Send>;

fn zerr(e: impl std::fmt::Display) -> BusError {
    BusError::Zenoh(e.to_string())
}

fn to_zenoh_cc(c: CongestionControl) -> ZCongestion {
    match c {
        CongestionControl::Drop => ZCongestion::Drop,
        CongestionControl::Block => ZCongestion::Block,
    }
}

fn from_zenoh_cc(c: ZCongestion) -> CongestionControl {
    match c {
        ZCongestion::Block => CongestionControl::Block,
        _ => CongestionControl::Drop,
    }
}

/// Builds the Zenoh configuration: the mode and endpoints, no multicast scouting (endpoints
/// are explicit), the admin space readable (`umr bus list` and `pub --wait-subscribers` use
/// a router's), and the session's name as metadata.
pub(crate) fn zenoh_config(
    ep: &ZenohEndpoints,
    name: &str,
    connect_timeout: Duration,
) -> Result<zenoh::Config, BusError> {
    let mut c = zenoh::Config::default();
    let json = |v: serde_json::Value| v.to_string();
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|e| zerr(format!("config {key} = {value}: {e}")))
    };
    set(&mut c, "mode", json(ep.mode.as_str().into()))?;
    set(&mut c, "connect/endpoints", json(ep.connect.clone().into()))?;
    if !ep.listen.is_empty() || ep.mode == ZenohMode::Client {
        set(&mut c, "listen/endpoints", json(ep.listen.clone().into()))?;
    }
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    if ep.mode == ZenohMode::Client {
        // Keep trying the router for as long as a TCP session would wait for its first
        // connection, then fail the open.
        let ms = connect_timeout.as_millis().min(i64::MAX as u128) as i64;
        set(&mut c, "connect/timeout_ms", ms.to_string())?;
    }
    set(&mut c, "adminspace/enabled", "true".into())?;
    set(&mut c, "adminspace/permissions/read", "true".into())?;
    set(
        &mut c,
        "metadata",
        json(serde_json::json!({ "name": name })),
    )?;
    Ok(c)
}

fn check_runtime() -> Result<(), BusError> {
    if let Ok(h) = tokio::runtime::Handle::try_current() {
        if h.runtime_flavor() == tokio::runtime::RuntimeFlavor::CurrentThread {
            return Err(BusError::Zenoh(
                "the Zenoh backend needs a multi-thread tokio runtime (`#[tokio::main]`, or \
                 `#[tokio::test(flavor = \"multi_thread\")]` in tests)"
                    .into(),
            ));
        }
    }
    Ok(())
}

pub(super) async fn open(config: Config, ep: ZenohEndpoints) -> Result<Arc<Inner>, BusError> {
    check_runtime()?;
    let zconfig = zenoh_config(&ep, &config.name, config.connect_timeout)?;
    let z = zenoh::open(zconfig).await.map_err(|e| BusError::Connect {
        addr: config.connect.clone(),
        detail: e.to_string(),
    })?;
    let zid = z.zid().to_le_bytes();
    let session_id = u64::from_le_bytes(zid[..8].try_into().expect("16-byte zid"));
    // Nothing is queued for sending on Zenoh: a one-frame outgoing queue.
    let inner = Arc::new(Inner {
        zenoh: Some(z),
        ..Inner::new(config, 1, session_id)
    });
    update_connected(&inner, ep.mode).await;
    let monitor = tokio::spawn(monitor(Arc::downgrade(&inner), ep.mode));
    *lock(&inner.runtime) = Some(monitor);
    Ok(inner)
}

/// Connected = a router (or, for a peer, another peer) is reachable; a router always is.
async fn update_connected(inner: &Inner, mode: ZenohMode) {
    let Some(z) = inner.zenoh() else { return };
    let connected = match mode {
        ZenohMode::Router => true,
        ZenohMode::Client => z.info().routers_zid().await.next().is_some(),
        ZenohMode::Peer => {
            z.info().routers_zid().await.next().is_some()
                || z.info().peers_zid().await.next().is_some()
        }
    };
    if inner.link.is_connected.swap(connected, Ordering::AcqRel) != connected {
        inner.connected.send_replace(connected);
        if connected {
            debug!("zenoh session connected");
        } else {
            warn!("zenoh session lost its router; zenoh reconnects by itself");
        }
    }
}

async fn monitor(inner: Weak<Inner>, mode: ZenohMode) {
    loop {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let Some(inner) = inner.upgrade() else { return };
        if inner.closed.load(Ordering::Acquire) {
            return;
        }
        update_connected(&inner, mode).await;
    }
}

/// Closes the Zenoh session without waiting (from a `Drop`).
pub(super) fn close_in_background(z: Option<&zenoh::Session>) {
    let Some(z) = z.cloned() else { return };
    if let Ok(h) = tokio::runtime::Handle::try_current() {
        h.spawn(async move {
            if let Err(e) = z.close().await {
                debug!("closing the Zenoh session: {e}");
            }
        });
    }
}

fn timestamp_ns(s: &zenoh::sample::Sample) -> u64 {
    s.timestamp().map_or(0, |t| t.get_time().as_nanos())
}

fn to_sample(s: &zenoh::sample::Sample) -> Option<Sample> {
    let key = match KeyExpr::new(s.key_expr().as_str()) {
        Ok(k) => k,
        Err(e) => {
            warn!("zenoh sample ignored: {e}");
            return None;
        }
    };
    Some(Sample {
        key,
        payload: Bytes::from(s.payload().to_bytes().into_owned()),
        kind: match s.kind() {
            ZKind::Put => SampleKind::Put,
            ZKind::Delete => SampleKind::Delete,
        },
        timestamp_ns: timestamp_ns(s),
        congestion: from_zenoh_cc(s.congestion_control()),
    })
}

pub(super) async fn put(
    z: &zenoh::Session,
    key: &KeyExpr,
    payload: &[u8],
    kind: SampleKind,
    congestion: CongestionControl,
    express: bool,
) -> Result<(), BusError> {
    let cc = to_zenoh_cc(congestion);
    let ts = z.new_timestamp();
    match kind {
        SampleKind::Put => {
            z.put(key.as_str(), payload.to_vec())
                .congestion_control(cc)
                .express(express)
                .timestamp(ts)
                .await
        }
        SampleKind::Delete => {
            z.delete(key.as_str())
                .congestion_control(cc)
                .express(express)
                .timestamp(ts)
                .await
        }
    }
    .map_err(zerr)
}

pub(super) async fn declare_publisher(
    z: &zenoh::Session,
    key: &KeyExpr,
    congestion: CongestionControl,
    express: bool,
) -> Result<zenoh::pubsub::Publisher<'static>, BusError> {
    z.declare_publisher(key.to_string())
        .congestion_control(to_zenoh_cc(congestion))
        .express(express)
        .await
        .map_err(zerr)
}

pub(super) async fn publish(
    z: &zenoh::Session,
    p: &zenoh::pubsub::Publisher<'static>,
    payload: &[u8],
    kind: SampleKind,
) -> Result<(), BusError> {
    let ts = z.new_timestamp();
    match kind {
        SampleKind::Put => p.put(payload.to_vec()).timestamp(ts).await,
        SampleKind::Delete => p.delete().timestamp(ts).await,
    }
    .map_err(zerr)
}

/// Samples go to the subscriber's queue with the publisher's policy: `drop` keeps the newest,
/// `block` blocks Zenoh's receiving thread until there is room (as Zenoh's own bounded
/// channels do), for at most `block_timeout`.
pub(super) async fn declare_subscriber(
    z: &zenoh::Session,
    key: &KeyExpr,
    queue: &Arc<Queue<Sample>>,
    block_timeout: Duration,
) -> Result<Decl, BusError> {
    let q = queue.clone();
    let sub = z
        .declare_subscriber(key.to_string())
        .callback(move |s| {
            let Some(sample) = to_sample(&s) else { return };
            match sample.congestion {
                CongestionControl::Drop => {
                    q.push_drop(sample);
                }
                CongestionControl::Block => {
                    let key = sample.key.clone();
                    if let Err(PushError::Timeout) = q.push_block_sync(sample, block_timeout) {
                        warn!(
                            "a subscriber did not read for {block_timeout:?}: dropped a \
                             blocking sample on `{key}`"
                        );
                    }
                }
            }
        })
        .await
        .map_err(zerr)?;
    Ok(Box::new(sub))
}

pub(super) async fn declare_liveliness_subscriber(
    z: &zenoh::Session,
    key: &KeyExpr,
    history: bool,
    queue: &Arc<Queue<Sample>>,
) -> Result<Decl, BusError> {
    let q = queue.clone();
    let sub = z
        .liveliness()
        .declare_subscriber(key.to_string())
        .history(history)
        .callback(move |s| {
            if let Some(mut sample) = to_sample(&s) {
                sample.payload = Bytes::new();
                sample.timestamp_ns = now_ns();
                sample.congestion = CongestionControl::Block;
                q.push_force(sample);
            }
        })
        .await
        .map_err(zerr)?;
    Ok(Box::new(sub))
}

pub(super) async fn declare_token(z: &zenoh::Session, key: &KeyExpr) -> Result<Decl, BusError> {
    let token = z
        .liveliness()
        .declare_token(key.to_string())
        .await
        .map_err(zerr)?;
    Ok(Box::new(token))
}

/// Queries wait for room in the queryable's queue for at most the block timeout; a query not
/// taken is dropped, which tells the querier this queryable is done.
pub(super) async fn declare_queryable(
    z: &zenoh::Session,
    key: &KeyExpr,
    queue: &Arc<Queue<Query>>,
    inner: &Arc<Inner>,
) -> Result<Decl, BusError> {
    let q = queue.clone();
    let weak = Arc::downgrade(inner);
    let block_timeout = inner.config.block_timeout;
    let qbl = z
        .declare_queryable(key.to_string())
        .callback(move |zq| {
            let Some(inner) = weak.upgrade() else { return };
            let Ok(key) = KeyExpr::new(zq.key_expr().as_str()) else {
                warn!("query with a bad key `{}` ignored", zq.key_expr());
                return;
            };
            let query = Query {
                link: inner.link.clone(),
                rqid: 0,
                key,
                parameters: zq.parameters().as_str().to_string(),
                payload: zq.payload().map(|p| Bytes::from(p.to_bytes().into_owned())),
                zquery: Some(zq),
            };
            if q.push_block_sync(query, block_timeout).is_err() {
                warn!("a queryable did not take a query in {block_timeout:?}");
            }
        })
        .await
        .map_err(zerr)?;
    Ok(Box::new(qbl))
}

pub(super) async fn reply(
    q: &zenoh::query::Query,
    ok: bool,
    key: &str,
    payload: Bytes,
) -> Result<(), BusError> {
    if ok {
        q.reply(key, payload).await.map_err(zerr)
    } else {
        q.reply_err(payload).await.map_err(zerr)
    }
}

/// Closes a get's reply queue when Zenoh drops the get's callback: no more replies.
struct EndOnDrop(Arc<Queue<Reply>>);

impl Drop for EndOnDrop {
    fn drop(&mut self) {
        self.0.close();
    }
}

fn to_reply(r: zenoh::query::Reply) -> Option<Reply> {
    let result = match r.into_result() {
        // Zenoh (the session, or a router on the way) ends a get at its timeout with this
        // error; ours just end. (So an application's own error reply "Timeout" is not seen.)
        Err(e) if e.payload().to_bytes().as_ref() == b"Timeout" => return None,
        Ok(s) => {
            let mut sample = to_sample(&s)?;
            sample.congestion = CongestionControl::Block;
            Ok(sample)
        }
        Err(e) => Err(ReplyError {
            payload: Bytes::from(e.payload().to_bytes().into_owned()),
        }),
    };
    Some(Reply { result })
}

pub(super) async fn get(
    z: &zenoh::Session,
    key: &KeyExpr,
    parameters: &str,
    payload: Option<Bytes>,
    timeout: Duration,
    liveliness: bool,
    queue: &Arc<Queue<Reply>>,
) -> Result<(), BusError> {
    let end = EndOnDrop(queue.clone());
    let callback = move |r: zenoh::query::Reply| {
        if let Some(reply) = to_reply(r) {
            end.0.push_force(reply);
        }
    };
    if liveliness {
        z.liveliness()
            .get(key.to_string())
            .timeout(timeout)
            .callback(callback)
            .await
            .map_err(zerr)
    } else {
        let selector = if parameters.is_empty() {
            key.to_string()
        } else {
            format!("{key}?{parameters}")
        };
        let mut get = z
            .get(selector)
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(timeout);
        if let Some(p) = payload {
            get = get.payload(p);
        }
        get.callback(callback).await.map_err(zerr)
    }
}

/// A Zenoh session in router mode: what `zenohd` does, in-process (`umr launch` with
/// `bus.backend = "zenoh"`, and `umr bus router --backend zenoh`). Clients and peers connect to
/// its listen endpoints; its admin space (`@/<zid>/router/**`) is readable.
pub struct ZenohRouter {
    session: zenoh::Session,
    listen: Vec<String>,
}

impl ZenohRouter {
    /// Starts routing on `listen` (`tcp/HOST:PORT` endpoints; port 0 picks a free one), and
    /// connects to the routers in `connect` (other machines' routers), if any.
    pub async fn start(listen: &[String], connect: &[String]) -> Result<ZenohRouter, BusError> {
        check_runtime()?;
        let listen = listen
            .iter()
            .map(|ep| pick_port(ep))
            .collect::<Result<Vec<_>, _>>()?;
        let ep = ZenohEndpoints {
            mode: ZenohMode::Router,
            connect: connect.to_vec(),
            listen: listen.clone(),
        };
        let config = zenoh_config(&ep, "umr-router", Duration::from_secs(5))?;
        let session = zenoh::open(config).await.map_err(|e| BusError::Connect {
            addr: ep.to_string(),
            detail: format!("cannot start the Zenoh router: {e}"),
        })?;
        Ok(ZenohRouter { session, listen })
    }

    /// The endpoints it listens on (with the ports actually bound).
    pub fn listeners(&self) -> &[String] {
        &self.listen
    }

    /// The router's Zenoh id (its admin space is under `@/<zid>/router`).
    pub fn zid(&self) -> String {
        self.session.zid().to_string()
    }

    pub async fn close(self) {
        if let Err(e) = self.session.close().await {
            debug!("closing the Zenoh router: {e}");
        }
    }
}

/// `tcp/HOST:0` becomes `tcp/HOST:PORT` with a port free now (Zenoh does not report the port
/// it picked without its unstable API).
fn pick_port(ep: &str) -> Result<String, BusError> {
    let checked = crate::endpoint::check_zenoh_endpoint(ep).map_err(BusError::Zenoh)?;
    let addr = checked.trim_start_matches("tcp/");
    match addr.rsplit_once(':') {
        Some((host, "0")) => {
            let bound = std::net::TcpListener::bind(addr)
                .and_then(|l| l.local_addr())
                .map_err(|e| BusError::Zenoh(format!("cannot pick a port on {host}: {e}")))?;
            Ok(format!("tcp/{host}:{}", bound.port()))
        }
        _ => Ok(checked),
    }
}
