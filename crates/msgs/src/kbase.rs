//! The kbase agent's bus API: every queryable under `umr/kbase/...`, its request body and its
//! reply.
//!
//! A client `get`s `keys::kbase(SUFFIX)` with the request as JSON and receives a
//! [`KbaseReply`]: `{"ok": …}` with the reply of that query, or `{"error": {"kind", "detail"}}`.
//! A write (a booking, a status change, a plan, a leg) is answered `ok` only after it is durably
//! committed, so an `ok` is the confirmation a client may pass on to a user.
//! [`KbaseRequest`] ties each suffix to its body type: [`KbaseRequest::parse`] is what the
//! agent uses, [`KbaseRequest::suffix`] and [`KbaseRequest::body`] what a client uses.

use serde::{Deserialize, Serialize};

use crate::{
    BookingStatus, FailureReason, RobotPlan, RobotState, SimTime, TaskSpec, TimeRequest, Validate,
};

/// `bookings/create`: [`CreateBooking`] → [`Booking`].
pub const BOOKINGS_CREATE: &str = "bookings/create";
/// `bookings/update`: [`UpdateBooking`] → [`Booking`].
pub const BOOKINGS_UPDATE: &str = "bookings/update";
/// `bookings/get`: [`GetBooking`] → [`BookingRecord`].
pub const BOOKINGS_GET: &str = "bookings/get";
/// `bookings/list`: [`ListBookings`] → `Vec<Booking>`.
pub const BOOKINGS_LIST: &str = "bookings/list";
/// `schedule/set`: [`RobotPlan`] → [`Written`].
pub const SCHEDULE_SET: &str = "schedule/set";
/// `schedule/get`: [`GetPlan`] → `Option<RobotPlan>`.
pub const SCHEDULE_GET: &str = "schedule/get";
/// `schedule/list`: `{}` → `Vec<RobotPlan>` (every robot's current plan).
pub const SCHEDULE_LIST: &str = "schedule/list";
/// `states/record`: [`RobotState`] → [`StateRecorded`].
pub const STATES_RECORD: &str = "states/record";
/// `states/history`: [`StateHistory`] → `Vec<RobotState>` (oldest first).
pub const STATES_HISTORY: &str = "states/history";
/// `legs/record`: [`NavLeg`] → [`Written`].
pub const LEGS_RECORD: &str = "legs/record";
/// `legs/list`: [`ListLegs`] → `Vec<NavLeg>` (newest first).
pub const LEGS_LIST: &str = "legs/list";
/// `legs/fit`: [`FitLegs`] → `Vec<TravelFit>` (one per robot, by robot name).
pub const LEGS_FIT: &str = "legs/fit";
/// `users/authenticate`: [`Authenticate`] → [`AuthReply`].
pub const USERS_AUTHENTICATE: &str = "users/authenticate";
/// `users/list`: `{}` → `Vec<UserInfo>`.
pub const USERS_LIST: &str = "users/list";

/// Every query suffix, for documentation, dispatch tests and `umr bus` completion.
pub const ALL_QUERIES: &[&str] = &[
    BOOKINGS_CREATE,
    BOOKINGS_UPDATE,
    BOOKINGS_GET,
    BOOKINGS_LIST,
    SCHEDULE_SET,
    SCHEDULE_GET,
    SCHEDULE_LIST,
    STATES_RECORD,
    STATES_HISTORY,
    LEGS_RECORD,
    LEGS_LIST,
    LEGS_FIT,
    USERS_AUTHENTICATE,
    USERS_LIST,
];

/// The reply to every kbase query: `{"ok": T}` or `{"error": {...}}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KbaseReply<T> {
    Ok(T),
    Error(KbaseError),
}

impl<T> KbaseReply<T> {
    pub fn into_result(self) -> Result<T, KbaseError> {
        match self {
            KbaseReply::Ok(t) => Ok(t),
            KbaseReply::Error(e) => Err(e),
        }
    }
}

impl<T> Validate for KbaseReply<T> {}

