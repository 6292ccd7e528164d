//! The product's [`Backend`]: the rest of the system over the bus.
//!
//! - bookings: `get`s to the scheduling agent (`umr/scheduling/{quote,book,cancel}`) and to the
//!   kbase (`umr/kbase/bookings/{list,get}`, `umr/kbase/users/authenticate`);
//! - robots: subscriptions to `umr/robot/*/state` and `umr/schedule/*` fill a [`Fleet`], the
//!   depth scans (`umr/robot/*/scan`) give the telepresence map its obstacles, and the robot
//!   managers' liveliness tokens (`umr/alive/robot-manager/*`) mark a vanished robot offline;
//! - booking changes: `umr/booking/event` (each one re-read from the kbase, which holds the
//!   actual times);
//! - telepresence: `put` of a `TeleopRequest` (command and user) on `umr/robot/{id}/teleop`,
//!   `get` on `umr/robot/{id}/camera`;
//! - time: `umr/clock`, followed with [`FollowedClock`] (the wall clock until the first tick).
//!
//! An agent that does not answer within the timeout is [`BackendError::Unavailable`] with the
//! key and what to check; an answer of the wrong shape is [`BackendError::Internal`] naming it.

use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::de::DeserializeOwned;
use serde::Serialize;
use tokio::sync::broadcast;
use tracing::{debug, warn};
use umr_agent::clock::FollowedClock;
use umr_bus::{CongestionControl, SampleKind, Session};
use umr_msgs::kbase::{self as kb, KbaseErrorKind, KbaseReply};
use umr_msgs::{
    keys, BookingEvent, BookingRequest, CameraImage, CameraRequest, CancelRefusal, CancelReply,
    CancelRequest, ClockTick, FailureReason, QuoteReply, RobotPlan, RobotState, Scan, SimTime,
    Teleop, TeleopRequest, Validate,
};
use umr_runtime::typed::subscribe;

use crate::backend::{
    Backend, BackendError, BackendResult, BookingRecord, FloorMap, LiveEvent, LocationInfo,
    RobotView, User,
};
use crate::fleet::Fleet;

/// The liveliness tokens of the robot managers, one per robot.
pub const ROBOT_MANAGERS_ALIVE: &str = keys::ALL_ROBOT_MANAGERS_ALIVE;

/// How a failure reason reads on View Bookings.
pub fn reason_text(r: &FailureReason) -> &'static str {
    match r {
        FailureReason::BlockedPath => "blocked path",
        FailureReason::LowBattery => "low battery",
        FailureReason::NoResponse => "no response",
        FailureReason::CancelledByUser => "cancelled by the user",
        FailureReason::Aborted => "aborted",
        FailureReason::RobotOffline => "robot offline",
        FailureReason::Refused => "refused by the robot",
    }
}

/// The outcome text of a failure: the reason, then the detail (`blocked path: near 7010`). A
/// detail that already says the reason is shown alone, so a cancel reads "cancelled by the
/// user", not "cancelled by the user: cancelled by the user", and an administrator's cancel
/// reads "cancelled by the administrator admin".
pub fn outcome_of(reason: Option<&FailureReason>, detail: Option<&str>) -> Option<String> {
    let detail = detail.map(str::trim).filter(|d| !d.is_empty());
    match (reason, detail) {
        (Some(r), Some(d)) => {
            let says_it = d.to_lowercase().starts_with(reason_text(r))
                || (*r == FailureReason::CancelledByUser
                    && d.to_lowercase().starts_with("cancelled"));
            Some(if says_it {
                d.to_string()
            } else {
                format!("{}: {d}", reason_text(r))
            })
        }
        (Some(r), None) => Some(reason_text(r).to_string()),
        (None, Some(d)) => Some(d.to_string()),
        (None, None) => None,
    }
}

