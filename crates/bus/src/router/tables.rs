//! What the router knows, shared by every connection's task: who is connected, who declared
//! what, the queries waiting for finals, and the statistics of each publication.

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use tracing::debug;

use super::config::RouterConfig;
use super::peer::Peer;
use crate::frame::Message;
use crate::keyexpr::KeyExpr;

pub(super) struct Shared {
    pub(super) config: RouterConfig,
    pub(super) tables: Mutex<Tables>,
    pub(super) generation: AtomicU64,
    pub(super) next_session: AtomicU64,
    pub(super) started: Instant,
}

impl Shared {
    pub(super) fn new(config: RouterConfig) -> Shared {
        Shared {
            config,
            tables: Mutex::new(Tables::default()),
            generation: AtomicU64::new(0),
            next_session: AtomicU64::new(1),
            started: Instant::now(),
        }
    }
    pub(super) fn tables(&self) -> std::sync::MutexGuard<'_, Tables> {
        self.tables.lock().unwrap_or_else(|p| p.into_inner())
    }
    pub(super) fn now_ns(&self) -> u64 {
        self.started.elapsed().as_nanos() as u64
    }
}

/// Statistics of one publisher on one key, for `@router/keys`.
pub(super) struct PubStats {
    pub(super) publisher: String,
    pub(super) session: u64,
    pub(super) messages: AtomicU64,
    pub(super) bytes: AtomicU64,
    pub(super) last_ns: AtomicU64,
    pub(super) rate_mhz: AtomicU64,
    pub(super) prev_messages: AtomicU64,
    pub(super) alive: AtomicBool,
}

pub(super) struct PendingQuery {
    pub(super) querier: Arc<Peer>,
    pub(super) qid: u32,
    pub(super) key: KeyExpr,
    /// One entry per queryable still to send its final (a session's id, repeated per queryable).
    pub(super) waiting: Vec<u64>,
    pub(super) deadline: Instant,
}

#[derive(Default)]
pub(super) struct Tables {
    pub(super) peers: HashMap<u64, Arc<Peer>>,
    pub(super) subs: HashMap<(u64, u32), KeyExpr>,
    pub(super) queryables: HashMap<(u64, u32), KeyExpr>,
    pub(super) tokens: HashMap<(u64, u32), KeyExpr>,
    pub(super) token_counts: BTreeMap<KeyExpr, usize>,
    pub(super) live_subs: HashMap<(u64, u32), KeyExpr>,
    pub(super) queries: HashMap<u64, PendingQuery>,
    pub(super) next_rqid: u64,
    pub(super) publications: HashMap<String, Vec<Arc<PubStats>>>,
    pub(super) stat_keys: usize,
}

impl Tables {
    /// Sessions with at least one subscriber matching `key`.
    pub(super) fn subscribers_of(&self, key: &KeyExpr) -> Vec<Arc<Peer>> {
        sessions_matching(&self.subs, key)
            .iter()
            .filter_map(|id| self.peers.get(id).cloned())
            .collect()
    }

    pub(super) fn count_subscribers(&self, key: &KeyExpr) -> usize {
        self.subs.values().filter(|ke| ke.intersects(key)).count()
    }

    fn notify_liveliness(&self, key: &KeyExpr, alive: bool) {
        let ids = sessions_matching(&self.live_subs, key);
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

    pub(super) fn add_token(&mut self, slot: (u64, u32), key: KeyExpr) {
        if let Some(old) = self.tokens.insert(slot, key.clone()) {
            self.release_token(&old);
        }
        let n = self.token_counts.entry(key.clone()).or_insert(0);
        *n += 1;
        if *n == 1 {
            self.notify_liveliness(&key, true);
        }
    }

    pub(super) fn release_token(&mut self, key: &KeyExpr) {
        if let Some(n) = self.token_counts.get_mut(key) {
            *n -= 1;
            if *n == 0 {
                self.token_counts.remove(key);
                self.notify_liveliness(key, false);
            }
        }
    }

    /// Removes one queryable's pending final for `rqid`; answers the querier when none is left.
    pub(super) fn finish_one(&mut self, rqid: u64, peer: u64) {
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
    pub(super) fn remove_peer(&mut self, id: u64) {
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

    /// Ends the queries whose timeout has passed: each querier gets its final.
    pub(super) fn expire_queries(&mut self, now: Instant) {
        let expired: Vec<u64> = self
            .queries
            .iter()
            .filter(|(_, q)| q.deadline <= now)
            .map(|(id, _)| *id)
            .collect();
        for rqid in expired {
            if let Some(q) = self.queries.remove(&rqid) {
                debug!("query {} on `{}` timed out", q.qid, q.key);
                q.querier.send(&Message::Final { qid: q.qid as u64 });
            }
        }
    }

    /// Each publication's rate over the last `dt_s` seconds, for `@router/keys`.
    pub(super) fn update_rates(&self, dt_s: f64) {
        for s in self.publications.values().flatten() {
            let n = s.messages.load(Ordering::Relaxed);
            let prev = s.prev_messages.swap(n, Ordering::Relaxed);
            let rate = (n - prev) as f64 / dt_s;
            s.rate_mhz.store((rate * 1000.0) as u64, Ordering::Relaxed);
        }
    }
}

/// The sessions (each once, in id order) with a declaration in `table` matching `key`.
fn sessions_matching(table: &HashMap<(u64, u32), KeyExpr>, key: &KeyExpr) -> Vec<u64> {
    let mut ids: Vec<u64> = table
        .iter()
        .filter(|(_, ke)| ke.intersects(key))
        .map(|((peer, _), _)| *peer)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    ids
}
