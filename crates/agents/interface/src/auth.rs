//! Who is asking, and what they may do: sessions (bearer tokens for scripts, a cookie for the
//! pages, each with its CSRF token), the login rate limit, and the access rules — users see and
//! cancel their own bookings, an admin sees all, and only the user who booked a telepresence
//! slot drives the robot during it.
//!
//! No I/O here: time is an argument ([`Instant`], real time — security limits do not follow
//! the sim clock), randomness comes from the OS-seeded thread RNG.

use std::collections::{HashMap, VecDeque};
use std::net::IpAddr;
use std::time::{Duration, Instant};

use rand::RngCore;
use umr_msgs::{BookingStatus, RobotState, TaskSpec};

use crate::api::ApiError;
use crate::backend::{BookingRecord, User};

/// How long a session lives after its last use.
pub const SESSION_IDLE: Duration = Duration::from_secs(12 * 3600);
/// Failed logins allowed per user name and address within [`LOGIN_WINDOW`].
pub const LOGIN_FAILURES_ALLOWED: usize = 5;
pub const LOGIN_WINDOW: Duration = Duration::from_secs(300);
/// Sessions held at most (the oldest go first): bounds memory under a login flood.
pub const MAX_SESSIONS: usize = 10_000;

/// 32 random bytes, hex.
pub fn random_token() -> String {
    let mut b = [0u8; 32];
    rand::rng().fill_bytes(&mut b);
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Equality that takes the same time wherever the strings differ.
pub fn same_secret(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

/// How a request carried its session token.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Presented {
    /// `Authorization: Bearer …`: not sent by browsers on their own, so no CSRF check.
    Bearer(String),
    /// The session cookie: browsers send it on their own, so state changes need the CSRF token.
    Cookie(String),
    None,
}

pub const SESSION_COOKIE: &str = "umr_session";
pub const LOGIN_CSRF_COOKIE: &str = "umr_login_csrf";
pub const CSRF_HEADER: &str = "x-csrf-token";

/// The value of cookie `name` in a `Cookie` header.
pub fn cookie<'a>(header: &'a str, name: &str) -> Option<&'a str> {
    header.split(';').find_map(|part| {
        let (k, v) = part.trim().split_once('=')?;
        (k == name).then_some(v)
    })
}

/// Finds the token of a request: a bearer token wins over a cookie.
pub fn presented(authorization: Option<&str>, cookie_header: Option<&str>) -> Presented {
    if let Some(a) = authorization {
        if let Some(t) = a.strip_prefix("Bearer ").map(str::trim) {
            return Presented::Bearer(t.to_string());
        }
    }
    match cookie_header.and_then(|c| cookie(c, SESSION_COOKIE)) {
        Some(t) if !t.is_empty() => Presented::Cookie(t.to_string()),
        _ => Presented::None,
    }
}

#[derive(Debug, Clone)]
pub struct Session {
    pub user: User,
    pub csrf: String,
    last_used: Instant,
    created: Instant,
}

/// The live sessions, by token.
#[derive(Debug, Default)]
pub struct Sessions {
    by_token: HashMap<String, Session>,
}

impl Sessions {
    pub fn new() -> Self {
        Self::default()
    }

    /// Opens a session; returns its token.
    pub fn open(&mut self, user: User, now: Instant) -> String {
        self.by_token
            .retain(|_, s| now.duration_since(s.last_used) < SESSION_IDLE);
        if self.by_token.len() >= MAX_SESSIONS {
            if let Some(oldest) = self
                .by_token
                .iter()
                .min_by_key(|(_, s)| s.created)
                .map(|(t, _)| t.clone())
            {
                self.by_token.remove(&oldest);
            }
        }
        let token = random_token();
        self.by_token.insert(
            token.clone(),
            Session {
                user,
                csrf: random_token(),
                last_used: now,
                created: now,
            },
        );
        token
    }

    /// The session of `token`, if it is live (and marks it used).
    pub fn get(&mut self, token: &str, now: Instant) -> Option<Session> {
        let s = self.by_token.get_mut(token)?;
        if now.duration_since(s.last_used) >= SESSION_IDLE {
            self.by_token.remove(token);
            return None;
        }
        s.last_used = now;
        Some(s.clone())
    }

    /// Whether `token`'s session is live, without counting this as a use.
    pub fn is_open(&self, token: &str, now: Instant) -> bool {
        self.by_token
            .get(token)
            .is_some_and(|s| now.duration_since(s.last_used) < SESSION_IDLE)
    }

    pub fn close(&mut self, token: &str) -> bool {
        self.by_token.remove(token).is_some()
    }

    pub fn len(&self) -> usize {
        self.by_token.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_token.is_empty()
    }
}

/// Whether a state-changing request carries the right CSRF token (only asked of cookie
/// sessions; `sent` is the `X-CSRF-Token` header or the form's `csrf` field).
pub fn check_csrf(
    presented: &Presented,
    session: &Session,
    sent: Option<&str>,
) -> Result<(), ApiError> {
    match presented {
        Presented::Cookie(_) => match sent {
            Some(t) if same_secret(t, &session.csrf) => Ok(()),
            Some(_) => Err(ApiError::forbidden(
                "the CSRF token does not match this session",
            )),
            None => Err(ApiError::forbidden(
                "a CSRF token is required (X-CSRF-Token header or csrf form field)",
            )),
        },
        Presented::Bearer(_) | Presented::None => Ok(()),
    }
}