/// Why a kbase query was refused.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[error("kbase {kind:?}: {detail}")]
pub struct KbaseError {
    pub kind: KbaseErrorKind,
    pub detail: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KbaseErrorKind {
    /// Unknown query, body of the wrong shape, invalid field.
    BadRequest,
    /// No such booking, user or robot.
    NotFound,
    /// The request contradicts the stored state (a finished booking changed again).
    Conflict,
    /// The store could not commit; nothing was written.
    Storage,
}

/// A booking the scheduling agent has accepted (or is about to), with its first schedule.
/// Stored with status `requested`, then `scheduled` when `schedule` is given (both in the
/// history), in one transaction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CreateBooking {
    pub user: String,
    pub spec: TaskSpec,
    pub when: TimeRequest,
    /// The window on the start time the request became.
    pub window_start: SimTime,
    pub window_end: SimTime,
    #[serde(default)]
    pub schedule: Option<Assignment>,
    /// When it was booked; the kbase's clock when absent.
    #[serde(default)]
    pub stamp: Option<SimTime>,
}

impl Validate for CreateBooking {
    fn validate(&self) -> Result<(), String> {
        if !crate::keys::valid_id(&self.user) {
            return Err(format!("user {:?} is not a valid user name", self.user));
        }
        self.spec.validate()?;
        self.when.validate()?;
        if self.window_end < self.window_start {
            return Err("window_end is before window_start".into());
        }
        if let Some(a) = &self.schedule {
            a.validate()?;
        }
        Ok(())
    }
}

/// A robot and planned start/end for a booking.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Assignment {
    pub robot: String,
    pub planned_start: SimTime,
    pub planned_end: SimTime,
}

impl Validate for Assignment {
    fn validate(&self) -> Result<(), String> {
        if !crate::keys::valid_id(&self.robot) {
            return Err(format!("robot {:?} is not a valid robot id", self.robot));
        }
        if self.planned_end < self.planned_start {
            return Err("planned_end is before planned_start".into());
        }
        Ok(())
    }
}

/// What happened to a booking. Each change is one row of its history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum BookingChange {
    /// (Re)scheduled: this robot, these planned times.
    Scheduled {
        #[serde(flatten)]
        assignment: Assignment,
    },
    /// The robot started it.
    Executing { actual_start: SimTime },
    /// Done.
    Completed {
        actual_end: SimTime,
        distance_m: f64,
    },
    /// It could not be done (blocked path, low battery, no response, robot offline, …).
    Failed {
        reason: FailureReason,
        #[serde(default)]
        detail: String,
        #[serde(default)]
        actual_end: Option<SimTime>,
        #[serde(default)]
        distance_m: Option<f64>,
    },
    /// Cancelled by its owner or an admin (aborting it if it was executing).
    Cancelled {
        #[serde(default)]
        detail: String,
        #[serde(default)]
        actual_end: Option<SimTime>,
        #[serde(default)]
        distance_m: Option<f64>,
    },
    /// Stopped by the server (a schedule that became impossible, an admin).
    Aborted {
        reason: FailureReason,
        #[serde(default)]
        detail: String,
        #[serde(default)]
        actual_end: Option<SimTime>,
        #[serde(default)]
        distance_m: Option<f64>,
    },
}

impl BookingChange {
    pub fn status(&self) -> BookingStatus {
        match self {
            BookingChange::Scheduled { .. } => BookingStatus::Scheduled,
            BookingChange::Executing { .. } => BookingStatus::Executing,
            BookingChange::Completed { .. } => BookingStatus::Completed,
            BookingChange::Failed { .. } => BookingStatus::Failed,
            BookingChange::Cancelled { .. } => BookingStatus::Cancelled,
            BookingChange::Aborted { .. } => BookingStatus::Aborted,
        }
    }
}

