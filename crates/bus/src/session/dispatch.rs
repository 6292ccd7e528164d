//! What arrives from the router, to the declarations it is for: samples to the matching
//! subscribers, liveliness changes to liveliness subscribers, queries to their queryable, and
//! replies (and the end of them) to their get.

use std::sync::Arc;

use bytes::Bytes;
use tokio::net::tcp::OwnedReadHalf;
use tracing::warn;

use super::query::Query;
use super::sample::{Reply, ReplyError, Sample};
use super::state::{lock, now_ns, Inner};
use crate::connection::{ConnectionError, FrameReader};
use crate::frame::{CongestionControl, Data, Message, SampleKind};
use crate::keyexpr::KeyExpr;
use crate::queue::{PushError, Queue};

/// Reads and dispatches until the connection ends; returns why it ended.
pub(super) async fn read_loop(
    inner: &Arc<Inner>,
    mut reader: FrameReader<OwnedReadHalf>,
) -> String {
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

/// Hands one message to what it is for; an error (why the connection must end) for a message
/// a router never sends a client.
async fn dispatch(inner: &Arc<Inner>, msg: Message) -> Result<(), String> {
    match msg {
        Message::Data(d) => on_data(inner, d).await,
        Message::Liveliness { sub, alive, key } => on_liveliness(inner, sub, alive, &key),
        Message::Query {
            rqid,
            queryable,
            key,
            parameters,
            payload,
        } => on_query(inner, rqid, queryable, key, parameters, payload).await,
        Message::Reply {
            qid,
            ok,
            key,
            payload,
        } => on_reply(inner, qid, ok, &key, payload),
        Message::Final { qid } => on_final(inner, qid),
        other => {
            return Err(format!(
                "protocol error: the router sent a {} frame",
                other.name()
            ))
        }
    }
    Ok(())
}

/// A sample: to every subscriber whose key expression matches.
async fn on_data(inner: &Arc<Inner>, d: Data) {
    let Some((key, queues)) = route(inner, &d.key) else {
        return;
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

/// The key expression of a received key and the subscribers it matches, remembered per key
/// (until the subscribers change) so a stream of samples on one key matches once; `None` for a
/// key that is not a valid key expression.
fn route(inner: &Inner, key: &str) -> Option<(KeyExpr, Vec<Arc<Queue<Sample>>>)> {
    let mut st = lock(&inner.state);
    if let Some((k, q)) = st.routes.get(key) {
        return Some((k.clone(), q.clone()));
    }
    let expr = match KeyExpr::new(key) {
        Ok(k) => k,
        Err(e) => {
            warn!("sample from the router ignored: {e}");
            return None;
        }
    };
    let queues: Vec<_> = st
        .subs
        .values()
        .filter(|e| e.key.intersects(&expr))
        .map(|e| e.queue.clone())
        .collect();
    if st.routes.len() > 4096 {
        st.routes.clear();
    }
    st.routes
        .insert(key.to_string(), (expr.clone(), queues.clone()));
    Some((expr, queues))
}

/// Queues `sample` for each subscriber with its publisher's policy: `drop` keeps the newest,
/// `block` waits for room for at most the block timeout.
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

/// A token appeared (`alive`) or vanished: to the liveliness subscriber `sub` asked for (its
/// history), or to every matching one (`sub` 0).
fn on_liveliness(inner: &Inner, sub: u32, alive: bool, key: &str) {
    let Ok(key) = KeyExpr::new(key) else {
        warn!("liveliness event with a bad key `{key}` ignored");
        return;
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

/// A query: to the queryable it names. One it does not take in time (or that is gone) is
/// dropped, which sends the querier its final.
async fn on_query(
    inner: &Arc<Inner>,
    rqid: u64,
    queryable: u32,
    key: String,
    parameters: String,
    payload: Option<Bytes>,
) {
    let queue = lock(&inner.state)
        .queryables
        .get(&queryable)
        .map(|e| e.queue.clone());
    let Ok(key) = KeyExpr::new(&key) else {
        warn!("query with a bad key `{key}` ignored");
        inner.link.send_control(&Message::Final { qid: rqid });
        return;
    };
    let query = Query {
        link: inner.link.clone(),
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

/// A reply: to the get it answers, if that get still waits.
fn on_reply(inner: &Inner, qid: u64, ok: bool, key: &str, payload: Bytes) {
    let Some(q) = lock(&inner.state).gets.get(&(qid as u32)).cloned() else {
        return;
    };
    let result = if ok {
        match KeyExpr::new(key) {
            Ok(key) => Ok(Sample {
                key,
                payload,
                kind: SampleKind::Put,
                timestamp_ns: 0,
                congestion: CongestionControl::Block,
            }),
            Err(e) => {
                warn!("reply with a bad key ignored: {e}");
                return;
            }
        }
    } else {
        Err(ReplyError { payload })
    };
    q.push_force(Reply { result });
}

/// A get's replies are all in: its stream ends.
fn on_final(inner: &Inner, qid: u64) {
    if let Some(q) = lock(&inner.state).gets.remove(&(qid as u32)) {
        q.close();
    }
}
