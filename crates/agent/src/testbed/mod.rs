//! The one in-memory testbed: cores wired by a deterministic in-memory bus under a virtual
//! clock, with no socket, no thread and no OS process. The in-process scenario runner runs the
//! whole system on it, and tests run a few cores on it.
//!
//! Everything queued is delivered — each core handles its inputs in a fixed order until nothing
//! is left — before time moves on, so a core's answer never lags the world and a run is the
//! same every time. The world (the sim, or a test's stand-in) is an [`Environment`]: it subscribes
//! and answers queries like a core, but synchronously, and its own step is the caller's.
//!
//! - this file: the testbed, its cores' slots, time and timers, what outside parties do;
//! - [`routing`]: publishing, and which slots a key reaches;
//! - [`gets`]: `get`s and their replies, timeouts;
//! - [`liveliness`]: tokens that come and go with cores, and a router that dies and returns.

mod gets;
mod liveliness;
mod routing;

use std::collections::{BTreeMap, HashMap, VecDeque};

use umr_keyexpr::KeyExpr;
use umr_msgs::SimTime;

use crate::{Core, Input, Output, Outputs, QueryId};
use gets::PendingGet;
use routing::Route;

/// The world beside the cores: it hears what it subscribes to and answers its queryables at
/// once. The sim is one; a test may give a stand-in, or [`NoEnvironment`].
pub trait Environment {
    /// Key expressions the world subscribes to.
    fn subscriptions(&self) -> Vec<String>;
    /// Key expressions the world answers `get`s on.
    fn queryables(&self) -> Vec<String>;
    fn on_sample(&mut self, key: &str, payload: &[u8]);
    /// The reply to a `get` on one of its queryables.
    fn on_query(&mut self, key: &str, payload: &[u8]) -> Vec<u8>;
}

/// No world: only cores.
#[derive(Debug, Default)]
pub struct NoEnvironment;

impl Environment for NoEnvironment {
    fn subscriptions(&self) -> Vec<String> {
        Vec::new()
    }
    fn queryables(&self) -> Vec<String> {
        Vec::new()
    }
    fn on_sample(&mut self, _: &str, _: &[u8]) {}
    fn on_query(&mut self, _: &str, _: &[u8]) -> Vec<u8> {
        Vec::new()
    }
}

/// One core's place on the testbed (kept when the core is killed, so that it can come back
/// under the same index).
struct Slot {
    /// The agent and instance, e.g. ("navigation", "cobot1").
    name: (String, String),
    core: Option<Box<dyn Core>>,
    subs: Vec<KeyExpr>,
    queryables: Vec<KeyExpr>,
    live_subs: Vec<KeyExpr>,
    timers: HashMap<u64, SimTime>,
    /// Local query id → global get id.
    queries: HashMap<QueryId, u64>,
    next_query: u64,
}

/// The cores, the world, and the in-memory bus between them.
pub struct Testbed<W> {
    world: W,
    world_subs: Vec<KeyExpr>,
    world_queryables: Vec<KeyExpr>,
    slots: Vec<Slot>,
    queue: VecDeque<(usize, Input)>,
    gets: BTreeMap<u64, PendingGet>,
    next_get: u64,
    now: SimTime,
    /// What outside watches: (key, payload) in order.
    watched: Vec<(String, Vec<u8>)>,
    watch: Vec<KeyExpr>,
    /// Liveliness tokens watched from outside: (token, alive) in order.
    watched_live: Vec<(String, bool)>,
    watch_live: Vec<KeyExpr>,
    /// The router is down until then: nothing is delivered, every `get` ends unanswered.
    router_down_until: Option<SimTime>,
    /// Messages lost while the router was down.
    pub dropped_while_down: u64,
    /// Where a sample on each key published so far goes (matching keys against every
    /// subscription is the costliest part of a run otherwise); cleared when a core is added.
    routes: HashMap<String, Route>,
    /// Agent log lines: (time, agent, text).
    pub log: Vec<(SimTime, String, String)>,
}

