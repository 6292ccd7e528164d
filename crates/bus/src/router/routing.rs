//! What each frame from a session does: data forwarded to the sessions subscribing (through
//! a per-reader route cache), declarations entered in the tables, gets sent to the
//! queryables (or answered from the token set and the admin space), replies passed back.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bytes::Bytes;
use tracing::{debug, warn};

use super::admin::admin_replies;
use super::peer::Peer;
use super::tables::{PendingQuery, PubStats, Shared, Tables};
use crate::connection::{Outgoing, RawFrame};
use crate::frame::{CongestionControl, Data, DeclKind, Message};
use crate::keyexpr::KeyExpr;
use crate::queue::PushError;

/// Distinct keys a reader caches, and the router keeps statistics for, before it stops adding:
/// a client inventing keys cannot grow the router without bound.
const MAX_CACHED_KEYS: usize = 4096;
const MAX_STAT_KEYS: usize = 20_000;

/// A reader's state: its peer and its route cache.
pub(super) struct Connection {
    shared: Arc<Shared>,
    pub(super) peer: Arc<Peer>,
    /// Per key published by this session: the sessions subscribing to it, valid while the
    /// tables' generation is `generation`.
    routes: HashMap<String, Vec<Arc<Peer>>>,
    stats: HashMap<String, Arc<PubStats>>,
    generation: u64,
}

impl Connection {
    pub(super) fn new(shared: Arc<Shared>, peer: Arc<Peer>) -> Connection {
        Connection {
            shared,
            peer,
            routes: HashMap::new(),
            stats: HashMap::new(),
            generation: u64::MAX,
        }
    }

    /// Handles one frame; an error is the reason to drop the connection.
    pub(super) async fn handle(&mut self, frame: RawFrame) -> Result<(), String> {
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

    /// A put or delete: counted in its key's statistics, and its frame forwarded as it came
    /// to every session subscribing to the key.
    async fn data(&mut self, frame: RawFrame, d: Data) -> Result<(), String> {
        let generation = self.shared.generation.load(Ordering::Acquire);
        if generation != self.generation {
            self.routes.clear();
            self.generation = generation;
        }
        if !self.routes.contains_key(&d.key) {
            self.learn_route(&d.key)?;
        }
        if let Some(s) = self.stats.get(&d.key) {
            s.messages.fetch_add(1, Ordering::Relaxed);
            s.bytes.fetch_add(d.payload.len() as u64, Ordering::Relaxed);
            s.last_ns.store(self.shared.now_ns(), Ordering::Relaxed);
        }
        for target in &self.routes[&d.key] {
            let item = Outgoing {
                frame: frame.0.clone(),
                express: d.express,
            };
            self.forward(target, item, d.congestion).await;
        }
        Ok(())
    }

    /// Caches the sessions subscribing to `key` (and starts its statistics, within the limits).
    fn learn_route(&mut self, key: &str) -> Result<(), String> {
        let expr = KeyExpr::new(key).map_err(|e| format!("data frame: {e}"))?;
        let targets = {
            let mut t = self.shared.tables();
            if !self.stats.contains_key(key)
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
                    .entry(key.to_string())
                    .or_default()
                    .push(s.clone());
                self.stats.insert(key.to_string(), s);
            }
            t.subscribers_of(&expr)
        };
        if self.routes.len() >= MAX_CACHED_KEYS {
            self.routes.clear();
        }
        self.routes.insert(key.to_string(), targets);
        Ok(())
    }

    /// Queues a sample's frame for one subscribing session with the publisher's policy: a
    /// session whose queue stays full under a blocking publisher is dropped.
    async fn forward(&self, target: &Peer, item: Outgoing, congestion: CongestionControl) {
        let config = &self.shared.config;
        match congestion {
            CongestionControl::Drop => {
                target.out.push_drop(item);
            }
            CongestionControl::Block => {
                match target
                    .out
                    .push_block(item, Some(config.block_timeout))
                    .await
                {
                    Ok(()) | Err(PushError::Closed) => {}
                    Err(PushError::Timeout) => target.kill(format!(
                        "stopped reading: its queue of {} frames stayed full for {:?} \
                         under a blocking publisher",
                        config.queue_capacity, config.block_timeout
                    )),
                }
            }
        }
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

    /// A get: answered from the token set (liveliness), or sent to every matching queryable
    /// (after the router's own answers) and remembered until their finals or the timeout.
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
            self.reply_tokens(&t, qid, &key);
            return Ok(());
        }
        admin_replies(&t, &self.shared, &self.peer, qid, &key, &parameters);
        t.next_rqid += 1;
        let rqid = t.next_rqid;
        let waiting = ask_queryables(&t, rqid, &key, &parameters, &payload);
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

    /// A liveliness get: one reply per matching token alive now, then the final.
    fn reply_tokens(&self, t: &Tables, qid: u32, key: &KeyExpr) {
        for token in t.token_counts.keys().filter(|k| k.intersects(key)) {
            self.peer.send(&Message::Reply {
                qid: qid as u64,
                ok: true,
                key: token.to_string(),
                payload: Bytes::new(),
            });
        }
        self.peer.send(&Message::Final { qid: qid as u64 });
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

/// Sends query `rqid` to every queryable matching `key`; returns the session of each, one
/// entry per queryable, to wait for their finals.
fn ask_queryables(
    t: &Tables,
    rqid: u64,
    key: &KeyExpr,
    parameters: &str,
    payload: &Option<Bytes>,
) -> Vec<u64> {
    let mut waiting = Vec::new();
    for ((peer_id, qbl), qke) in &t.queryables {
        if !qke.intersects(key) {
            continue;
        }
        if let Some(p) = t.peers.get(peer_id) {
            p.send(&Message::Query {
                rqid,
                queryable: *qbl,
                key: key.to_string(),
                parameters: parameters.to_string(),
                payload: payload.clone(),
            });
            waiting.push(*peer_id);
        }
    }
    waiting
}
