//! The in-process mode: every agent core of the system in one process, wired by a
//! deterministic in-memory bus, under a virtual clock that the sim advances in fixed steps.
//! After each step every message is delivered — each core handles its inputs in a fixed
//! order until nothing is left — before the next step. So a core's answer never lags the
//! world, and a run is the same every time for the same seed. There is no socket and no OS
//! process here. The interface runs too ([`crate::inweb`]): its own backend on the in-memory
//! bus and its own HTTP routes, called as a service, so bookings, cancels, the final View
//! Bookings and the Monitor page's live feed go through the site's API as in a process run.
//! Killing the interface forgets its sessions; killing the router loses every message for as
//! long as a restart takes ([`System::router_outage`]). Only the sim, which is the clock,
//! cannot be killed.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::Context;
use umr_agent::{Core, Input, Output, Outputs, QueryId, RequestId};
use umr_bus::KeyExpr;
use umr_msgs::kbase::{KbaseReply, NavLeg};
use umr_msgs::{keys, LaunchCommand, SimTime};

use crate::director::{Action, Director};
use crate::file::Scenario;
use crate::follow::FollowLog;
use crate::http::{Client, Web};
use crate::inweb::{self, Follower, Interface};
use crate::record::{Ending, Watch};
use crate::report::{self, BookResult, Report};

/// Who sent a `get`, to route its replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Asker {
    Core(usize),
    Director,
}

struct PendingGet {
    asker: Asker,
    request: RequestId,
    remaining: usize,
    deadline: SimTime,
    /// Replies for the director.
    replies: Vec<Vec<u8>>,
    done: bool,
}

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

/// The in-memory bus and the cores on it.
pub struct System {
    cfg: umr_config::SystemConfig,
    slots: Vec<Slot>,
    sim: umr_sim::SimAgent,
    sim_subs: Vec<KeyExpr>,
    sim_queryables: Vec<KeyExpr>,
    queue: VecDeque<(usize, Input)>,
    gets: BTreeMap<u64, PendingGet>,
    next_get: u64,
    now: SimTime,
    /// What the director watches: (key, payload) in order.
    watched: Vec<(String, Vec<u8>)>,
    watch: Vec<KeyExpr>,
    /// Liveliness tokens watched from outside (the interface): (token, alive) in order.
    watched_live: Vec<(String, bool)>,
    watch_live: Vec<KeyExpr>,
    /// The router is down until then: nothing is delivered, every `get` ends unanswered.
    router_down_until: Option<SimTime>,
    /// Messages lost while the router was down.
    pub dropped_while_down: u64,
    /// How long a killed router is down, simulated seconds.
    pub router_restart_s: f64,
    /// Where a sample on each key published so far goes (matching keys against every
    /// subscription is the costliest part of a run otherwise); cleared when a core is added.
    routes: HashMap<String, Route>,
    /// Agent log lines: (time, agent, text).
    pub log: Vec<(SimTime, String, String)>,
}

/// The subscribers of one key.
struct Route {
    slots: Vec<usize>,
    sim: bool,
    watch: bool,
}

fn ke(s: &str) -> KeyExpr {
    KeyExpr::new(s).unwrap_or_else(|e| panic!("key expression {s:?} of our own: {e}"))
}

fn any_intersects(list: &[KeyExpr], key: &KeyExpr) -> bool {
    list.iter().any(|k| k.intersects(key))
}