/// A key expression of our own: one that does not parse is a bug here, not input.
pub(crate) fn ke(s: &str) -> KeyExpr {
    KeyExpr::new(s).unwrap_or_else(|e| panic!("key expression {s:?} of our own: {e}"))
}

fn any_intersects(list: &[KeyExpr], key: &KeyExpr) -> bool {
    list.iter().any(|k| k.intersects(key))
}

impl<W: Environment> Testbed<W> {
    /// A testbed at `now` beside `world`; `watch` and `watch_live` are the keys and liveliness
    /// tokens that [`Testbed::take_watched`] and [`Testbed::take_liveliness`] return.
    pub fn new(world: W, now: SimTime, watch: &[&str], watch_live: &[&str]) -> Self {
        Testbed {
            world_subs: world.subscriptions().iter().map(|s| ke(s)).collect(),
            world_queryables: world.queryables().iter().map(|s| ke(s)).collect(),
            world,
            slots: Vec::new(),
            queue: VecDeque::new(),
            gets: BTreeMap::new(),
            next_get: 1,
            now,
            watched: Vec::new(),
            watch: watch.iter().map(|s| ke(s)).collect(),
            watched_live: Vec::new(),
            watch_live: watch_live.iter().map(|s| ke(s)).collect(),
            router_down_until: None,
            dropped_while_down: 0,
            routes: HashMap::new(),
            log: Vec::new(),
        }
    }

    pub fn world(&self) -> &W {
        &self.world
    }

    pub fn world_mut(&mut self) -> &mut W {
        &mut self.world
    }

    pub fn now(&self) -> SimTime {
        self.now
    }

    /// Adds a core (not started yet: see [`Testbed::start`]); a killed slot of the same name
    /// is taken again. Returns its slot.
    pub fn add(&mut self, core: Box<dyn Core>) -> usize {
        self.routes.clear();
        let d = core.declarations();
        let (a, i) = core.name();
        let slot = Slot {
            name: (a.to_string(), i.to_string()),
            subs: d.subscriptions.iter().map(|s| ke(s)).collect(),
            queryables: d.queryables.iter().map(|s| ke(s)).collect(),
            live_subs: d.liveliness_subscriptions.iter().map(|s| ke(s)).collect(),
            core: Some(core),
            timers: HashMap::new(),
            queries: HashMap::new(),
            next_query: 0,
        };
        let dead = |s: &Slot| s.name == slot.name && s.core.is_none();
        if let Some(i) = self.slots.iter().position(dead) {
            self.slots[i] = slot;
            i
        } else {
            self.slots.push(slot);
            self.slots.len() - 1
        }
    }

    /// Starts the cores of `slots` in order, then tells each who is alive.
    pub fn start(&mut self, slots: &[usize]) {
        for &i in slots {
            self.queue.push_back((i, Input::Start));
        }
        self.pump();
        for &i in slots {
            self.announce(i, true);
        }
        self.pump();
    }

    /// Every slot, in the order added.
    pub fn slots(&self) -> std::ops::Range<usize> {
        0..self.slots.len()
    }

    /// The slot of `label`: `agent` for a server agent (instance `main`), else
    /// `agent/instance`.
    pub fn slot_of(&self, label: &str) -> Option<usize> {
        self.slots.iter().position(|s| {
            let (a, i) = &s.name;
            if i == "main" {
                a == label
            } else {
                format!("{a}/{i}") == label
            }
        })
    }

    /// The agent and instance of slot `i`.
    pub fn name_of(&self, i: usize) -> (&str, &str) {
        let (a, inst) = &self.slots[i].name;
        (a, inst)
    }

    pub fn is_alive(&self, i: usize) -> bool {
        self.slots[i].core.is_some()
    }

    /// Kills the core of slot `i` as a crash would: its state, timers and open queries are
    /// gone, and its liveliness token vanishes.
    pub fn kill(&mut self, i: usize) {
        if self.slots[i].core.take().is_none() {
            return;
        }
        self.slots[i].timers.clear();
        self.slots[i].queries.clear();
        self.announce(i, false);
        self.pump();
    }