/// The web's view of a stored booking.
pub fn record_from_kbase(b: kb::Booking) -> BookingRecord {
    let outcome = outcome_of(b.failure_reason.as_ref(), b.failure_detail.as_deref());
    BookingRecord {
        id: b.id,
        user: b.user,
        spec: b.spec,
        when: b.when,
        status: b.status,
        robot: b.robot,
        scheduled_start: b.planned_start,
        scheduled_end: b.planned_end,
        actual_start: b.actual_start,
        actual_end: b.actual_end,
        outcome,
    }
}

/// A kbase refusal as a backend error.
fn kbase_error(key: &str, e: kb::KbaseError) -> BackendError {
    match e.kind {
        KbaseErrorKind::NotFound => BackendError::NotFound(e.detail),
        KbaseErrorKind::Conflict => BackendError::Refused(e.detail),
        KbaseErrorKind::Storage => {
            BackendError::Unavailable(format!("{key}: the kbase could not answer: {}", e.detail))
        }
        KbaseErrorKind::BadRequest => {
            BackendError::Internal(format!("{key} refused our request: {}", e.detail))
        }
    }
}

/// The scheduler's answer to a cancel as a result.
pub fn cancel_result(reply: CancelReply) -> BackendResult<()> {
    match reply {
        CancelReply::Cancelled { .. } => Ok(()),
        CancelReply::Refused { error, kind } => Err(match kind {
            CancelRefusal::NotFound => BackendError::NotFound(error),
            // The web layer already checked ownership; the scheduler saying no is a refusal.
            CancelRefusal::Forbidden | CancelRefusal::AlreadyOver => BackendError::Refused(error),
            CancelRefusal::Unavailable => BackendError::Unavailable(error),
        }),
    }
}

struct Live {
    clock: FollowedClock,
    fleet: Fleet,
}

/// How the backend reaches the other agents: a bus [`Session`], or, in a scenario's in-process
/// run, the in-memory bus that the scenario runner feeds.
pub trait Link: Send + Sync + 'static {
    /// The first reply to a `get` on `key`: `Ok(Ok(payload))`, `Ok(Err(payload))` for an error
    /// reply, `Err(why)` when nothing answered within `timeout`.
    fn get(
        &self,
        key: &str,
        payload: Vec<u8>,
        timeout: Duration,
    ) -> impl Future<Output = Result<Result<Vec<u8>, Vec<u8>>, String>> + Send;
    /// Publishes `payload` on `key` (reliably: it waits rather than drops).
    fn put(&self, key: &str, payload: Vec<u8>) -> impl Future<Output = Result<(), String>> + Send;
    /// The sim time now, where the link knows it exactly (in process); `None` follows the
    /// clock's ticks.
    fn now(&self) -> Option<SimTime> {
        None
    }
}

impl Link for Session {
    async fn get(
        &self,
        key: &str,
        payload: Vec<u8>,
        timeout: Duration,
    ) -> Result<Result<Vec<u8>, Vec<u8>>, String> {
        let replies = Session::get(self, key)
            .payload(payload)
            .timeout(timeout)
            .await
            .map_err(|e| e.to_string())?;
        let reply = replies
            .recv_async()
            .await
            .map_err(|_| format!("nothing within {} ms", timeout.as_millis()))?;
        Ok(match reply.into_result() {
            Ok(sample) => Ok(sample.payload().to_vec()),
            Err(e) => Err(e.payload().to_vec()),
        })
    }

    async fn put(&self, key: &str, payload: Vec<u8>) -> Result<(), String> {
        Session::put(self, key, payload)
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| e.to_string())
    }
}

/// The backend: requests over its [`Link`], and what the robots and bookings publish, fed to
/// its `on_*` methods (by [`BusBackend::start`]'s subscriptions on a bus session).
pub struct BusBackend<L: Link = Session> {
    link: L,
    live: Mutex<Live>,
    events: broadcast::Sender<LiveEvent>,
    locations: Vec<LocationInfo>,
    floors: Vec<FloorMap>,
    timeout: Duration,
    tasks: Mutex<Vec<tokio::task::JoinHandle<()>>>,
}