/// Builds agent `name`/`instance` from the config.
fn build_core(
    cfg: &umr_config::SystemConfig,
    building: &umr_map::Building,
    name: &str,
    instance: &str,
) -> anyhow::Result<Box<dyn Core>> {
    Ok(match name {
        "kbase" => {
            let ac = umr_kbase::AgentConfig::from_system(cfg).map_err(anyhow::Error::msg)?;
            Box::new(umr_kbase::agent::agent_from_config(&ac)?)
        }
        "scheduling" => Box::new(umr_scheduling::core_from_config(cfg)?),
        "executing-manager" => Box::new(umr_executing_manager::core_from_config(cfg)?),
        "robot-manager" => {
            let settings = cfg.agent("robot-manager").settings;
            let mc = umr_robot_manager::ManagerConfig::from_settings(instance, &settings)
                .map_err(|e| anyhow::anyhow!("robot-manager/{instance}: {e}"))?;
            Box::new(umr_robot_manager::RobotManager::new(mc))
        }
        "behavior-planner" => {
            let rc = cfg
                .robot(instance)
                .ok_or_else(|| anyhow::anyhow!("no robot {instance}"))?;
            let settings = cfg.agent("behavior-planner").settings;
            let pc =
                umr_behavior_planner::PlannerConfig::from_settings(instance, &rc.dock, &settings)
                    .map_err(|e| anyhow::anyhow!("behavior-planner/{instance}: {e}"))?;
            Box::new(umr_behavior_planner::BehaviorPlanner::new(
                pc,
                umr_behavior_planner::Site::from_building(building),
            ))
        }
        "navigation" => {
            let nc =
                umr_navigation::runtime::config_from_settings(&cfg.agent("navigation").settings)?;
            let site = Arc::new(umr_navigation::Site::build(
                building.clone(),
                &umr_navigation::site::driving_planner(),
                &nc,
            ));
            Box::new(umr_navigation::NavCore::new(instance, site, nc))
        }
        "onboard-ui" => Box::new(Speaking(umr_onboard_ui::OnboardUi::new(instance))),
        other => anyhow::bail!("agent {other} does not run in process"),
    })
}

/// A robot's onboard UI core whose speaker is the agents' log: what the robot says aloud is
/// logged (`says: …`) as the process's speech synthesiser would speak it.
struct Speaking(umr_onboard_ui::OnboardUi);

impl Core for Speaking {
    fn name(&self) -> (&str, &str) {
        self.0.name()
    }

    fn declarations(&self) -> umr_agent::Declarations {
        self.0.declarations()
    }

    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        self.0.handle(now, input, out);
        for text in self.0.take_speech() {
            out.log(tracing::Level::INFO, format!("says: {text}"));
        }
    }
}

/// The cores that run in process, in start order (the sim is the clock; the interface is not a
/// core: [`crate::inweb`] runs it. The onboard UIs' cores run, so what a robot shows and says
/// is handled as on the robot, but nothing serves their pages).
fn agent_list(cfg: &umr_config::SystemConfig) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = ["kbase", "scheduling", "executing-manager"]
        .iter()
        .filter(|a| !cfg.agent(a).disabled)
        .map(|a| (a.to_string(), "main".to_string()))
        .collect();
    for r in &cfg.robots {
        for a in [
            "robot-manager",
            "behavior-planner",
            "navigation",
            "onboard-ui",
        ] {
            if !cfg.agent(a).disabled {
                v.push((a.to_string(), r.id.clone()));
            }
        }
    }
    v
}

impl System {
    /// The system of `cfg`; `watch` and `watch_live` are the keys and liveliness tokens that
    /// [`System::take_watched`] and [`System::take_liveliness`] return.
    pub fn new(
        cfg: umr_config::SystemConfig,
        watch: &[&str],
        watch_live: &[&str],
    ) -> anyhow::Result<System> {
        let building = umr_map::load(cfg.map_path()).map_err(|e| anyhow::anyhow!("{e}"))?;
        let sim = umr_sim::from_system(&cfg, SimTime(0))?;
        let now = sim.world().now();
        let mut sys = System {
            slots: Vec::new(),
            sim,
            sim_subs: umr_sim::agent::subscriptions()
                .iter()
                .map(|s| ke(s))
                .collect(),
            sim_queryables: umr_sim::agent::queryables().iter().map(|s| ke(s)).collect(),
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
            router_restart_s: 0.0,
            routes: HashMap::new(),
            log: Vec::new(),
            cfg,
        };
        for (name, instance) in agent_list(&sys.cfg) {
            let core = build_core(&sys.cfg, &building, &name, &instance)
                .with_context(|| format!("building {name}/{instance}"))?;
            sys.add(name, instance, core);
        }
        // Start in order, then tell each who is alive.
        for i in 0..sys.slots.len() {
            sys.queue.push_back((i, Input::Start));
        }
        sys.pump();
        for i in 0..sys.slots.len() {
            sys.announce(i, true);
        }
        sys.pump();
        Ok(sys)
    }