/// Counts failed logins per (user name, address) and refuses more than
/// [`LOGIN_FAILURES_ALLOWED`] within [`LOGIN_WINDOW`].
#[derive(Debug, Default)]
pub struct LoginLimiter {
    failures: HashMap<(String, IpAddr), VecDeque<Instant>>,
}

impl LoginLimiter {
    pub fn new() -> Self {
        Self::default()
    }

    /// `Err(wait)` when this user and address must wait before trying again.
    pub fn check(&mut self, user: &str, ip: IpAddr, now: Instant) -> Result<(), Duration> {
        let key = (user.to_string(), ip);
        let Some(q) = self.failures.get_mut(&key) else {
            return Ok(());
        };
        while q
            .front()
            .is_some_and(|t| now.duration_since(*t) >= LOGIN_WINDOW)
        {
            q.pop_front();
        }
        if q.len() >= LOGIN_FAILURES_ALLOWED {
            let oldest = *q.front().expect("non-empty");
            return Err(LOGIN_WINDOW.saturating_sub(now.duration_since(oldest)));
        }
        if q.is_empty() {
            self.failures.remove(&key);
        }
        Ok(())
    }

    pub fn failed(&mut self, user: &str, ip: IpAddr, now: Instant) {
        if self.failures.len() > 100_000 {
            self.failures.retain(|_, q| {
                q.back()
                    .is_some_and(|t| now.duration_since(*t) < LOGIN_WINDOW)
            });
        }
        self.failures
            .entry((user.to_string(), ip))
            .or_default()
            .push_back(now);
    }

    pub fn succeeded(&mut self, user: &str, ip: IpAddr) {
        self.failures.remove(&(user.to_string(), ip));
    }
}

/// Users see their own bookings; an admin sees all.
pub fn may_see(user: &User, b: &BookingRecord) -> bool {
    user.admin || b.user == user.name
}

/// Whether `user` may cancel `b`: 403 for someone else's, 409 when it is already over.
pub fn may_cancel(user: &User, b: &BookingRecord) -> Result<(), ApiError> {
    if !may_see(user, b) {
        return Err(ApiError::forbidden(format!(
            "booking {} is not yours to cancel",
            b.id
        )));
    }
    if b.status.is_final() {
        return Err(ApiError::conflict(format!(
            "booking {} is already over ({})",
            b.id,
            status_name(b.status)
        )));
    }
    Ok(())
}

pub fn status_name(s: BookingStatus) -> &'static str {
    match s {
        BookingStatus::Requested => "requested",
        BookingStatus::Scheduled => "scheduled",
        BookingStatus::Executing => "executing",
        BookingStatus::Completed => "completed",
        BookingStatus::Failed => "failed",
        BookingStatus::Cancelled => "cancelled",
        BookingStatus::Aborted => "aborted",
    }
}

