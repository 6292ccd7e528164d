//! The thin runtime that runs a [`Core`] on the bus: it declares what the core asks for, turns
//! samples, queries, replies, liveliness changes and timers into [`Input`]s, and carries out the
//! [`Output`]s. Time comes from the sim's `umr/clock` ([`ClockMode::FollowSim`]) or from the
//! wall clock ([`ClockMode::Wall`], for agents such as the KBase that must answer before any
//! sim runs).
//!
//! A sample that arrives before the first clock tick waits (in order) until the clock is known,
//! so a core never sees an input without a time.

use std::collections::HashMap;
use std::future::Future;
use std::time::{Duration, Instant};

use tokio::sync::mpsc;
use tracing::{debug, error, info, warn};
use umr_bus::{CongestionControl, Query, SampleKind, Session};
use umr_msgs::{keys, ClockTick, SimTime};

use umr_agent::clock::{FollowedClock, Timers};
use umr_agent::{Core, Delivery, Input, Output, Outputs, QueryId, RequestId};

/// Where a core's time comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// Follow `umr/clock`, published by the sim.
    FollowSim,
    /// The wall clock (ms since the Unix epoch).
    Wall,
}

/// The wall clock as a [`SimTime`].
pub fn wall_now() -> SimTime {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    SimTime(d.as_millis() as i64)
}

enum Event {
    Sample {
        key: String,
        payload: Vec<u8>,
    },
    Clock(ClockTick),
    Query(Query),
    Reply {
        request: RequestId,
        key: String,
        payload: Vec<u8>,
    },
    RequestDone(RequestId),
    Liveliness {
        key: String,
        alive: bool,
    },
    /// A declaration's stream ended: the session is gone for good.
    Closed(&'static str),
}

/// Runs `core` on `session` until `stop` completes (or the session closes). The core gets
/// [`Input::Start`] first and [`Input::Stop`] last. While it runs, the agent's liveliness token
/// `umr/alive/{name}/{instance}` is held.
pub async fn run<C: Core>(
    mut core: C,
    session: Session,
    clock_mode: ClockMode,
    stop: impl Future<Output = ()>,
) -> anyhow::Result<()> {
    let (name, instance) = {
        let (n, i) = core.name();
        (n.to_string(), i.to_string())
    };
    let decl = core.declarations();
    let (tx, mut rx) = mpsc::channel::<Event>(4096);

    for key in &decl.subscriptions {
        let sub = session
            .declare_subscriber(key.as_str())
            .await
            .map_err(|e| anyhow::anyhow!("{name}: cannot subscribe to {key}: {e}"))?;
        let tx = tx.clone();
        tokio::spawn(async move {
            while let Ok(s) = sub.recv_async().await {
                if s.kind() == SampleKind::Delete {
                    continue;
                }
                let ev = Event::Sample {
                    key: s.key_expr().as_str().to_string(),
                    payload: s.payload().to_vec(),
                };
                if tx.send(ev).await.is_err() {
                    return;
                }
            }
            let _ = tx.send(Event::Closed("subscriber")).await;
        });
    }
    for key in &decl.queryables {
        let q = session
            .declare_queryable(key.as_str())
            .await
            .map_err(|e| anyhow::anyhow!("{name}: cannot declare queryable {key}: {e}"))?;
        let tx = tx.clone();
        tokio::spawn(async move {
            while let Ok(query) = q.recv_async().await {
                if tx.send(Event::Query(query)).await.is_err() {
                    return;
                }
            }
            let _ = tx.send(Event::Closed("queryable")).await;
        });
    }
    for key in &decl.liveliness_subscriptions {
        let sub = session
            .liveliness()
            .declare_subscriber(key.as_str())
            .history(true)
            .await
            .map_err(|e| anyhow::anyhow!("{name}: cannot watch liveliness of {key}: {e}"))?;
        let tx = tx.clone();
        tokio::spawn(async move {
            while let Ok(s) = sub.recv_async().await {
                let ev = Event::Liveliness {
                    key: s.key_expr().as_str().to_string(),
                    alive: s.kind() == SampleKind::Put,
                };
                if tx.send(ev).await.is_err() {
                    return;
                }
            }
        });
    }
    if clock_mode == ClockMode::FollowSim {
        let sub = session
            .declare_subscriber(keys::CLOCK)
            .await
            .map_err(|e| anyhow::anyhow!("{name}: cannot subscribe to the clock: {e}"))?;
        let tx = tx.clone();
        tokio::spawn(async move {
            let mut bad = 0u64;
            while let Ok(s) = sub.recv_async().await {
                match umr_msgs::decode::<ClockTick>(keys::CLOCK, s.payload()) {
                    Ok(t) => {
                        if tx.send(Event::Clock(t)).await.is_err() {
                            return;
                        }
                    }
                    Err(e) => {
                        bad += 1;
                        if bad.is_power_of_two() {
                            warn!("ignoring bad clock tick #{bad}: {e}");
                        }
                    }
                }
            }
        });
    }
    let _token = session
        .liveliness()
        .declare_token(keys::alive(&name, &instance))
        .await
        .map_err(|e| anyhow::anyhow!("{name}: cannot declare liveliness: {e}"))?;
    info!("{name}/{instance} is up");

    let mut rt = Runtime {
        session: &session,
        tx: tx.clone(),
        clock: FollowedClock::new(),
        mode: clock_mode,
        timers: Timers::default(),
        queries: HashMap::new(),
        next_query: 0,
        waiting: Vec::new(),
        started: false,
    };
    drop(tx);
    tokio::pin!(stop);

    if clock_mode == ClockMode::Wall {
        rt.start(&mut core).await;
    }
    loop {
        let sleep_for = rt.sleep_for();
        tokio::select! {
            _ = &mut stop => break,
            ev = rx.recv() => match ev {
                None => break,
                Some(Event::Closed(what)) => {
                    error!("{name}/{instance}: a {what} stream closed; the session is gone");
                    break;
                }
                Some(ev) => rt.event(&mut core, ev).await,
            },
            _ = tokio::time::sleep(sleep_for) => {}
        }
        rt.fire_timers(&mut core).await;
    }
    if rt.started {
        let now = rt.now();
        let mut out = Outputs::new();
        core.handle(now, Input::Stop, &mut out);
        rt.execute(out).await;
    }
    info!("{name}/{instance} stopped");
    Ok(())
}

struct Runtime<'s> {
    session: &'s Session,
    tx: mpsc::Sender<Event>,
    clock: FollowedClock,
    mode: ClockMode,
    timers: Timers,
    queries: HashMap<QueryId, Query>,
    next_query: u64,
    /// Inputs that arrived before the clock was known.
    waiting: Vec<Input>,
    started: bool,
}