    fn add(&mut self, name: String, instance: String, core: Box<dyn Core>) -> usize {
        self.routes.clear();
        let d = core.declarations();
        let slot = Slot {
            name: (name, instance),
            subs: d.subscriptions.iter().map(|s| ke(s)).collect(),
            queryables: d.queryables.iter().map(|s| ke(s)).collect(),
            live_subs: d.liveliness_subscriptions.iter().map(|s| ke(s)).collect(),
            core: Some(core),
            timers: HashMap::new(),
            queries: HashMap::new(),
            next_query: 0,
        };
        if let Some(i) = self
            .slots
            .iter()
            .position(|s| s.name == slot.name && s.core.is_none())
        {
            self.slots[i] = slot;
            i
        } else {
            self.slots.push(slot);
            self.slots.len() - 1
        }
    }

    /// Tells every liveliness subscriber that slot `i`'s token appeared or vanished (and, when
    /// it appears, tells `i` of every token alive that it subscribes to).
    fn announce(&mut self, i: usize, alive: bool) {
        if self.router_down_until.is_some() {
            // Nobody hears it; the others learn who is alive when the router is back.
            return;
        }
        let (a, inst) = self.slots[i].name.clone();
        let token = keys::alive(&a, &inst);
        let tk = ke(&token);
        if any_intersects(&self.watch_live, &tk) {
            self.watched_live.push((token.clone(), alive));
        }
        for j in 0..self.slots.len() {
            if j != i
                && self.slots[j].core.is_some()
                && any_intersects(&self.slots[j].live_subs, &tk)
            {
                self.queue.push_back((
                    j,
                    Input::Liveliness {
                        key: token.clone(),
                        alive,
                    },
                ));
            }
        }
        if alive {
            for j in 0..self.slots.len() {
                if j == i || self.slots[j].core.is_none() {
                    continue;
                }
                let (b, binst) = &self.slots[j].name;
                let other = keys::alive(b, binst);
                if any_intersects(&self.slots[i].live_subs, &ke(&other)) {
                    self.queue.push_back((
                        i,
                        Input::Liveliness {
                            key: other,
                            alive: true,
                        },
                    ));
                }
            }
        }
    }

    pub fn now(&self) -> SimTime {
        self.now
    }

    fn publish(&mut self, key: &str, payload: &[u8]) {
        if self.router_down_until.is_some() {
            self.dropped_while_down += 1;
            return;
        }
        if !self.routes.contains_key(key) {
            let Ok(k) = KeyExpr::new(key) else {
                self.log.push((
                    self.now,
                    "bus".into(),
                    format!("publish on a bad key {key:?}"),
                ));
                return;
            };
            let route = Route {
                slots: (0..self.slots.len())
                    .filter(|&j| any_intersects(&self.slots[j].subs, &k))
                    .collect(),
                sim: any_intersects(&self.sim_subs, &k),
                watch: any_intersects(&self.watch, &k),
            };
            self.routes.insert(key.to_string(), route);
        }
        let route = &self.routes[key];
        for &j in &route.slots {
            if self.slots[j].core.is_some() {
                self.queue.push_back((
                    j,
                    Input::Message {
                        key: key.to_string(),
                        payload: payload.to_vec(),
                    },
                ));
            }
        }
        let (sim, watch) = (route.sim, route.watch);
        if sim {
            self.sim.on_sample(key, payload);
        }
        if watch {
            self.watched.push((key.to_string(), payload.to_vec()));
        }
    }

    fn start_get(
        &mut self,
        asker: Asker,
        request: RequestId,
        selector: &str,
        payload: &[u8],
        timeout_ms: u64,
    ) -> u64 {
        let gid = self.next_get;
        self.next_get += 1;
        let mut pg = PendingGet {
            asker,
            request,
            remaining: 0,
            deadline: self.now.plus_secs(timeout_ms as f64 / 1000.0),
            replies: Vec::new(),
            done: false,
        };
        let sel = match KeyExpr::new(selector) {
            Ok(k) if self.router_down_until.is_none() => Some(k),
            _ => None,
        };
        let Some(sel) = sel else {
            // A bad selector, or no router to carry it: it ends unanswered.
            pg.done = true;
            self.gets.insert(gid, pg);
            self.finish_get(gid);
            return gid;
        };
        if any_intersects(&self.sim_queryables, &sel) {
            let reply = match self.sim.on_query(selector, payload) {
                Ok(b) | Err(b) => b,
            };
            self.deliver_reply(&mut pg, selector, reply);
        }
        for j in 0..self.slots.len() {
            if self.slots[j].core.is_some() && any_intersects(&self.slots[j].queryables, &sel) {
                let s = &mut self.slots[j];
                s.next_query += 1;
                let qid = QueryId(s.next_query);
                s.queries.insert(qid, gid);
                pg.remaining += 1;
                self.queue.push_back((
                    j,
                    Input::Query {
                        id: qid,
                        key: selector.to_string(),
                        payload: payload.to_vec(),
                    },
                ));
            }
        }
        let none_left = pg.remaining == 0;
        self.gets.insert(gid, pg);
        if none_left {
            self.finish_get(gid);
        }
        gid
    }