impl<L: Link> Drop for BusBackend<L> {
    fn drop(&mut self) {
        for t in self
            .tasks
            .get_mut()
            .unwrap_or_else(|e| e.into_inner())
            .drain(..)
        {
            t.abort();
        }
    }
}

/// Follows one stream in its own task holding only a weak reference to the backend, so that
/// dropping the backend ends it (and `Drop` aborts it at once): `|me, sample| step`.
macro_rules! follow {
    ($me:expr, $stream:expr, |$backend:ident, $sample:ident| $step:expr) => {{
        let w = Arc::downgrade($me);
        let stream = $stream;
        tokio::spawn(async move {
            while let Ok($sample) = stream.recv_async().await {
                let Some($backend) = w.upgrade() else { return };
                $step;
            }
        })
    }};
}

impl BusBackend<Session> {
    /// Declares the subscriptions and starts following them. `timeout` bounds every request
    /// to another agent.
    pub async fn start(
        session: Session,
        locations: Vec<LocationInfo>,
        floors: Vec<FloorMap>,
        timeout: Duration,
    ) -> Result<Arc<BusBackend>, umr_bus::BusError> {
        let clock = subscribe::<ClockTick>(&session, keys::CLOCK).await?;
        let states = subscribe::<RobotState>(&session, keys::ALL_ROBOT_STATES).await?;
        let plans = subscribe::<RobotPlan>(&session, keys::ALL_SCHEDULES).await?;
        // Depth scans, for the obstacles on the telepresence map: only the latest matters.
        let scans = session.declare_subscriber(ALL_SCANS).capacity(8).await?;
        let bookings = subscribe::<BookingEvent>(&session, keys::BOOKING_EVENTS).await?;
        let alive = session
            .liveliness()
            .declare_subscriber(ROBOT_MANAGERS_ALIVE)
            .await?;
        let me = BusBackend::new(session, locations, floors, timeout);
        let tasks = vec![
            follow!(&me, clock, |me, s| me.on_clock(&s.msg)),
            follow!(&me, states, |me, s| me.on_state(s.msg)),
            follow!(&me, plans, |me, s| me.on_plan(s.msg)),
            follow!(&me, alive, |me, s| if s.kind() == SampleKind::Delete {
                me.on_robot_manager_gone(s.key_expr().as_str());
            }),
            follow!(&me, bookings, |me, s| me.on_booking_event(&s.msg).await),
            follow!(&me, scans, |me, s| me
                .on_scan(s.key_expr().as_str(), s.payload())),
        ];
        *me.tasks.lock().unwrap_or_else(|e| e.into_inner()) = tasks;
        me.load_plans().await;
        Ok(me)
    }
}

/// The depth scans of every robot.
pub const ALL_SCANS: &str = keys::ALL_ROBOT_SCANS;

impl<L: Link> BusBackend<L> {
    /// A backend on `link` that knows no robot yet: feed it with the `on_*` methods (and
    /// [`BusBackend::load_plans`]).
    pub fn new(
        link: L,
        locations: Vec<LocationInfo>,
        floors: Vec<FloorMap>,
        timeout: Duration,
    ) -> Arc<BusBackend<L>> {
        Arc::new(BusBackend {
            link,
            live: Mutex::new(Live {
                clock: FollowedClock::new(),
                fleet: Fleet::new(),
            }),
            events: broadcast::channel(1024).0,
            locations,
            floors,
            timeout,
            tasks: Mutex::new(Vec::new()),
        })
    }

    /// The robots' plans as they stand, from the kbase, so the monitor shows them before the
    /// next change.
    pub async fn load_plans(&self) {
        match self
            .kbase::<_, Vec<RobotPlan>>(kb::SCHEDULE_LIST, &kb::Empty {})
            .await
        {
            Ok(plans) => {
                let mut live = self.live();
                for p in plans {
                    live.fleet.apply_plan(p);
                }
            }
            Err(e) => debug!("no plans from the kbase at start: {e}"),
        }
    }

