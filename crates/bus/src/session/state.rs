//! What a session's handles and tasks share (as mini-redis's `db.rs` is its server's): the
//! tables of its declarations and pending gets, its sending side (`link`), whether it is
//! connected or closed, and its tasks.
//!
//! The tables hold the queues of queries for each queryable, so a query must not hold this
//! state: it holds only the link it replies through, which keeps the modules' uses one way
//! (`state` uses `query`, `query` uses `link`).

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use tokio::sync::watch;
use tokio::task::JoinHandle;

use super::config::Config;
use super::link::Link;
use super::query::Query;
use super::sample::{Reply, Sample};
use crate::frame::{DeclKind, Message};
use crate::keyexpr::KeyExpr;
use crate::queue::Queue;

#[cfg(feature = "zenoh")]
use super::zenoh_backend;

/// A declaration as the session remembers it: enough to route to it and to re-declare it.
pub(super) struct Entry<T> {
    pub(super) kind: DeclKind,
    pub(super) key: KeyExpr,
    pub(super) history: bool,
    pub(super) queue: Arc<Queue<T>>,
}

/// A received key's expression and the queues of the subscribers it matches.
pub(super) type Route = (KeyExpr, Vec<Arc<Queue<Sample>>>);

#[derive(Default)]
pub(super) struct State {
    pub(super) subs: HashMap<u32, Entry<Sample>>,
    pub(super) live_subs: HashMap<u32, Entry<Sample>>,
    pub(super) queryables: HashMap<u32, Entry<Query>>,
    pub(super) tokens: HashMap<u32, KeyExpr>,
    pub(super) gets: HashMap<u32, Arc<Queue<Reply>>>,
    /// Per received key: its key expression and the queues of the subscribers it matches.
    pub(super) routes: HashMap<String, Route>,
    /// The Zenoh backend's declarations, by our id (dropping one undeclares it).
    #[cfg(feature = "zenoh")]
    pub(super) zdecls: HashMap<u32, zenoh_backend::Decl>,
}

impl State {
    /// Ends every pending get: its replies can no longer come.
    pub(super) fn end_gets(&mut self) {
        for q in self.gets.values() {
            q.close();
        }
        self.gets.clear();
    }
}

pub(super) struct Inner {
    pub(super) config: Config,
    /// The sending side, shared with the queries being answered.
    pub(super) link: Arc<Link>,
    pub(super) state: Mutex<State>,
    pub(super) connected: watch::Sender<bool>,
    pub(super) closed: AtomicBool,
    pub(super) next_id: AtomicU32,
    pub(super) session_id: AtomicU64,
    pub(super) dropped_disconnected: AtomicU64,
    pub(super) runtime: Mutex<Option<JoinHandle<()>>>,
    pub(super) writer: Mutex<Option<JoinHandle<()>>>,
    /// The Zenoh session, when this is the Zenoh backend.
    #[cfg(feature = "zenoh")]
    pub(super) zenoh: Option<zenoh::Session>,
}

pub(super) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

pub(super) fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl Inner {
    /// A session's state before its tasks start: nothing declared, not connected yet, an
    /// outgoing queue of `out_capacity` frames.
    pub(super) fn new(config: Config, out_capacity: usize, session_id: u64) -> Inner {
        let (connected, _) = watch::channel(false);
        Inner {
            link: Arc::new(Link::new(out_capacity, config.max_frame)),
            config,
            state: Mutex::new(State::default()),
            connected,
            closed: AtomicBool::new(false),
            next_id: AtomicU32::new(1),
            session_id: AtomicU64::new(session_id),
            dropped_disconnected: AtomicU64::new(0),
            runtime: Mutex::new(None),
            writer: Mutex::new(None),
            #[cfg(feature = "zenoh")]
            zenoh: None,
        }
    }

    pub(super) fn declare_msg(id: u32, kind: DeclKind, key: &KeyExpr, history: bool) -> Message {
        Message::Declare {
            kind,
            id,
            key: key.to_string(),
            history,
        }
    }

    pub(super) fn undeclare(&self, kind: DeclKind, id: u32) {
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
            self.link.send_control(&Message::Undeclare { kind, id });
        }
    }

    /// The Zenoh session, if this is the Zenoh backend.
    #[cfg(feature = "zenoh")]
    pub(super) fn zenoh(&self) -> Option<&zenoh::Session> {
        self.zenoh.as_ref()
    }

    /// Closes everything, without flushing.
    pub(super) fn shutdown(&self) {
        self.closed.store(true, Ordering::Release);
        self.link.is_connected.store(false, Ordering::Release);
        self.link.out.close();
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
        st.end_gets();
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