impl Runtime<'_> {
    fn now(&mut self) -> SimTime {
        match self.mode {
            ClockMode::Wall => wall_now(),
            ClockMode::FollowSim => self.clock.now(Instant::now()).unwrap_or(SimTime(0)),
        }
    }

    fn sleep_for(&self) -> Duration {
        let Some(at) = self.timers.next() else {
            return Duration::from_secs(3600);
        };
        match self.mode {
            ClockMode::Wall => {
                Duration::from_millis(at.0.saturating_sub(wall_now().0).max(0) as u64)
            }
            ClockMode::FollowSim => self
                .clock
                .wall_until(at, Instant::now())
                .unwrap_or(Duration::from_secs(3600)),
        }
    }

    async fn start<C: Core>(&mut self, core: &mut C) {
        self.started = true;
        let now = self.now();
        let mut out = Outputs::new();
        core.handle(now, Input::Start, &mut out);
        self.execute(out).await;
        for input in std::mem::take(&mut self.waiting) {
            self.feed(core, input).await;
        }
    }

    async fn feed<C: Core>(&mut self, core: &mut C, input: Input) {
        if !self.started {
            self.waiting.push(input);
            return;
        }
        let now = self.now();
        let mut out = Outputs::new();
        core.handle(now, input, &mut out);
        self.execute(out).await;
    }

    async fn event<C: Core>(&mut self, core: &mut C, ev: Event) {
        let input = match ev {
            Event::Clock(tick) => {
                self.clock.on_tick(&tick, Instant::now());
                if !self.started {
                    self.start(core).await;
                }
                return;
            }
            Event::Sample { key, payload } => Input::Message { key, payload },
            Event::Query(q) => {
                self.next_query += 1;
                let id = QueryId(self.next_query);
                let input = Input::Query {
                    id,
                    key: q.key_expr().as_str().to_string(),
                    payload: q.payload().map(|p| p.to_vec()).unwrap_or_default(),
                };
                self.queries.insert(id, q);
                input
            }
            Event::Reply {
                request,
                key,
                payload,
            } => Input::Reply {
                request,
                key,
                payload,
            },
            Event::RequestDone(request) => Input::RequestDone { request },
            Event::Liveliness { key, alive } => Input::Liveliness { key, alive },
            Event::Closed(_) => return,
        };
        self.feed(core, input).await;
    }

    async fn fire_timers<C: Core>(&mut self, core: &mut C) {
        if !self.started {
            return;
        }
        let now = self.now();
        for id in self.timers.due(now) {
            self.feed(core, Input::Timer { id }).await;
        }
    }

    async fn execute(&mut self, out: Outputs) {
        for o in out.0 {
            match o {
                Output::Publish {
                    key,
                    payload,
                    delivery,
                } => {
                    let cc = match delivery {
                        Delivery::DropOldest => CongestionControl::Drop,
                        Delivery::Reliable => CongestionControl::Block,
                    };
                    if let Err(e) = self
                        .session
                        .put(key.as_str(), payload)
                        .congestion_control(cc)
                        .await
                    {
                        warn!("cannot publish on {key}: {e}");
                    }
                }
                Output::Reply {
                    query,
                    key,
                    payload,
                } => match self.queries.get(&query) {
                    Some(q) => {
                        if let Err(e) = q.reply(key.as_str(), payload).await {
                            warn!("cannot reply on {key}: {e}");
                        }
                    }
                    None => warn!("reply to unknown or finished query {query:?}"),
                },
                Output::ReplyDone { query } => {
                    // Dropping the query sends the final "done".
                    self.queries.remove(&query);
                }
                Output::Get {
                    request,
                    selector,
                    payload,
                    timeout_ms,
                } => {
                    let get = self
                        .session
                        .get(&selector)
                        .payload(payload)
                        .timeout(Duration::from_millis(timeout_ms))
                        .await;
                    let tx = self.tx.clone();
                    match get {
                        Ok(replies) => {
                            tokio::spawn(async move {
                                while let Ok(r) = replies.recv_async().await {
                                    let ev = match r.into_result() {
                                        Ok(s) => Event::Reply {
                                            request,
                                            key: s.key_expr().as_str().to_string(),
                                            payload: s.payload().to_vec(),
                                        },
                                        Err(e) => {
                                            debug!(
                                                "error reply to {request:?}: {}",
                                                String::from_utf8_lossy(e.payload())
                                            );
                                            continue;
                                        }
                                    };
                                    if tx.send(ev).await.is_err() {
                                        return;
                                    }
                                }
                                let _ = tx.send(Event::RequestDone(request)).await;
                            });
                        }
                        Err(e) => {
                            warn!("get {selector} failed: {e}");
                            let _ = tx.send(Event::RequestDone(request)).await;
                        }
                    }
                }
                Output::SetTimer { id, at } => self.timers.set(id, at),
                Output::CancelTimer { id } => self.timers.cancel(id),
                Output::Log { level, text } => match level {
                    tracing::Level::ERROR => error!("{text}"),
                    tracing::Level::WARN => warn!("{text}"),
                    tracing::Level::INFO => info!("{text}"),
                    _ => debug!("{text}"),
                },
            }
        }
    }
}

/// Completes on Ctrl-C or SIGTERM: how every agent process is asked to stop.
pub async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = match signal(SignalKind::terminate()) {
            Ok(s) => s,
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
                return;
            }
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}