    /// A tick of `umr/clock`.
    pub fn on_clock(&self, tick: &ClockTick) {
        self.live().clock.on_tick(tick, Instant::now());
    }

    /// A robot's state (`umr/robot/{id}/state`).
    pub fn on_state(&self, st: RobotState) {
        let view = self.live().fleet.apply_state(st).cloned();
        if let Some(v) = view {
            let _ = self.events.send(LiveEvent::Robot(Box::new(v)));
        }
    }

    /// A robot's plan (`umr/schedule/{id}`).
    pub fn on_plan(&self, plan: RobotPlan) {
        let view = self.live().fleet.apply_plan(plan).cloned();
        if let Some(v) = view {
            let _ = self.events.send(LiveEvent::Robot(Box::new(v)));
        }
    }

    /// A robot manager's liveliness token (`umr/alive/robot-manager/{id}`) vanished.
    pub fn on_robot_manager_gone(&self, token: &str) {
        let Some(id) = keys::robot_manager_alive_of(token) else {
            return;
        };
        let view = self.live().fleet.mark_offline(id).cloned();
        if let Some(v) = view {
            warn!(robot = %id, "the robot manager is gone; showing it offline");
            let _ = self.events.send(LiveEvent::Robot(Box::new(v)));
        }
    }

    /// A booking changed (`umr/booking/event`): the event says what changed; the kbase has the
    /// whole record (actual times).
    pub async fn on_booking_event(&self, ev: &BookingEvent) {
        let id = ev.booking_id;
        match self.booking(id).await {
            Ok(Some(b)) => {
                let _ = self.events.send(LiveEvent::Booking(Box::new(b)));
            }
            Ok(None) => debug!(booking = id, "event for an unknown booking"),
            Err(e) => warn!(booking = id, "cannot read the changed booking: {e}"),
        }
    }

    /// A depth scan, on `umr/robot/{id}/scan`.
    pub fn on_scan(&self, key: &str, payload: &[u8]) {
        let Some(robot) = keys::robot_scan_of(key) else {
            return;
        };
        match umr_msgs::decode::<Scan>(key, payload) {
            Ok(scan) => self.live().fleet.apply_scan(robot, &scan),
            Err(e) => debug!("{e}"),
        }
    }

    fn live(&self) -> std::sync::MutexGuard<'_, Live> {
        self.live.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// One request/reply: the first reply to a `get` on `key`, decoded as `Rep`.
    async fn ask<Req: Serialize, Rep: DeserializeOwned + Validate>(
        &self,
        key: &str,
        body: &Req,
        agent: &str,
    ) -> BackendResult<Rep> {
        let reply = self
            .link
            .get(key, umr_msgs::encode(body), self.timeout)
            .await
            .map_err(|why| {
                BackendError::Unavailable(format!(
                    "{agent} did not answer on {key} ({why}); is the {agent} agent running?"
                ))
            })?;
        match reply {
            Ok(payload) => umr_msgs::decode::<Rep>(key, &payload)
                .map_err(|e| BackendError::Internal(e.to_string())),
            Err(e) => Err(BackendError::Internal(format!(
                "{key} answered with an error: {}",
                String::from_utf8_lossy(&e)
            ))),
        }
    }

    async fn kbase<Req: Serialize, Rep: DeserializeOwned>(
        &self,
        suffix: &str,
        body: &Req,
    ) -> BackendResult<Rep> {
        let key = keys::kbase(suffix);
        let reply: KbaseReply<Rep> = self.ask(&key, body, "kbase").await?;
        reply.into_result().map_err(|e| kbase_error(&key, e))
    }
}

impl<L: Link> Backend for BusBackend<L> {
    fn now(&self) -> SimTime {
        if let Some(t) = self.link.now() {
            return t;
        }
        self.live()
            .clock
            .now(Instant::now())
            .unwrap_or_else(umr_runtime::wall_now)
    }