/// Whether `user` drives robot `state` now: the robot must be carrying out a telepresence
/// booking (`current`, the booking its state names) made by this very user. Nobody else —
/// an admin neither — drives during someone's slot.
pub fn may_drive(
    user: &User,
    state: &RobotState,
    current: Option<&BookingRecord>,
) -> Result<(), ApiError> {
    let refuse = |why: String| Err(ApiError::forbidden(why));
    let Some(b) = current.filter(|b| Some(b.id) == state.booking_id) else {
        return refuse(format!("{} is not in a telepresence slot", state.robot));
    };
    if !matches!(b.spec, TaskSpec::Telepresence { .. }) {
        return refuse(format!(
            "{} is carrying out booking {}, which is not a telepresence slot",
            state.robot, b.id
        ));
    }
    if b.user != user.name {
        return refuse(format!(
            "{} is in a telepresence slot booked by someone else",
            state.robot
        ));
    }
    if b.status != BookingStatus::Executing {
        return refuse(format!(
            "your telepresence booking {} is {}, not under way",
            b.id,
            status_name(b.status)
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use umr_msgs::{Pose, RobotStatus, SimTime, TimeRequest};

    fn user(n: &str, admin: bool) -> User {
        User {
            name: n.into(),
            admin,
        }
    }

    fn booking(id: u64, owner: &str, spec: TaskSpec, status: BookingStatus) -> BookingRecord {
        BookingRecord {
            id,
            user: owner.into(),
            spec,
            when: TimeRequest::Asap,
            status,
            robot: Some("cobot2".into()),
            scheduled_start: None,
            scheduled_end: None,
            actual_start: None,
            actual_end: None,
            outcome: None,
        }
    }

    fn tele() -> TaskSpec {
        TaskSpec::Telepresence {
            room: "7705".into(),
            duration_s: 600,
        }
    }

    fn robot(booking_id: Option<u64>) -> RobotState {
        RobotState {
            robot: "cobot2".into(),
            stamp: SimTime(0),
            floor: 7,
            pose: Pose::default(),
            battery: 1.0,
            status: RobotStatus::Executing,
            booking_id,
            step: None,
            progress: None,
            path: vec![],
        }
    }

    #[test]
    fn tokens_are_random_hex() {
        let (a, b) = (random_token(), random_token());
        assert_eq!(a.len(), 64);
        assert_ne!(a, b);
        assert!(a.bytes().all(|c| c.is_ascii_hexdigit()));
    }

    #[test]
    fn bearer_wins_over_cookie() {
        assert_eq!(
            presented(Some("Bearer abc"), Some("umr_session=def")),
            Presented::Bearer("abc".into())
        );
        assert_eq!(
            presented(None, Some("x=1; umr_session=def; y=2")),
            Presented::Cookie("def".into())
        );
        assert_eq!(presented(Some("Basic xyz"), None), Presented::None);
        assert_eq!(presented(None, Some("umr_session=")), Presented::None);
    }

    #[test]
    fn sessions_expire_when_idle() {
        let t0 = Instant::now();
        let mut s = Sessions::new();
        let tok = s.open(user("alice", false), t0);
        assert_eq!(
            s.get(&tok, t0 + Duration::from_secs(60)).unwrap().user.name,
            "alice"
        );
        assert!(s.get("nope", t0).is_none());
        assert!(s
            .get(&tok, t0 + Duration::from_secs(60) + SESSION_IDLE)
            .is_none());
        assert!(s.is_empty());
    }

    #[test]
    fn csrf_is_asked_of_cookie_sessions_only() {
        let mut s = Sessions::new();
        let now = Instant::now();
        let tok = s.open(user("alice", false), now);
        let sess = s.get(&tok, now).unwrap();
        let cookie = Presented::Cookie(tok.clone());
        assert!(check_csrf(&cookie, &sess, Some(&sess.csrf)).is_ok());
        assert_eq!(check_csrf(&cookie, &sess, None).unwrap_err().status, 403);
        assert_eq!(
            check_csrf(&cookie, &sess, Some("forged"))
                .unwrap_err()
                .status,
            403
        );
        assert!(check_csrf(&Presented::Bearer(tok), &sess, None).is_ok());
    }

    #[test]
    fn login_limit_per_user_and_address() {
        let mut l = LoginLimiter::new();
        let ip: IpAddr = "127.0.0.1".parse().unwrap();
        let other: IpAddr = "10.0.0.2".parse().unwrap();
        let t0 = Instant::now();
        for i in 0..LOGIN_FAILURES_ALLOWED {
            assert!(l.check("alice", ip, t0).is_ok(), "attempt {i}");
            l.failed("alice", ip, t0);
        }
        let wait = l
            .check("alice", ip, t0 + Duration::from_secs(10))
            .unwrap_err();
        assert_eq!(wait, LOGIN_WINDOW - Duration::from_secs(10));
        assert!(l.check("bob", ip, t0).is_ok());
        assert!(l.check("alice", other, t0).is_ok());
        assert!(l.check("alice", ip, t0 + LOGIN_WINDOW).is_ok());
        l.failed("alice", ip, t0);
        l.succeeded("alice", ip);
        assert!(l.check("alice", ip, t0).is_ok());
    }

    #[test]
    fn own_bookings_only_admin_all() {
        let b = booking(1, "alice", tele(), BookingStatus::Scheduled);
        assert!(may_see(&user("alice", false), &b));
        assert!(!may_see(&user("bob", false), &b));
        assert!(may_see(&user("root", true), &b));
        assert_eq!(may_cancel(&user("bob", false), &b).unwrap_err().status, 403);
        assert!(may_cancel(&user("root", true), &b).is_ok());
        let done = booking(2, "alice", tele(), BookingStatus::Completed);
        assert_eq!(
            may_cancel(&user("alice", false), &done).unwrap_err().status,
            409
        );
    }

    #[test]
    fn only_the_slot_owner_drives_during_the_slot() {
        let b = booking(5, "alice", tele(), BookingStatus::Executing);
        let r = robot(Some(5));
        assert!(may_drive(&user("alice", false), &r, Some(&b)).is_ok());
        assert!(may_drive(&user("bob", false), &r, Some(&b)).is_err());
        assert!(may_drive(&user("root", true), &r, Some(&b)).is_err());
        // the robot is on another booking
        assert!(may_drive(&user("alice", false), &robot(Some(6)), Some(&b)).is_err());
        assert!(may_drive(&user("alice", false), &robot(None), None).is_err());
        // not telepresence, or not under way
        let t = booking(
            5,
            "alice",
            TaskSpec::GoToRoom {
                room: "7705".into(),
            },
            BookingStatus::Executing,
        );
        assert!(may_drive(&user("alice", false), &r, Some(&t)).is_err());
        let s = booking(5, "alice", tele(), BookingStatus::Scheduled);
        assert!(may_drive(&user("alice", false), &r, Some(&s)).is_err());
    }
}