impl Validate for BookingChange {
    fn validate(&self) -> Result<(), String> {
        let distance = match self {
            BookingChange::Scheduled { assignment } => return assignment.validate(),
            BookingChange::Executing { .. } => None,
            BookingChange::Completed { distance_m, .. } => Some(*distance_m),
            BookingChange::Failed { distance_m, .. }
            | BookingChange::Cancelled { distance_m, .. }
            | BookingChange::Aborted { distance_m, .. } => *distance_m,
        };
        if let Some(d) = distance {
            crate::finite("distance_m", d)?;
            if d < 0.0 {
                return Err(format!("distance_m must be >= 0, got {d}"));
            }
        }
        if let BookingChange::Failed { detail, .. }
        | BookingChange::Cancelled { detail, .. }
        | BookingChange::Aborted { detail, .. } = self
        {
            if detail.chars().count() > crate::MAX_TEXT_CHARS {
                return Err(format!(
                    "detail is longer than {} characters",
                    crate::MAX_TEXT_CHARS
                ));
            }
        }
        Ok(())
    }
}

/// Body of `bookings/update`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UpdateBooking {
    pub booking_id: u64,
    /// When it happened; the kbase's clock when absent.
    #[serde(default)]
    pub stamp: Option<SimTime>,
    pub change: BookingChange,
}

impl Validate for UpdateBooking {
    fn validate(&self) -> Result<(), String> {
        self.change.validate()
    }
}

/// Body of `bookings/get`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetBooking {
    pub booking_id: u64,
}

impl Validate for GetBooking {}

/// Which bookings `bookings/list` returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BookingFilter {
    /// Not final yet (requested, scheduled, executing), soonest window first.
    Current,
    /// Final (completed, failed, cancelled, aborted), most recently changed first.
    Past,
    /// Every booking, newest first.
    #[default]
    All,
}

/// Body of `bookings/list`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ListBookings {
    /// Only this user's bookings; everyone's when absent.
    #[serde(default)]
    pub user: Option<String>,
    #[serde(default)]
    pub filter: BookingFilter,
    /// At most this many (default and cap: [`MAX_LIST`]).
    #[serde(default)]
    pub limit: Option<u32>,
}

/// The most rows one list query returns.
pub const MAX_LIST: u32 = 10_000;

impl Validate for ListBookings {}

/// A stored booking: the request, its current status and its execution record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Booking {
    pub id: u64,
    pub user: String,
    pub spec: TaskSpec,
    pub when: TimeRequest,
    pub window_start: SimTime,
    pub window_end: SimTime,
    pub status: BookingStatus,
    pub robot: Option<String>,
    pub planned_start: Option<SimTime>,
    pub planned_end: Option<SimTime>,
    pub actual_start: Option<SimTime>,
    pub actual_end: Option<SimTime>,
    /// Why it did not complete (failed, aborted; `cancelled_by_user` for a cancel).
    pub failure_reason: Option<FailureReason>,
    pub failure_detail: Option<String>,
    pub distance_m: Option<f64>,
    pub created: SimTime,
    pub updated: SimTime,
}

impl Validate for Booking {}

/// One status change of a booking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryEntry {
    pub stamp: SimTime,
    pub status: BookingStatus,
    pub robot: Option<String>,
    pub planned_start: Option<SimTime>,
    pub planned_end: Option<SimTime>,
    pub reason: Option<FailureReason>,
    pub detail: Option<String>,
}

/// Reply of `bookings/get`: the booking and every change it went through, oldest first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BookingRecord {
    pub booking: Booking,
    pub history: Vec<HistoryEntry>,
}

impl Validate for BookingRecord {}

/// Body of `schedule/get`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetPlan {
    pub robot: String,
}

impl Validate for GetPlan {}

/// Reply of writes that have nothing else to say: the row id, once committed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Written {
    pub id: u64,
}

impl Validate for Written {}

/// Reply of `states/record`: whether the state was kept (states are sampled: one per robot per
/// sampling interval, plus every status or task change).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StateRecorded {
    pub stored: bool,
}

impl Validate for StateRecorded {}

/// Body of `states/history`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StateHistory {
    pub robot: String,
    #[serde(default)]
    pub since: Option<SimTime>,
    #[serde(default)]
    pub until: Option<SimTime>,
    #[serde(default)]
    pub limit: Option<u32>,
}

impl Validate for StateHistory {}

/// One navigation leg a robot drove: the body of `legs/record`, a row of `legs/list`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NavLeg {
    pub robot: String,
    #[serde(default)]
    pub booking_id: Option<u64>,
    /// When the leg ended.
    pub stamp: SimTime,
    pub distance_m: f64,
    pub duration_s: f64,
    /// False when the leg ended blocked or cancelled (such legs are not fitted).
    pub arrived: bool,
}