    async fn authenticate(&self, username: &str, password: &str) -> BackendResult<Option<User>> {
        let req = kb::Authenticate {
            name: username.to_string(),
            password: password.to_string(),
        };
        match self
            .kbase::<_, kb::AuthReply>(kb::USERS_AUTHENTICATE, &req)
            .await?
        {
            kb::AuthReply::Accepted { name, admin } => Ok(Some(User { name, admin })),
            kb::AuthReply::Refused => Ok(None),
        }
    }

    async fn quote(&self, req: BookingRequest) -> BackendResult<QuoteReply> {
        self.ask(keys::SCHEDULING_QUOTE, &req, "scheduling").await
    }

    async fn book(&self, req: BookingRequest) -> BackendResult<QuoteReply> {
        self.ask(keys::SCHEDULING_BOOK, &req, "scheduling").await
    }

    async fn cancel(&self, req: CancelRequest) -> BackendResult<()> {
        cancel_result(
            self.ask(keys::SCHEDULING_CANCEL, &req, "scheduling")
                .await?,
        )
    }

    async fn bookings(&self, user: Option<&str>) -> BackendResult<Vec<BookingRecord>> {
        let req = kb::ListBookings {
            user: user.map(str::to_string),
            filter: kb::BookingFilter::All,
            limit: None,
        };
        let list: Vec<kb::Booking> = self.kbase(kb::BOOKINGS_LIST, &req).await?;
        Ok(list.into_iter().map(record_from_kbase).collect())
    }

    async fn booking(&self, id: u64) -> BackendResult<Option<BookingRecord>> {
        let req = kb::GetBooking { booking_id: id };
        match self
            .kbase::<_, kb::BookingRecord>(kb::BOOKINGS_GET, &req)
            .await
        {
            Ok(r) => Ok(Some(record_from_kbase(r.booking))),
            Err(BackendError::NotFound(_)) => Ok(None),
            Err(e) => Err(e),
        }
    }

    fn robots(&self) -> Vec<RobotView> {
        self.live().fleet.all()
    }

    fn obstacles(&self, robot: &str) -> Option<crate::fleet::Obstacles> {
        self.live().fleet.obstacles(robot).cloned()
    }

    fn events(&self) -> broadcast::Receiver<LiveEvent> {
        self.events.subscribe()
    }

    fn locations(&self) -> Vec<LocationInfo> {
        self.locations.clone()
    }

    fn floors(&self) -> Vec<FloorMap> {
        self.floors.clone()
    }

    async fn camera(&self, robot: &str, req: CameraRequest) -> BackendResult<CameraImage> {
        if !keys::valid_id(robot) {
            return Err(BackendError::NotFound(format!("no robot {robot:?}")));
        }
        self.ask(&keys::robot_camera(robot), &req, "sim").await
    }

