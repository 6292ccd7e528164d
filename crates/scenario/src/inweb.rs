//! The interface in an in-process run: the web agent's own backend ([`BusBackend`]) and HTTP
//! routes, on the in-memory bus instead of a bus session and called as a service instead of
//! over a socket. So in process too the scenario's users log in, book, cancel, read View
//! Bookings and follow the Monitor page's live feed through the site's API, and killing the
//! interface forgets their sessions and breaks their feeds.
//!
//! [`LocalLink`] is the backend's way to the other agents: a `get` is answered at once (the
//! in-memory bus delivers everything before it returns). What the product's backend subscribes
//! to ([`FOLLOWED`], [`FOLLOWED_LIVE`]) the runner hands to [`Interface::on_sample`] and
//! [`Interface::on_liveliness`] after each step. A [`Follower`] is one user with the Monitor
//! page open: its feed is read, without waiting, after each step.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use futures_util::FutureExt as _;
use http_body_util::BodyExt as _;
use umr_bus::KeyExpr;
use umr_interface::bus_backend::{BusBackend, Link, ALL_SCANS, ROBOT_MANAGERS_ALIVE};
use umr_msgs::{keys, BookingEvent, RobotPlan, RobotState, SimTime};

use crate::follow::{FollowLog, SseParser};
use crate::http::{self, Client, Web};
use crate::inprocess::System;

/// The system, shared by the run loop and the interface's backend. Nothing holds the lock
/// across a call into the other.
pub type Shared = Arc<Mutex<System>>;

pub fn lock(s: &Shared) -> MutexGuard<'_, System> {
    s.lock().unwrap_or_else(|e| e.into_inner())
}

/// What the interface's backend subscribes to, as [`BusBackend::start`] does on a session.
pub const FOLLOWED: [&str; 4] = [
    keys::ALL_ROBOT_STATES,
    keys::ALL_SCHEDULES,
    keys::BOOKING_EVENTS,
    ALL_SCANS,
];

/// The liveliness tokens it follows.
pub const FOLLOWED_LIVE: [&str; 1] = [ROBOT_MANAGERS_ALIVE];

/// The backend's link to the other agents in process.
pub struct LocalLink(Shared);

impl Link for LocalLink {
    fn get(
        &self,
        key: &str,
        payload: Vec<u8>,
        _timeout: Duration,
    ) -> impl std::future::Future<Output = Result<Result<Vec<u8>, Vec<u8>>, String>> + Send {
        let sys = &mut lock(&self.0);
        let r = if sys.router_down() {
            Err("the bus router is down".to_string())
        } else {
            sys.ask(key, &payload)
                .into_iter()
                .next()
                .map(Ok)
                .ok_or_else(|| "no agent answered".to_string())
        };
        std::future::ready(r)
    }

    fn put(
        &self,
        key: &str,
        payload: Vec<u8>,
    ) -> impl std::future::Future<Output = Result<(), String>> + Send {
        lock(&self.0).put(key, &payload);
        std::future::ready(Ok(()))
    }

    fn now(&self) -> Option<SimTime> {
        Some(lock(&self.0).now())
    }
}

/// The interface agent, in process.
pub struct Interface {
    backend: Arc<BusBackend<LocalLink>>,
    pub router: axum::Router,
    states: KeyExpr,
    plans: KeyExpr,
    bookings: KeyExpr,
    scans: KeyExpr,
}

fn ke(s: &str) -> KeyExpr {
    KeyExpr::new(s).unwrap_or_else(|e| panic!("key expression {s:?} of our own: {e}"))
}

impl Interface {
    /// Starts it as the interface agent starts: the config's web settings, the building's
    /// places and floors, the robots' plans from the kbase.
    pub fn start(
        rt: &tokio::runtime::Runtime,
        sys: &Shared,
        cfg: &umr_config::SystemConfig,
        building: &umr_map::Building,
    ) -> anyhow::Result<Interface> {
        let ic = umr_interface::agent::InterfaceConfig::from_system(cfg)?;
        let backend = BusBackend::new(
            LocalLink(sys.clone()),
            umr_interface::building::locations(building),
            umr_interface::building::floor_maps(building),
            ic.request_timeout,
        );
        rt.block_on(backend.load_plans());
        let app = umr_interface::http::App::new(
            backend.clone(),
            umr_interface::http::WebConfig {
                onboard_urls: ic.onboard_urls,
                zone: ic.zone,
                secure_cookies: ic.secure_cookies,
            },
        );
        Ok(Interface {
            backend,
            router: umr_interface::http::router(app),
            states: ke(FOLLOWED[0]),
            plans: ke(FOLLOWED[1]),
            bookings: ke(FOLLOWED[2]),
            scans: ke(FOLLOWED[3]),
        })
    }

