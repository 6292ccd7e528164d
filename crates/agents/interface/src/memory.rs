//! A [`Backend`] held in memory, for tests of the web layer: users with argon2-hashed
//! passwords, bookings, a fleet, a clock the test sets, and a stand-in scheduler that gives
//! each task a fixed duration on the first robot free for it. It records the teleop commands
//! and cancels it receives so tests can check what the web layer sent.
//!
//! This is a test double. The product's backend is [`crate::bus_backend`], which asks the
//! real scheduling and kbase agents.

use std::collections::{BTreeMap, HashMap};
use std::sync::Mutex;

use tokio::sync::broadcast;
use umr_msgs::{
    BookingRequest, BookingStatus, CameraImage, CameraRequest, CancelRequest, QuoteReply,
    RobotPlan, RobotState, SimTime, Teleop, TeleopRequest, TimeRequest,
};

use crate::auth::same_secret;
use crate::backend::{
    Backend, BackendError, BackendResult, BookingRecord, FloorMap, LiveEvent, LocationInfo, User,
};
use crate::fleet::Fleet;

/// A valid 2×2 PNG, the camera's picture.
const CAMERA_PNG_BASE64: &str =
    "iVBORw0KGgoAAAANSUhEUgAAAAIAAAACCAIAAAD91JpzAAAAEklEQVR4nGM4YaOhUXGCAUIBACNyBSmC4Lu9AAAAAElFTkSuQmCC";

struct Account {
    salt: [u8; 16],
    hash: [u8; 32],
    admin: bool,
}

fn hash(password: &str, salt: &[u8; 16]) -> [u8; 32] {
    let mut out = [0u8; 32];
    argon2::Argon2::default()
        .hash_password_into(password.as_bytes(), salt, &mut out)
        .expect("argon2 parameters are valid");
    out
}

struct Inner {
    now: SimTime,
    accounts: HashMap<String, Account>,
    bookings: BTreeMap<u64, BookingRecord>,
    next_id: u64,
    fleet: Fleet,
    robots: Vec<String>,
    teleops: Vec<(String, TeleopRequest)>,
    cancels: Vec<CancelRequest>,
    unavailable: bool,
}

pub struct MemoryBackend {
    inner: Mutex<Inner>,
    events: broadcast::Sender<LiveEvent>,
    locations: Vec<LocationInfo>,
    floors: Vec<FloorMap>,
    /// Every task takes this long in the stand-in scheduler, seconds.
    pub task_duration_s: f64,
}