    async fn teleop(&self, robot: &str, user: &str, cmd: Teleop) -> BackendResult<()> {
        if !keys::valid_id(robot) {
            return Err(BackendError::NotFound(format!("no robot {robot:?}")));
        }
        self.link
            .put(
                &keys::robot_teleop(robot),
                umr_msgs::encode(&TeleopRequest {
                    user: user.to_string(),
                    command: cmd,
                }),
            )
            .await
            .map_err(|e| BackendError::Unavailable(format!("cannot send to {robot}: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use umr_msgs::{BookingStatus, TaskSpec, TimeRequest};

    fn booking(reason: Option<FailureReason>, detail: Option<&str>) -> kb::Booking {
        kb::Booking {
            id: 4,
            user: "alice".into(),
            spec: TaskSpec::GoToRoom {
                room: "7005".into(),
            },
            when: TimeRequest::Asap,
            window_start: SimTime(0),
            window_end: SimTime(10),
            status: BookingStatus::Failed,
            robot: Some("cobot2".into()),
            planned_start: Some(SimTime(1)),
            planned_end: Some(SimTime(2)),
            actual_start: Some(SimTime(3)),
            actual_end: Some(SimTime(4)),
            failure_reason: reason,
            failure_detail: detail.map(str::to_string),
            distance_m: None,
            created: SimTime(0),
            updated: SimTime(4),
        }
    }

    #[test]
    fn stored_bookings_keep_planned_and_actual_times_and_say_what_stopped_them() {
        let r = record_from_kbase(booking(Some(FailureReason::LowBattery), None));
        assert_eq!(r.outcome.as_deref(), Some("low battery"));
        assert_eq!(
            (r.scheduled_start, r.actual_end),
            (Some(SimTime(1)), Some(SimTime(4)))
        );
        let r = record_from_kbase(booking(Some(FailureReason::BlockedPath), Some("near 7010")));
        assert_eq!(r.outcome.as_deref(), Some("blocked path: near 7010"));
        assert_eq!(record_from_kbase(booking(None, None)).outcome, None);
    }

    #[test]
    fn an_outcome_does_not_say_its_reason_twice() {
        let cancelled = |detail| {
            let mut b = booking(Some(FailureReason::CancelledByUser), Some(detail));
            b.status = BookingStatus::Cancelled;
            record_from_kbase(b).outcome
        };
        // What the scheduling agent stores for a user's cancel and an administrator's.
        assert_eq!(
            cancelled("cancelled by the user").as_deref(),
            Some("cancelled by the user")
        );
        assert_eq!(
            cancelled("Cancelled by the administrator admin").as_deref(),
            Some("Cancelled by the administrator admin")
        );
        // A detail that adds something keeps the reason in front.
        assert_eq!(
            cancelled("while it was driving").as_deref(),
            Some("cancelled by the user: while it was driving")
        );
        let r = record_from_kbase(booking(
            Some(FailureReason::LowBattery),
            Some("low battery at 12%"),
        ));
        assert_eq!(r.outcome.as_deref(), Some("low battery at 12%"));
        let r = record_from_kbase(booking(
            Some(FailureReason::LowBattery),
            Some("battery at 14% is below the 15% reserve"),
        ));
        assert_eq!(
            r.outcome.as_deref(),
            Some("low battery: battery at 14% is below the 15% reserve")
        );
        assert_eq!(
            outcome_of(Some(&FailureReason::NoResponse), Some("  ")).as_deref(),
            Some("no response")
        );
    }

    #[test]
    fn cancel_refusals_map_to_their_status() {
        assert!(cancel_result(CancelReply::Cancelled {
            booking_id: 1,
            was_executing: true
        })
        .is_ok());
        let r = |kind| {
            cancel_result(CancelReply::Refused {
                error: "no".into(),
                kind,
            })
            .unwrap_err()
        };
        assert!(matches!(
            r(CancelRefusal::NotFound),
            BackendError::NotFound(_)
        ));
        assert!(matches!(
            r(CancelRefusal::AlreadyOver),
            BackendError::Refused(_)
        ));
        assert!(matches!(
            r(CancelRefusal::Unavailable),
            BackendError::Unavailable(_)
        ));
    }

    #[test]
    fn kbase_errors_map_to_backend_errors() {
        let e = |kind| {
            kbase_error(
                "k",
                kb::KbaseError {
                    kind,
                    detail: "d".into(),
                },
            )
        };
        assert!(matches!(
            e(KbaseErrorKind::NotFound),
            BackendError::NotFound(_)
        ));
        assert!(matches!(
            e(KbaseErrorKind::Storage),
            BackendError::Unavailable(_)
        ));
        assert!(matches!(
            e(KbaseErrorKind::BadRequest),
            BackendError::Internal(_)
        ));
        assert!(matches!(
            e(KbaseErrorKind::Conflict),
            BackendError::Refused(_)
        ));
    }
}