    /// A sample on one of [`FOLLOWED`].
    pub fn on_sample(&self, rt: &tokio::runtime::Runtime, key: &str, payload: &[u8]) {
        let Ok(k) = KeyExpr::new(key) else { return };
        if k.intersects(&self.states) {
            if let Ok(st) = umr_msgs::decode::<RobotState>(key, payload) {
                self.backend.on_state(st);
            }
        } else if k.intersects(&self.plans) {
            if let Ok(p) = umr_msgs::decode::<RobotPlan>(key, payload) {
                self.backend.on_plan(p);
            }
        } else if k.intersects(&self.bookings) {
            if let Ok(ev) = umr_msgs::decode::<BookingEvent>(key, payload) {
                rt.block_on(self.backend.on_booking_event(&ev));
            }
        } else if k.intersects(&self.scans) {
            self.backend.on_scan(key, payload);
        }
    }

    /// A token of [`FOLLOWED_LIVE`] appeared or vanished.
    pub fn on_liveliness(&self, token: &str, alive: bool) {
        if !alive {
            self.backend.on_robot_manager_gone(token);
        }
    }
}

/// One user with the Monitor page open in process: logs in and opens `/api/events`, reads what
/// it brought after each step, and opens it again (logging in again) when it breaks, as the
/// page's `EventSource` does.
pub struct Follower {
    pub user: String,
    client: Client,
    body: Option<axum::body::Body>,
    parser: SseParser,
    pending: Vec<u8>,
    /// Not before then is a broken feed opened again (the page waits too).
    retry_at: SimTime,
}

/// How long a page waits before it opens a broken feed again, simulated seconds.
const REOPEN_AFTER_S: f64 = 3.0;

impl Follower {
    pub fn new(user: &str, router: Option<axum::Router>) -> Follower {
        Follower {
            user: user.to_string(),
            client: Client::on(Web::Local(router)),
            body: None,
            parser: SseParser::default(),
            pending: Vec::new(),
            retry_at: SimTime(0),
        }
    }

    /// The interface was restarted or stopped: the feed's connection is gone.
    pub fn set_router(&mut self, router: Option<axum::Router>, now: SimTime, log: &mut FollowLog) {
        self.client.set_router(router);
        if self.body.take().is_some() {
            log.errors.push(format!(
                "{}: the interface went away",
                umr_msgs::timefmt::format_rfc3339(now)
            ));
        }
        self.parser = SseParser::default();
        self.pending.clear();
    }

    /// Reads everything the feed has brought by `now` into `log` (opening it first if it is
    /// closed); returns lines for the events log.
    pub fn poll(
        &mut self,
        rt: &tokio::runtime::Runtime,
        now: SimTime,
        log: &mut FollowLog,
    ) -> Vec<String> {
        let at = umr_msgs::timefmt::format_rfc3339(now);
        let mut lines = Vec::new();
        if self.body.is_none() {
            if now < self.retry_at {
                return lines;
            }
            self.retry_at = now.plus_secs(REOPEN_AFTER_S);
            match rt.block_on(self.open()) {
                Ok(body) => {
                    self.body = Some(body);
                    log.connects += 1;
                    lines.push(format!("{at} {} opens the Monitor feed", self.user));
                }
                Err(e) => {
                    lines.push(format!("{at} {}'s Monitor feed: {e}", self.user));
                    log.errors.push(format!("{at}: {e}"));
                    return lines;
                }
            }
        }
        let Some(body) = self.body.as_mut() else {
            return lines;
        };
        let pending = &mut self.pending;
        let ended: Option<String> = rt.block_on(async {
            loop {
                match body.frame().now_or_never() {
                    None => return None,
                    Some(None) => return Some("the stream ended".to_string()),
                    Some(Some(Err(e))) => return Some(e.to_string()),
                    Some(Some(Ok(f))) => {
                        if let Ok(data) = f.into_data() {
                            pending.extend_from_slice(&data);
                        }
                    }
                }
            }
        });
        let text = http::take_text(&mut self.pending);
        for (event, data) in self.parser.push(&text) {
            log.event(now, &event, &data);
        }
        if let Some(why) = ended {
            self.body = None;
            lines.push(format!("{at} {}'s Monitor feed: {why}", self.user));
            log.errors.push(format!("{at}: {why}"));
        }
        lines
    }

    async fn open(&mut self) -> anyhow::Result<axum::body::Body> {
        use tower::ServiceExt as _;
        let Web::Local(Some(router)) = self.client.web().clone() else {
            anyhow::bail!("the interface is stopped");
        };
        self.client.login(&self.user).await?;
        let token = self.client.token(&self.user).map(str::to_string);
        let req = http::local_request(
            "GET",
            "/api/events",
            token.as_deref(),
            Some("text/event-stream"),
            None,
        )?;
        let resp = router.oneshot(req).await?;
        let status = resp.status().as_u16();
        if status != 200 {
            let text = resp
                .into_body()
                .collect()
                .await
                .map(|b| b.to_bytes())
                .unwrap_or_default();
            anyhow::bail!(
                "GET /api/events: HTTP {status} {}",
                String::from_utf8_lossy(&text)
            );
        }
        Ok(resp.into_body())
    }
}