    /// Feeds `input` to slot `i` and delivers what follows.
    pub fn input(&mut self, i: usize, input: Input) {
        self.queue.push_back((i, input));
        self.pump();
    }

    /// The world moved to `now` and published `samples`: the router returns if its outage is
    /// over, the samples are delivered, and every timer due fires.
    pub fn advance(&mut self, now: SimTime, samples: Vec<(String, Vec<u8>)>) {
        self.now = now;
        if self.router_down_until.is_some_and(|t| t <= self.now) {
            self.router_back();
        }
        for (key, payload) in samples {
            self.publish(&key, &payload);
        }
        self.pump();
        self.fire_timers();
    }

    /// Publishes from outside and delivers.
    pub fn put(&mut self, key: &str, payload: &[u8]) {
        self.publish(key, payload);
        self.pump();
    }

    /// What outside watches that was published since the last call.
    pub fn take_watched(&mut self) -> Vec<(String, Vec<u8>)> {
        std::mem::take(&mut self.watched)
    }

    /// The watched liveliness tokens that appeared (`true`) or vanished since the last call.
    pub fn take_liveliness(&mut self) -> Vec<(String, bool)> {
        std::mem::take(&mut self.watched_live)
    }

    fn execute(&mut self, i: usize, out: Vec<Output>) {
        for o in out {
            match o {
                Output::Publish { key, payload, .. } => self.publish(&key, &payload),
                Output::Reply {
                    query,
                    key,
                    payload,
                } => self.on_reply(i, query, &key, payload),
                Output::ReplyDone { query } => self.on_reply_done(i, query),
                Output::Get {
                    request,
                    selector,
                    payload,
                    timeout_ms,
                } => {
                    let asker = gets::Asker::Core(i);
                    self.start_get(asker, request, &selector, &payload, timeout_ms);
                }
                Output::SetTimer { id, at } => {
                    self.slots[i].timers.insert(id, at);
                }
                Output::CancelTimer { id } => {
                    self.slots[i].timers.remove(&id);
                }
                Output::Log { level, text } => {
                    let (a, inst) = &self.slots[i].name;
                    self.log
                        .push((self.now, format!("{a}/{inst}"), format!("{level} {text}")));
                }
            }
        }
    }

    /// Delivers everything queued, and what that causes, until nothing is left.
    pub fn pump(&mut self) {
        let mut guard = 0u64;
        while let Some((i, input)) = self.queue.pop_front() {
            guard += 1;
            if guard > 5_000_000 {
                self.log
                    .push((self.now, "bus".into(), "message storm: pump stopped".into()));
                self.queue.clear();
                break;
            }
            let now = self.now;
            let Some(core) = self.slots[i].core.as_mut() else {
                continue;
            };
            let mut out = Outputs::new();
            core.handle(now, input, &mut out);
            self.execute(i, out.0);
        }
    }

    /// Fires every timer due by now (in time order), pumping after each; then ends the gets
    /// whose time ran out.
    fn fire_timers(&mut self) {
        while let Some((i, id)) = self.next_due_timer() {
            self.slots[i].timers.remove(&id);
            self.queue.push_back((i, Input::Timer { id }));
            self.pump();
        }
        let now = self.now;
        self.end_gets(|g| g.deadline <= now);
    }

    /// The earliest timer due by now: (slot, timer id).
    fn next_due_timer(&self) -> Option<(usize, u64)> {
        let mut due: Option<(SimTime, usize, u64)> = None;
        for (i, s) in self.slots.iter().enumerate() {
            if s.core.is_none() {
                continue;
            }
            for (&id, &at) in &s.timers {
                if at <= self.now && due.is_none_or(|d| (at, i, id) < d) {
                    due = Some((at, i, id));
                }
            }
        }
        due.map(|(_, i, id)| (i, id))
    }
}

#[cfg(test)]
mod tests;