impl Validate for NavLeg {
    fn validate(&self) -> Result<(), String> {
        if !crate::keys::valid_id(&self.robot) {
            return Err(format!("robot {:?} is not a valid robot id", self.robot));
        }
        crate::finite("distance_m", self.distance_m)?;
        crate::finite("duration_s", self.duration_s)?;
        if self.distance_m < 0.0 || self.duration_s < 0.0 {
            return Err("distance_m and duration_s must be >= 0".into());
        }
        Ok(())
    }
}

/// Body of `legs/list`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ListLegs {
    #[serde(default)]
    pub robot: Option<String>,
    #[serde(default)]
    pub limit: Option<u32>,
}

impl Validate for ListLegs {}

/// Body of `legs/fit`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FitLegs {
    /// Only this robot (a nominal fit when it has no legs); every robot with legs when absent.
    #[serde(default)]
    pub robot: Option<String>,
    /// The map's nominal speed, the fallback without enough history; the kbase's configured
    /// one when absent.
    #[serde(default)]
    pub nominal_speed_mps: Option<f64>,
}

impl Validate for FitLegs {
    fn validate(&self) -> Result<(), String> {
        if let Some(v) = self.nominal_speed_mps {
            crate::finite("nominal_speed_mps", v)?;
            if v <= 0.0 {
                return Err(format!("nominal_speed_mps must be positive, got {v}"));
            }
        }
        Ok(())
    }
}

/// How a travel-time model was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitMethod {
    /// Theil–Sen line through the robot's arrived legs.
    TheilSen,
    /// Too little (or unusable) history: distance / nominal speed.
    Nominal,
}

/// A robot's travel-time model, `duration_s = intercept_s + distance_m / speed_mps`, and how
/// well it explains the legs it came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TravelFit {
    pub robot: String,
    pub method: FitMethod,
    /// Fixed time per leg (starting, turning, slowing down at the goal), seconds.
    pub intercept_s: f64,
    pub speed_mps: f64,
    /// Legs recorded for the robot, and those fitted (arrived, positive distance).
    pub legs_total: u32,
    pub legs_used: u32,
    /// Fitted legs whose residual is beyond 3 robust standard deviations (people, detours).
    pub outliers: u32,
    /// Median |predicted − actual| over the fitted legs, seconds.
    pub median_abs_error_s: f64,
    /// Root mean square error over the fitted legs without the outliers, seconds.
    pub inlier_rmse_s: f64,
    /// Median |error| of the nominal model over the same legs, for comparison.
    pub nominal_median_abs_error_s: f64,
    /// Why the nominal model is used, when it is.
    #[serde(default)]
    pub note: Option<String>,
}

impl TravelFit {
    /// Predicted travel time over `distance_m` metres, seconds (never negative).
    pub fn duration_s(&self, distance_m: f64) -> f64 {
        (self.intercept_s + distance_m / self.speed_mps).max(0.0)
    }
}

impl Validate for TravelFit {}

/// Body of `users/authenticate`.
#[derive(Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Authenticate {
    pub name: String,
    pub password: String,
}

impl std::fmt::Debug for Authenticate {
    // Never print a password into a log.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Authenticate")
            .field("name", &self.name)
            .field("password", &"<redacted>")
            .finish()
    }
}

impl Validate for Authenticate {}

/// Reply of `users/authenticate`. A wrong password and an unknown user get the same answer.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum AuthReply {
    Accepted { name: String, admin: bool },
    Refused,
}

impl Validate for AuthReply {}

/// A user as listed (never with the password hash).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct UserInfo {
    pub name: String,
    pub admin: bool,
    /// A demo account (well-known password, from the default config).
    pub demo: bool,
    /// Unix ms when the account was made (wall clock).
    pub created_ms: i64,
}

impl Validate for UserInfo {}

/// An empty body (`{}` or nothing at all), for queries without parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Empty {}

impl Validate for Empty {}