    fn deliver_reply(&mut self, pg: &mut PendingGet, key: &str, payload: Vec<u8>) {
        match pg.asker {
            Asker::Director => pg.replies.push(payload),
            Asker::Core(j) => self.queue.push_back((
                j,
                Input::Reply {
                    request: pg.request,
                    key: key.to_string(),
                    payload,
                },
            )),
        }
    }

    fn finish_get(&mut self, gid: u64) {
        if let Some(pg) = self.gets.get_mut(&gid) {
            if pg.done && pg.remaining > 0 {
                return;
            }
            pg.done = true;
            if let Asker::Core(j) = pg.asker {
                let request = pg.request;
                self.queue.push_back((j, Input::RequestDone { request }));
            }
            if pg.asker != Asker::Director {
                self.gets.remove(&gid);
            }
        }
    }

    fn execute(&mut self, i: usize, out: Vec<Output>) {
        for o in out {
            match o {
                Output::Publish { key, payload, .. } => self.publish(&key, &payload),
                Output::Reply {
                    query,
                    key,
                    payload,
                } => {
                    if let Some(gid) = self.slots[i].queries.get(&query).copied() {
                        if let Some(mut pg) = self.gets.remove(&gid) {
                            if !pg.done {
                                self.deliver_reply(&mut pg, &key, payload);
                            }
                            self.gets.insert(gid, pg);
                        }
                    }
                }
                Output::ReplyDone { query } => {
                    if let Some(gid) = self.slots[i].queries.remove(&query) {
                        if let Some(pg) = self.gets.get_mut(&gid) {
                            if !pg.done {
                                pg.remaining = pg.remaining.saturating_sub(1);
                                if pg.remaining == 0 {
                                    self.finish_get(gid);
                                }
                            }
                        }
                    }
                }
                Output::Get {
                    request,
                    selector,
                    payload,
                    timeout_ms,
                } => {
                    self.start_get(Asker::Core(i), request, &selector, &payload, timeout_ms);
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

    /// Fires every timer due by now (in time order), pumping after each.
    fn fire_timers(&mut self) {
        loop {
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
            let Some((_, i, id)) = due else { break };
            self.slots[i].timers.remove(&id);
            self.queue.push_back((i, Input::Timer { id }));
            self.pump();
        }
        // Gets whose time ran out.
        let now = self.now;
        self.end_gets(|g| g.deadline <= now);
    }

    /// Ends the pending gets that `which` picks, unanswered by whoever has not answered yet.
    fn end_gets(&mut self, which: impl Fn(&PendingGet) -> bool) {
        let ended: Vec<u64> = self
            .gets
            .iter()
            .filter(|(_, g)| !g.done && which(g))
            .map(|(id, _)| *id)
            .collect();
        for gid in ended {
            if let Some(g) = self.gets.get_mut(&gid) {
                g.remaining = 0;
            }
            self.finish_get(gid);
            self.pump();
        }
    }

    /// The bus router dies now and is back `down_s` later, as a killed router is restarted by
    /// the launcher: meanwhile every message is lost and every `get` (and those pending now)
    /// ends unanswered; the cores and the sim run on. When it is back every session has
    /// declared itself again, so each liveliness subscriber hears every token alive.
    pub fn router_outage(&mut self, down_s: f64) {
        self.router_down_until = Some(self.now.plus_secs(down_s));
        self.end_gets(|_| true);
    }

    /// Whether the router is down.
    pub fn router_down(&self) -> bool {
        self.router_down_until.is_some()
    }

    /// The router is back: every liveliness subscriber hears every token alive.
    fn router_back(&mut self) {
        self.router_down_until = None;
        self.log.push((
            self.now,
            "bus".into(),
            format!(
                "the router is back; {} messages were lost while it was down",
                self.dropped_while_down
            ),
        ));
        self.dropped_while_down = 0;
        let alive: Vec<(usize, String)> = (0..self.slots.len())
            .filter(|&i| self.slots[i].core.is_some())
            .map(|i| {
                let (a, inst) = &self.slots[i].name;
                (i, keys::alive(a, inst))
            })
            .collect();
        for (i, token) in &alive {
            let tk = ke(token);
            if any_intersects(&self.watch_live, &tk) {
                self.watched_live.push((token.clone(), true));
            }
            for j in 0..self.slots.len() {
                if j != *i
                    && self.slots[j].core.is_some()
                    && any_intersects(&self.slots[j].live_subs, &tk)
                {
                    self.queue.push_back((
                        j,
                        Input::Liveliness {
                            key: token.clone(),
                            alive: true,
                        },
                    ));
                }
            }
        }
        self.pump();
    }

    /// Advances the world by `dt_s` simulated seconds and delivers everything it causes.
    pub fn step(&mut self, dt_s: f64) {
        let mut pubs = Vec::new();
        self.sim.advance(dt_s, 0.0, &mut pubs);
        self.now = self.sim.world().now();
        if self.router_down_until.is_some_and(|t| t <= self.now) {
            self.router_back();
        }
        for p in pubs {
            self.publish(&p.key, &p.payload);
        }
        self.pump();
        self.fire_timers();
    }

    /// A `get` from outside (the director): every reply's payload, once all repliers are done
    /// (everything is delivered at once, so this returns right away).
    pub fn ask(&mut self, selector: &str, payload: &[u8]) -> Vec<Vec<u8>> {
        let gid = self.start_get(Asker::Director, RequestId(0), selector, payload, 10_000);
        self.pump();
        self.gets
            .remove(&gid)
            .map(|g| g.replies)
            .unwrap_or_default()
    }

    /// Publishes from outside (the director) and delivers.
    pub fn put(&mut self, key: &str, payload: &[u8]) {
        self.publish(key, payload);
        self.pump();
    }

    /// What the director watches that was published since the last call.
    pub fn take_watched(&mut self) -> Vec<(String, Vec<u8>)> {
        std::mem::take(&mut self.watched)
    }

    /// The watched liveliness tokens that appeared (`true`) or vanished since the last call.
    pub fn take_liveliness(&mut self) -> Vec<(String, bool)> {
        std::mem::take(&mut self.watched_live)
    }

    fn slot_of(&self, label: &str) -> Option<usize> {
        self.slots.iter().position(|s| {
            let (a, i) = &s.name;
            if i == "main" {
                a == label
            } else {
                format!("{a}/{i}") == label
            }
        })
    }

    /// A launcher command, in process: `kill` drops the core and builds it again from the
    /// config (its state is lost; what it stored in the kbase is not), as a crash and restart
    /// would; `stop` drops it and its liveliness token; `start` builds it again.
    pub fn process(&mut self, cmd: &LaunchCommand) -> String {
        let (label, kill, start) = match cmd {
            LaunchCommand::Kill { process } => (process, true, true),
            LaunchCommand::Stop { process } => (process, true, false),
            LaunchCommand::Start { process } => (process, false, true),
            LaunchCommand::List => return "in process: no launcher to list".into(),
        };
        if label == "router" {
            return match (kill, start) {
                (true, true) => {
                    self.router_outage(self.router_restart_s);
                    format!(
                        "the router is down for {:.1} s, as long as the launcher takes to \
                         restart it and the agents to reconnect",
                        self.router_restart_s
                    )
                }
                (true, false) => {
                    self.router_outage(f64::from(u32::MAX));
                    "the router is down until started".into()
                }
                _ => {
                    if self.router_down() {
                        self.router_back();
                    }
                    "the router is up".into()
                }
            };
        }
        if label == "interface" || label == "sim" {
            return format!("in process the {label} is not a core of the system; nothing done");
        }
        let Some(i) = self.slot_of(label) else {
            return format!("no process {label}");
        };
        if kill && self.slots[i].core.is_some() {
            self.slots[i].core = None;
            self.slots[i].timers.clear();
            self.slots[i].queries.clear();
            self.announce(i, false);
            self.pump();
        }
        if start && self.slots[i].core.is_none() {
            let (a, inst) = self.slots[i].name.clone();
            let building = match umr_map::load(self.cfg.map_path()) {
                Ok(b) => b,
                Err(e) => return format!("cannot load the map: {e}"),
            };
            match build_core(&self.cfg, &building, &a, &inst) {
                Ok(core) => {
                    let i = self.add(a, inst, core);
                    self.queue.push_back((i, Input::Start));
                    self.pump();
                    self.announce(i, true);
                    self.pump();
                }
                Err(e) => return format!("cannot start {label}: {e:#}"),
            }
        }
        format!("{cmd:?} done")
    }
}

pub(crate) fn fmt(t: SimTime) -> String {
    umr_interface::timefmt::format_rfc3339(t)
}

/// How long a killed router is gone beyond the launcher's first restart back-off: the agents'
/// sessions retry with a back-off that grows to 1 s (wall seconds, as in a process run).
const RECONNECT_S: f64 = 1.0;

/// Runs a scenario in process; writes the report and pictures into `out` like [`crate::run::run`].
pub fn run(sc: Scenario, out: &Path) -> anyhow::Result<Report> {
    let wall0 = Instant::now();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = out.canonicalize()?;
    let data = out.join("data");
    if data.exists() {
        std::fs::remove_dir_all(&data)?;
    }
    let addr = crate::run::Addresses {
        // Never listened on in process; the config only needs valid addresses.
        backend: crate::run::Backend::Tcp,
        bus: "127.0.0.1:1".into(),
        web: "127.0.0.1:2".into(),
        onboard_base: 3,
    };
    let cfg_path = out.join("config.toml");
    std::fs::write(
        &cfg_path,
        crate::run::derived_config(&sc, sc.rtf, &data, &addr)?,
    )?;
    let cfg = umr_config::SystemConfig::load(&cfg_path).map_err(|e| anyhow::anyhow!("{e}"))?;
    let building = umr_map::load(cfg.map_path()).map_err(|e| anyhow::anyhow!("{e}"))?;
    // The interface's handlers run on this thread, each to its end before the world goes on.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()?;
    let mut watched: Vec<&str> = crate::record::WATCHED.to_vec();
    watched.extend(inweb::FOLLOWED);
    let mut sys = System::new(cfg.clone(), &watched, &inweb::FOLLOWED_LIVE)?;
    sys.router_restart_s = (umr_launch::supervisor::Limits::default()
        .backoff_first
        .as_secs_f64()
        + RECONNECT_S)
        * sc.rtf;
    let sys: inweb::Shared = Arc::new(Mutex::new(sys));
    let mut web = Some(Interface::start(&rt, &sys, &cfg, &building)?);
    let router = |web: &Option<Interface>| web.as_ref().map(|w| w.router.clone());
    let mut client = Client::on(Web::Local(router(&web)));
    for u in &sc.users {
        rt.block_on(client.login(u))?;
    }
    let mut followers: Vec<Follower> = crate::run::followers(&sc)
        .iter()
        .map(|u| Follower::new(u, router(&web)))
        .collect();
    let mut follow_logs: BTreeMap<String, FollowLog> = followers
        .iter()
        .map(|f| (f.user.clone(), FollowLog::new(&f.user)))
        .collect();
    let mut director = Director::new(sc.clone());
    let mut watch = Watch::default();
    watch.truth = (!followers.is_empty()).then(Default::default);
    let mut booked: Vec<Option<BookResult>> = vec![None; sc.bookings.len()];
    let mut ending = Ending::default();
    let ended_why;
    const DT: f64 = 0.05;
    loop {
        let (now, samples, tokens) = {
            let mut s = inweb::lock(&sys);
            s.step(DT);
            (s.now(), s.take_watched(), s.take_liveliness())
        };
        for (key, payload) in samples {
            watch.sample(now, &key, &payload, &mut director);
            if let Some(w) = &web {
                w.on_sample(&rt, &key, &payload);
            }
        }
        if let Some(w) = &web {
            for (token, alive) in tokens {
                w.on_liveliness(&token, alive);
            }
        }
        for f in &mut followers {
            if let Some(log) = follow_logs.get_mut(&f.user) {
                for line in f.poll(&rt, now, log) {
                    watch.log += &format!("{line}\n");
                }
            }
        }
        for action in director.poll(now) {
            let at = fmt(now);
            let line = match action {
                Action::Book(i) => {
                    let b = &sc.bookings[i];
                    let res = rt.block_on(crate::run::book_on_web(&mut client, b, &at));
                    director.booked(now, i, res.booking_id);
                    let line = crate::run::book_line(&at, b, &res);
                    booked[i] = Some(res);
                    line
                }
                Action::Cancel {
                    label,
                    user,
                    booking_id,
                } => rt.block_on(crate::run::cancel_on_web(
                    &mut client,
                    &label,
                    &user,
                    booking_id,
                    &at,
                )),
                Action::Press { robot, press } => {
                    inweb::lock(&sys).put(&keys::robot_ui_press(&robot), &umr_msgs::encode(&press));
                    format!("{at} a person presses {:?} on {robot}", press.button)
                }
                Action::Sim(cmd) => {
                    let r = inweb::lock(&sys).ask(keys::SIM_CONTROL, &umr_msgs::encode(&cmd));
                    format!(
                        "{at} sim {cmd:?}: {}",
                        r.first()
                            .map(|p| String::from_utf8_lossy(p).into_owned())
                            .unwrap_or_default()
                    )
                }
                Action::Process(cmd) if is_interface(&cmd) => {
                    let what = match &cmd {
                        LaunchCommand::Kill { .. } => {
                            drop(web.take());
                            web = Some(Interface::start(&rt, &sys, &cfg, &building)?);
                            "killed and started again: every session is forgotten"
                        }
                        LaunchCommand::Stop { .. } => {
                            web = None;
                            "stopped"
                        }
                        _ => {
                            if web.is_none() {
                                web = Some(Interface::start(&rt, &sys, &cfg, &building)?);
                            }
                            "running"
                        }
                    };
                    client.set_router(router(&web));
                    for f in &mut followers {
                        if let Some(log) = follow_logs.get_mut(&f.user) {
                            f.set_router(router(&web), now, log);
                        }
                    }
                    format!("{at} process: the interface is {what}")
                }
                Action::Process(cmd) => {
                    format!("{at} process: {}", inweb::lock(&sys).process(&cmd))
                }
            };
            watch.log += &format!("{line}\n");
        }
        if let Some(why) = ending.check(now, &sc, &director, &watch) {
            ended_why = why;
            break;
        }
    }
    let end = inweb::lock(&sys).now();
    watch.log += &format!("{} end: {ended_why}\n", fmt(end));
    for (u, l) in &follow_logs {
        std::fs::write(
            out.join(format!("followed-{u}.json")),
            serde_json::to_vec_pretty(l)?,
        )?;
    }

    // Final states as their owners see them on View Bookings (the interface is started again
    // if a scenario left it stopped).
    if web.is_none() {
        web = Some(Interface::start(&rt, &sys, &cfg, &building)?);
        client.set_router(router(&web));
    }
    let (finals, finals_read) = rt.block_on(crate::run::read_finals(&mut client, 1));
    let key = keys::kbase(umr_msgs::kbase::LEGS_LIST);
    let replies = inweb::lock(&sys).ask(&key, b"{}");
    let mut legs: Vec<NavLeg> = match replies
        .first()
        .map(|p| umr_msgs::decode::<KbaseReply<Vec<NavLeg>>>(&key, p))
    {
        Some(Ok(KbaseReply::Ok(l))) => l,
        _ => Vec::new(),
    };
    legs.reverse();
    let mut logs = String::new();
    for (t, who, text) in &inweb::lock(&sys).log {
        logs += &format!("{} {who}: {text}\n", fmt(*t));
    }
    std::fs::write(out.join("agents.log"), logs)?;
    std::fs::write(out.join("events.log"), &watch.log)?;
    let mut report = report::build(report::Inputs {
        scenario: &sc,
        mode: "in-process",
        wall_s: wall0.elapsed().as_secs_f64(),
        booked: &booked,
        finals: &finals,
        finals_read,
        legs: &legs,
        record: &watch.record,
        prompts_seen: director.prompts_seen,
        prompts_answered: director.prompts_answered,
        follows: &follow_logs,
        truth: watch.truth.as_ref(),
    });
    report.ended = ended_why;
    report.rtf = 0.0;
    report.bus = "in-memory".into();
    report.trajectory_data = std::mem::take(&mut watch.record.trajectories)
        .into_iter()
        .collect();
    crate::run::write_outputs(&mut report, &building, &out)?;
    Ok(report)
}

fn is_interface(cmd: &LaunchCommand) -> bool {
    matches!(cmd,
        LaunchCommand::Kill { process } | LaunchCommand::Stop { process } | LaunchCommand::Start { process }
            if process == "interface")
}