impl MemoryBackend {
    /// A backend whose stand-in scheduler books onto `robots`, starting at `now`.
    pub fn new(
        now: SimTime,
        locations: Vec<LocationInfo>,
        floors: Vec<FloorMap>,
        robots: &[&str],
    ) -> Self {
        MemoryBackend {
            inner: Mutex::new(Inner {
                now,
                accounts: HashMap::new(),
                bookings: BTreeMap::new(),
                next_id: 1,
                fleet: Fleet::new(),
                robots: robots.iter().map(|r| r.to_string()).collect(),
                teleops: Vec::new(),
                cancels: Vec::new(),
                unavailable: false,
            }),
            events: broadcast::channel(1024).0,
            locations,
            floors,
            task_duration_s: 600.0,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // A test that panicked while holding the lock already failed; go on with the data.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub fn add_user(&self, name: &str, password: &str, admin: bool) {
        let mut salt = [0u8; 16];
        rand::RngCore::fill_bytes(&mut rand::rng(), &mut salt);
        let account = Account {
            salt,
            hash: hash(password, &salt),
            admin,
        };
        self.lock().accounts.insert(name.to_string(), account);
    }

    pub fn set_now(&self, now: SimTime) {
        self.lock().now = now;
    }

    /// Makes every bus-backed call fail as if the agents were down.
    pub fn set_unavailable(&self, down: bool) {
        self.lock().unavailable = down;
    }

    /// A robot reports its state (as the robot manager would).
    pub fn push_state(&self, state: RobotState) {
        let view = self.lock().fleet.apply_state(state).cloned();
        if let Some(v) = view {
            let _ = self.events.send(LiveEvent::Robot(Box::new(v)));
        }
    }

    /// A robot's depth scan arrives (as the sim would send it).
    pub fn push_scan(&self, robot: &str, scan: &umr_msgs::Scan) {
        self.lock().fleet.apply_scan(robot, scan);
    }

    pub fn push_plan(&self, plan: RobotPlan) {
        let view = self.lock().fleet.apply_plan(plan).cloned();
        if let Some(v) = view {
            let _ = self.events.send(LiveEvent::Robot(Box::new(v)));
        }
    }

    /// Changes a booking (as execution would) and announces it.
    pub fn update_booking(&self, id: u64, f: impl FnOnce(&mut BookingRecord)) {
        let b = {
            let mut inner = self.lock();
            let Some(b) = inner.bookings.get_mut(&id) else {
                return;
            };
            f(b);
            b.clone()
        };
        let _ = self.events.send(LiveEvent::Booking(Box::new(b)));
    }

    /// Stores a booking as it is (for tests that need past ones); returns its id.
    pub fn insert_booking(&self, mut b: BookingRecord) -> u64 {
        let mut inner = self.lock();
        b.id = inner.next_id;
        inner.next_id += 1;
        let id = b.id;
        inner.bookings.insert(id, b);
        id
    }

    /// The teleop commands received, in order, by robot.
    pub fn teleops(&self) -> Vec<(String, Teleop)> {
        self.lock()
            .teleops
            .iter()
            .map(|(r, t)| (r.clone(), t.command.clone()))
            .collect()
    }

    /// The teleop requests received, with the user who sent each.
    pub fn teleop_requests(&self) -> Vec<(String, TeleopRequest)> {
        self.lock().teleops.clone()
    }

    pub fn cancels(&self) -> Vec<CancelRequest> {
        self.lock().cancels.clone()
    }

    fn check_up(&self) -> BackendResult<()> {
        if self.lock().unavailable {
            Err(BackendError::Unavailable(
                "the scheduling agent did not answer".into(),
            ))
        } else {
            Ok(())
        }
    }

    /// The earliest start ≥ `earliest` at which `robot` is free for the task duration.
    fn free_from(&self, inner: &Inner, robot: &str, earliest: SimTime) -> SimTime {
        let mut busy: Vec<(SimTime, SimTime)> = inner
            .bookings
            .values()
            .filter(|b| b.robot.as_deref() == Some(robot) && !b.status.is_final())
            .filter_map(|b| Some((b.scheduled_start?, b.scheduled_end?)))
            .collect();
        busy.sort();
        let mut t = earliest;
        for (s, e) in busy {
            if t.plus_secs(self.task_duration_s) <= s {
                break;
            }
            if e > t {
                t = e;
            }
        }
        t
    }

    fn schedule(&self, inner: &Inner, req: &BookingRequest) -> QuoteReply {
        let now = inner.now;
        let (lo, hi) = match req.when {
            TimeRequest::Asap => (now, None),
            TimeRequest::At(t) => (t, Some(t)),
            TimeRequest::Window(s, e) => (s, Some(e)),
        };
        let best = inner
            .robots
            .iter()
            .map(|r| (self.free_from(inner, r, lo.max(now)), r))
            .min();
        let Some((start, robot)) = best else {
            return QuoteReply::DoesNotFit {
                reason: "there are no robots".into(),
                conflicts: vec![],
                proposals: vec![],
            };
        };
        if hi.is_some_and(|hi| start > hi) {
            let conflicts = inner
                .bookings
                .values()
                .filter(|b| !b.status.is_final())
                .filter(|b| {
                    b.scheduled_start
                        .is_some_and(|s| s.plus_secs(-self.task_duration_s) < lo)
                        && b.scheduled_end.is_some_and(|e| e > lo)
                })
                .map(|b| b.id)
                .collect();
            let mut proposals = vec![start];
            let mut next = start;
            for _ in 0..2 {
                next = self.free_from(inner, robot, next.plus_secs(self.task_duration_s));
                proposals.push(next);
            }
            return QuoteReply::DoesNotFit {
                reason: format!(
                    "every robot is busy then; the earliest free start is {}",
                    crate::timefmt::format_hhmm(start, crate::timefmt::Zone::UTC)
                ),
                conflicts,
                proposals,
            };
        }
        QuoteReply::Fits {
            booking_id: None,
            robot: robot.clone(),
            start,
            end: start.plus_secs(self.task_duration_s),
        }
    }
}

impl Backend for MemoryBackend {
    fn now(&self) -> SimTime {
        self.lock().now
    }