/// A kbase query with its typed body.
#[derive(Debug, Clone, PartialEq)]
pub enum KbaseRequest {
    CreateBooking(CreateBooking),
    UpdateBooking(UpdateBooking),
    GetBooking(GetBooking),
    ListBookings(ListBookings),
    SetPlan(RobotPlan),
    GetPlan(GetPlan),
    ListPlans,
    RecordState(Box<RobotState>),
    StateHistory(StateHistory),
    RecordLeg(NavLeg),
    ListLegs(ListLegs),
    FitLegs(FitLegs),
    Authenticate(Authenticate),
    ListUsers,
}

impl KbaseRequest {
    /// Parses a query from its key suffix (after `umr/kbase/`) and JSON body. An empty body
    /// counts as `{}`. The error names the query and what was wrong.
    pub fn parse(suffix: &str, body: &[u8]) -> Result<KbaseRequest, KbaseError> {
        fn body_of<T: serde::de::DeserializeOwned + Validate>(
            suffix: &str,
            body: &[u8],
        ) -> Result<T, KbaseError> {
            let body: &[u8] = if body.iter().all(u8::is_ascii_whitespace) {
                b"{}"
            } else {
                body
            };
            crate::decode::<T>(&crate::keys::kbase(suffix), body).map_err(|e| KbaseError {
                kind: KbaseErrorKind::BadRequest,
                detail: e.to_string(),
            })
        }
        Ok(match suffix {
            BOOKINGS_CREATE => KbaseRequest::CreateBooking(body_of(suffix, body)?),
            BOOKINGS_UPDATE => KbaseRequest::UpdateBooking(body_of(suffix, body)?),
            BOOKINGS_GET => KbaseRequest::GetBooking(body_of(suffix, body)?),
            BOOKINGS_LIST => KbaseRequest::ListBookings(body_of(suffix, body)?),
            SCHEDULE_SET => KbaseRequest::SetPlan(body_of(suffix, body)?),
            SCHEDULE_GET => KbaseRequest::GetPlan(body_of(suffix, body)?),
            SCHEDULE_LIST => {
                body_of::<Empty>(suffix, body)?;
                KbaseRequest::ListPlans
            }
            STATES_RECORD => KbaseRequest::RecordState(Box::new(body_of(suffix, body)?)),
            STATES_HISTORY => KbaseRequest::StateHistory(body_of(suffix, body)?),
            LEGS_RECORD => KbaseRequest::RecordLeg(body_of(suffix, body)?),
            LEGS_LIST => KbaseRequest::ListLegs(body_of(suffix, body)?),
            LEGS_FIT => KbaseRequest::FitLegs(body_of(suffix, body)?),
            USERS_AUTHENTICATE => KbaseRequest::Authenticate(body_of(suffix, body)?),
            USERS_LIST => {
                body_of::<Empty>(suffix, body)?;
                KbaseRequest::ListUsers
            }
            other => {
                return Err(KbaseError {
                    kind: KbaseErrorKind::BadRequest,
                    detail: format!(
                        "unknown kbase query `{}` (known: {})",
                        crate::keys::kbase(other),
                        ALL_QUERIES.join(", ")
                    ),
                })
            }
        })
    }