    async fn authenticate(&self, username: &str, password: &str) -> BackendResult<Option<User>> {
        self.check_up()?;
        let inner = self.lock();
        let Some(acc) = inner.accounts.get(username) else {
            return Ok(None);
        };
        let h = hash(password, &acc.salt);
        // Compare as hex strings in constant time.
        let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02x}")).collect::<String>();
        Ok(same_secret(&hex(&h), &hex(&acc.hash)).then(|| User {
            name: username.to_string(),
            admin: acc.admin,
        }))
    }

    async fn quote(&self, req: BookingRequest) -> BackendResult<QuoteReply> {
        self.check_up()?;
        let inner = self.lock();
        Ok(self.schedule(&inner, &req))
    }

    async fn book(&self, req: BookingRequest) -> BackendResult<QuoteReply> {
        self.check_up()?;
        let (reply, record) = {
            let mut inner = self.lock();
            match self.schedule(&inner, &req) {
                QuoteReply::Fits {
                    robot, start, end, ..
                } => {
                    let id = inner.next_id;
                    inner.next_id += 1;
                    let record = BookingRecord {
                        id,
                        user: req.user.clone(),
                        spec: req.spec.clone(),
                        when: req.when.clone(),
                        status: BookingStatus::Scheduled,
                        robot: Some(robot.clone()),
                        scheduled_start: Some(start),
                        scheduled_end: Some(end),
                        actual_start: None,
                        actual_end: None,
                        outcome: None,
                    };
                    inner.bookings.insert(id, record.clone());
                    (
                        QuoteReply::Fits {
                            booking_id: Some(id),
                            robot,
                            start,
                            end,
                        },
                        Some(record),
                    )
                }
                other => (other, None),
            }
        };
        if let Some(r) = record {
            let _ = self.events.send(LiveEvent::Booking(Box::new(r)));
        }
        Ok(reply)
    }

    async fn cancel(&self, req: CancelRequest) -> BackendResult<()> {
        self.check_up()?;
        let b = {
            let mut inner = self.lock();
            let now = inner.now;
            inner.cancels.push(req.clone());
            let b = inner
                .bookings
                .get_mut(&req.booking_id)
                .ok_or_else(|| BackendError::NotFound(format!("no booking {}", req.booking_id)))?;
            if b.status.is_final() {
                return Err(BackendError::Refused(format!(
                    "booking {} is already over",
                    b.id
                )));
            }
            if b.status == BookingStatus::Executing {
                b.status = BookingStatus::Aborted;
                b.actual_end = Some(now);
            } else {
                b.status = BookingStatus::Cancelled;
            }
            b.outcome = Some("cancelled by the user".into());
            b.clone()
        };
        let _ = self.events.send(LiveEvent::Booking(Box::new(b)));
        Ok(())
    }

    async fn bookings(&self, user: Option<&str>) -> BackendResult<Vec<BookingRecord>> {
        self.check_up()?;
        Ok(self
            .lock()
            .bookings
            .values()
            .rev()
            .filter(|b| user.is_none_or(|u| b.user == u))
            .cloned()
            .collect())
    }

    async fn booking(&self, id: u64) -> BackendResult<Option<BookingRecord>> {
        self.check_up()?;
        Ok(self.lock().bookings.get(&id).cloned())
    }

    fn robots(&self) -> Vec<crate::backend::RobotView> {
        self.lock().fleet.all()
    }

    fn obstacles(&self, robot: &str) -> Option<crate::fleet::Obstacles> {
        self.lock().fleet.obstacles(robot).cloned()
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

    async fn camera(&self, robot: &str, _req: CameraRequest) -> BackendResult<CameraImage> {
        let inner = self.lock();
        let state = inner
            .fleet
            .get(robot)
            .ok_or_else(|| BackendError::NotFound(format!("no robot {robot}")))?;
        Ok(CameraImage {
            stamp: state.state.stamp,
            format: "png".into(),
            width: 2,
            height: 2,
            data_base64: CAMERA_PNG_BASE64.into(),
        })
    }

    async fn teleop(&self, robot: &str, user: &str, cmd: Teleop) -> BackendResult<()> {
        let req = TeleopRequest {
            user: user.to_string(),
            command: cmd,
        };
        self.lock().teleops.push((robot.to_string(), req));
        Ok(())
    }
}