    /// The key suffix of this query (`keys::kbase(req.suffix())` is the key to `get`).
    pub fn suffix(&self) -> &'static str {
        match self {
            KbaseRequest::CreateBooking(_) => BOOKINGS_CREATE,
            KbaseRequest::UpdateBooking(_) => BOOKINGS_UPDATE,
            KbaseRequest::GetBooking(_) => BOOKINGS_GET,
            KbaseRequest::ListBookings(_) => BOOKINGS_LIST,
            KbaseRequest::SetPlan(_) => SCHEDULE_SET,
            KbaseRequest::GetPlan(_) => SCHEDULE_GET,
            KbaseRequest::ListPlans => SCHEDULE_LIST,
            KbaseRequest::RecordState(_) => STATES_RECORD,
            KbaseRequest::StateHistory(_) => STATES_HISTORY,
            KbaseRequest::RecordLeg(_) => LEGS_RECORD,
            KbaseRequest::ListLegs(_) => LEGS_LIST,
            KbaseRequest::FitLegs(_) => LEGS_FIT,
            KbaseRequest::Authenticate(_) => USERS_AUTHENTICATE,
            KbaseRequest::ListUsers => USERS_LIST,
        }
    }

    /// The JSON body to send with this query.
    pub fn body(&self) -> Vec<u8> {
        match self {
            KbaseRequest::CreateBooking(b) => crate::encode(b),
            KbaseRequest::UpdateBooking(b) => crate::encode(b),
            KbaseRequest::GetBooking(b) => crate::encode(b),
            KbaseRequest::ListBookings(b) => crate::encode(b),
            KbaseRequest::SetPlan(b) => crate::encode(b),
            KbaseRequest::GetPlan(b) => crate::encode(b),
            KbaseRequest::RecordState(b) => crate::encode(b),
            KbaseRequest::StateHistory(b) => crate::encode(b),
            KbaseRequest::RecordLeg(b) => crate::encode(b),
            KbaseRequest::ListLegs(b) => crate::encode(b),
            KbaseRequest::FitLegs(b) => crate::encode(b),
            KbaseRequest::Authenticate(b) => crate::encode(b),
            KbaseRequest::ListPlans | KbaseRequest::ListUsers => crate::encode(&Empty {}),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_query_round_trips_through_suffix_and_body() {
        let reqs = vec![
            KbaseRequest::GetBooking(GetBooking { booking_id: 7 }),
            KbaseRequest::ListBookings(ListBookings::default()),
            KbaseRequest::ListPlans,
            KbaseRequest::ListUsers,
            KbaseRequest::FitLegs(FitLegs::default()),
            KbaseRequest::UpdateBooking(UpdateBooking {
                booking_id: 3,
                stamp: Some(SimTime(5)),
                change: BookingChange::Scheduled {
                    assignment: Assignment {
                        robot: "cobot1".into(),
                        planned_start: SimTime(10),
                        planned_end: SimTime(20),
                    },
                },
            }),
        ];
        for req in reqs {
            let back = KbaseRequest::parse(req.suffix(), &req.body()).unwrap();
            assert_eq!(back, req);
        }
    }

    #[test]
    fn scheduled_change_is_flat_json() {
        let v: serde_json::Value = serde_json::from_str(
            r#"{"status":"scheduled","robot":"r1","planned_start":1,"planned_end":2}"#,
        )
        .unwrap();
        let c: BookingChange = serde_json::from_value(v).unwrap();
        assert_eq!(c.status(), BookingStatus::Scheduled);
    }

    #[test]
    fn unknown_query_and_bad_body_are_bad_requests() {
        let e = KbaseRequest::parse("bookings/drop", b"{}").unwrap_err();
        assert_eq!(e.kind, KbaseErrorKind::BadRequest);
        assert!(e.detail.contains("umr/kbase/bookings/drop"), "{}", e.detail);
        let e = KbaseRequest::parse(BOOKINGS_GET, br#"{"booking_id":"x"}"#).unwrap_err();
        assert_eq!(e.kind, KbaseErrorKind::BadRequest);
        assert!(e.detail.contains("GetBooking"), "{}", e.detail);
        assert!(KbaseRequest::parse(USERS_LIST, b"").is_ok());
    }

    #[test]
    fn password_is_not_printed() {
        let a = Authenticate {
            name: "ann".into(),
            password: "hunter2".into(),
        };
        assert!(!format!("{a:?}").contains("hunter2"));
    }

    #[test]
    fn reply_shape_is_ok_or_error() {
        let ok: KbaseReply<Written> = KbaseReply::Ok(Written { id: 1 });
        assert_eq!(serde_json::to_string(&ok).unwrap(), r#"{"ok":{"id":1}}"#);
        let err: KbaseReply<Written> = KbaseReply::Error(KbaseError {
            kind: KbaseErrorKind::NotFound,
            detail: "no booking 9".into(),
        });
        assert_eq!(
            serde_json::to_string(&err).unwrap(),
            r#"{"error":{"kind":"not_found","detail":"no booking 9"}}"#
        );
    }
}
