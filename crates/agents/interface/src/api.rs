//! The JSON API's request and response bodies, and the pure mapping between them and the bus
//! messages: a booking body becomes a [`BookingRequest`], a [`QuoteReply`] becomes the answer
//! a script reads. Every refusal is an [`ApiError`] with the status code and a message that
//! names the field and what was wrong.

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use umr_msgs::{BookingRequest, QuoteReply, SimTime, TaskSpec, Teleop, TimeRequest, Validate};

use crate::backend::{BackendError, BookingRecord, FloorMap, LocationInfo, User};
use crate::timefmt::{format_rfc3339, parse_user_time, Zone};

/// Largest request body the API reads, bytes.
pub const MAX_BODY_BYTES: usize = 16 * 1024;
/// Telepresence slot length when the body does not say, minutes.
pub const DEFAULT_TELEPRESENCE_MIN: u32 = 30;

/// A refusal: HTTP status, a short machine-readable `error` and a `detail` for people.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    pub status: u16,
    pub error: &'static str,
    pub detail: String,
    /// More fields for the body (a booking that does not fit carries its proposals).
    pub extra: Option<Value>,
}

impl ApiError {
    fn new(status: u16, error: &'static str, detail: impl Into<String>) -> Self {
        ApiError {
            status,
            error,
            detail: detail.into(),
            extra: None,
        }
    }
    pub fn bad_request(detail: impl Into<String>) -> Self {
        Self::new(400, "bad_request", detail)
    }
    pub fn unauthorized(detail: impl Into<String>) -> Self {
        Self::new(401, "unauthorized", detail)
    }
    pub fn forbidden(detail: impl Into<String>) -> Self {
        Self::new(403, "forbidden", detail)
    }
    pub fn not_found(detail: impl Into<String>) -> Self {
        Self::new(404, "not_found", detail)
    }
    pub fn conflict(detail: impl Into<String>) -> Self {
        Self::new(409, "conflict", detail)
    }
    pub fn too_many(detail: impl Into<String>) -> Self {
        Self::new(429, "too_many_requests", detail)
    }
    pub fn unavailable(detail: impl Into<String>) -> Self {
        Self::new(503, "unavailable", detail)
    }
    pub fn internal(detail: impl Into<String>) -> Self {
        Self::new(500, "internal", detail)
    }
    /// The JSON body: `{error, detail, …extra}`.
    pub fn body(&self) -> Value {
        let mut v = json!({"error": self.error, "detail": self.detail});
        if let (Some(Value::Object(extra)), Value::Object(obj)) = (&self.extra, &mut v) {
            for (k, x) in extra {
                obj.insert(k.clone(), x.clone());
            }
        }
        v
    }
}

impl From<BackendError> for ApiError {
    fn from(e: BackendError) -> Self {
        match e {
            BackendError::Unavailable(d) => ApiError::unavailable(d),
            BackendError::Refused(d) => ApiError::conflict(d),
            BackendError::NotFound(d) => ApiError::not_found(d),
            BackendError::Internal(d) => ApiError::internal(d),
        }
    }
}

/// Parses a JSON body into `T`, refusing oversize, non-JSON and wrong shapes with a 400 that
/// says what serde found wrong (field names, line and column).
pub fn parse_body<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T, ApiError> {
    if bytes.len() > MAX_BODY_BYTES {
        return Err(ApiError::bad_request(format!(
            "body is {} bytes; the limit is {MAX_BODY_BYTES}",
            bytes.len()
        )));
    }
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(ApiError::bad_request(
            "body is empty; expected a JSON object",
        ));
    }
    serde_json::from_slice(bytes).map_err(|e| ApiError::bad_request(format!("body: {e}")))
}

/// `POST /api/login`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoginBody {
    pub username: String,
    pub password: String,
}

/// Checks a user name's shape before anything is looked up (it becomes a key chunk and is
/// shown on pages).
pub fn check_username(name: &str) -> Result<(), ApiError> {
    if umr_msgs::keys::valid_id(name) {
        Ok(())
    } else {
        Err(ApiError::bad_request(
            "username must be 1 to 64 letters, digits, '-' or '_'",
        ))
    }
}

pub fn check_password(pw: &str) -> Result<(), ApiError> {
    if pw.is_empty() || pw.len() > 1024 {
        Err(ApiError::bad_request("password must be 1 to 1024 bytes"))
    } else {
        Ok(())
    }
}

/// `when` of a booking body: exactly one of `asap`, `at`, `window`.
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WhenBody {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub asap: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<[String; 2]>,
}

impl WhenBody {
    /// The time request, with "HH:MM" read in `zone` on the day of `now`; times in the past
    /// refused.
    pub fn to_time_request(&self, now: SimTime, zone: Zone) -> Result<TimeRequest, ApiError> {
        let bad = |d: String| ApiError::bad_request(d);
        let past = |what: &str, t: SimTime| {
            bad(format!(
                "{what} {} is in the past (the clock says {})",
                format_rfc3339(t),
                format_rfc3339(now)
            ))
        };
        match (self.asap, &self.at, &self.window) {
            (Some(true), None, None) => Ok(TimeRequest::Asap),
            (Some(false), None, None) => Err(bad(
                "when.asap must be true; to book a time, send when.at or when.window".into(),
            )),
            (None, Some(at), None) => {
                let t = parse_user_time(at, now, zone).map_err(|e| bad(format!("when.at: {e}")))?;
                if t < now {
                    return Err(past("when.at", t));
                }
                Ok(TimeRequest::At(t))
            }
            (None, None, Some([s, e])) => {
                let s = parse_user_time(s, now, zone)
                    .map_err(|e| bad(format!("when.window[0]: {e}")))?;
                let e = parse_user_time(e, now, zone)
                    .map_err(|e| bad(format!("when.window[1]: {e}")))?;
                if e <= s {
                    return Err(bad("when.window: the end must be after the start".into()));
                }
                if e < now {
                    return Err(past("when.window end", e));
                }
                Ok(TimeRequest::Window(s.max(now), e))
            }
            (None, None, None) => Err(bad(
                "when must be {\"asap\": true}, {\"at\": TIME} or {\"window\": [START, END]}"
                    .into(),
            )),
            _ => Err(bad(
                "when must have exactly one of asap, at and window".into()
            )),
        }
    }
}

/// The body of `POST /api/quote` and `POST /api/bookings`.
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BookingBody {
    pub kind: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub room: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// Telepresence only: how long the user holds the robot, minutes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_min: Option<u32>,
    pub when: WhenBody,
}

const KINDS: &str = "goto, transport, message, escort, telepresence";

impl BookingBody {
    /// The task, with place names resolved against the building's locations (case-insensitive
    /// match; the canonical name is used). Fields that do not belong to the kind are refused.
    pub fn to_spec(&self, locations: &[LocationInfo]) -> Result<TaskSpec, ApiError> {
        let kind = self.kind.as_str();
        self.check_fields(kind)?;
        let spec = self.spec_of_kind(kind, locations)?;
        if let TaskSpec::Transport { from, to, .. } | TaskSpec::Escort { from, to } = &spec {
            if from == to {
                return Err(ApiError::bad_request(format!(
                    "from and to are both {from:?}; pick two different places"
                )));
            }
        }
        spec.validate().map_err(ApiError::bad_request)?;
        Ok(spec)
    }

    /// Refuses an unknown kind, and any field the kind does not take.
    fn check_fields(&self, kind: &str) -> Result<(), ApiError> {
        let allowed: &[&str] = match kind {
            "goto" => &["room"],
            "transport" => &["from", "to", "object"],
            "message" => &["room", "message"],
            "escort" => &["from", "to"],
            "telepresence" => &["room", "duration_min"],
            other => {
                return Err(ApiError::bad_request(format!(
                    "kind {:?} is not one of {KINDS}",
                    truncate(other, 40)
                )))
            }
        };
        let present = [
            ("room", self.room.is_some()),
            ("from", self.from.is_some()),
            ("to", self.to.is_some()),
            ("object", self.object.is_some()),
            ("message", self.message.is_some()),
            ("duration_min", self.duration_min.is_some()),
        ];
        for (field, there) in present {
            if there && !allowed.contains(&field) {
                return Err(ApiError::bad_request(format!(
                    "field {field} does not apply to a {kind} task (it takes {})",
                    allowed.join(", ")
                )));
            }
        }
        Ok(())
    }

    /// The task of a known `kind` from its fields: places resolved, texts trimmed, each
    /// required field present.
    fn spec_of_kind(&self, kind: &str, locations: &[LocationInfo]) -> Result<TaskSpec, ApiError> {
        let place = |field: &str, v: &Option<String>| -> Result<String, ApiError> {
            let v = v
                .as_deref()
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .ok_or_else(|| ApiError::bad_request(format!("a {kind} task needs {field}")))?;
            resolve_place(field, v, locations)
        };
        let text = |field: &str, v: &Option<String>| -> Result<String, ApiError> {
            v.as_deref()
                .map(|s| s.trim().to_string())
                .filter(|s| !s.is_empty())
                .ok_or_else(|| ApiError::bad_request(format!("a {kind} task needs {field}")))
        };
        Ok(match kind {
            "goto" => TaskSpec::GoToRoom {
                room: place("room", &self.room)?,
            },
            "transport" => TaskSpec::Transport {
                from: place("from", &self.from)?,
                to: place("to", &self.to)?,
                object: text("object", &self.object)?,
            },
            "message" => TaskSpec::DeliverMessage {
                room: place("room", &self.room)?,
                message: text("message", &self.message)?,
            },
            "escort" => TaskSpec::Escort {
                from: place("from", &self.from)?,
                to: place("to", &self.to)?,
            },
            _ => TaskSpec::Telepresence {
                room: place("room", &self.room)?,
                duration_s: self
                    .duration_min
                    .unwrap_or(DEFAULT_TELEPRESENCE_MIN)
                    .saturating_mul(60),
            },
        })
    }

    /// The whole request for the scheduler.
    pub fn to_request(
        &self,
        user: &User,
        now: SimTime,
        zone: Zone,
        locations: &[LocationInfo],
    ) -> Result<BookingRequest, ApiError> {
        let req = BookingRequest {
            user: user.name.clone(),
            spec: self.to_spec(locations)?,
            when: self.when.to_time_request(now, zone)?,
        };
        req.validate().map_err(ApiError::bad_request)?;
        Ok(req)
    }
}

fn truncate(s: &str, n: usize) -> String {
    s.chars().take(n).collect()
}

/// The canonical name of the location `name` refers to (exact, then case-insensitive).
pub fn resolve_place(
    field: &str,
    name: &str,
    locations: &[LocationInfo],
) -> Result<String, ApiError> {
    if let Some(l) = locations.iter().find(|l| l.name == name) {
        return Ok(l.name.clone());
    }
    if let Some(l) = locations.iter().find(|l| l.name.eq_ignore_ascii_case(name)) {
        return Ok(l.name.clone());
    }
    Err(ApiError::bad_request(format!(
        "{field}: no place is called {:?} (GET /api/locations lists them)",
        truncate(name, 100)
    )))
}

/// What `POST /api/quote` answers (and `POST /api/bookings` when it books).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum QuoteView {
    Fits {
        #[serde(skip_serializing_if = "Option::is_none")]
        booking_id: Option<u64>,
        robot: String,
        start: String,
        end: String,
    },
    DoesNotFit {
        reason: String,
        conflicts: Vec<u64>,
        proposals: Vec<String>,
    },
}

/// Turns the scheduler's answer into the API's. An `Invalid` answer is the caller's fault (400).
pub fn quote_view(reply: QuoteReply) -> Result<QuoteView, ApiError> {
    match reply {
        QuoteReply::Fits {
            booking_id,
            robot,
            start,
            end,
        } => Ok(QuoteView::Fits {
            booking_id,
            robot,
            start: format_rfc3339(start),
            end: format_rfc3339(end),
        }),
        QuoteReply::DoesNotFit {
            reason,
            conflicts,
            proposals,
        } => Ok(QuoteView::DoesNotFit {
            reason,
            conflicts,
            proposals: proposals.into_iter().map(format_rfc3339).collect(),
        }),
        QuoteReply::Invalid { error } => Err(ApiError::bad_request(error)),
    }
}

/// The answer to a booking attempt: 201 with the booking, or 409 with why and the proposals.
pub fn booking_result(reply: QuoteReply) -> Result<QuoteView, ApiError> {
    match quote_view(reply)? {
        QuoteView::DoesNotFit {
            reason,
            conflicts,
            proposals,
        } => {
            let mut e = ApiError::new(409, "does_not_fit", reason.clone());
            e.extra =
                Some(json!({"reason": reason, "conflicts": conflicts, "proposals": proposals}));
            Err(e)
        }
        QuoteView::Fits {
            booking_id: None, ..
        } => Err(ApiError::internal(
            "the scheduler accepted the booking but gave it no id",
        )),
        fits => Ok(fits),
    }
}

/// A booking as the API shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BookingView {
    pub id: u64,
    pub user: String,
    pub kind: &'static str,
    pub task: TaskSpec,
    pub summary: String,
    pub status: umr_msgs::BookingStatus,
    /// "current" or "past".
    pub phase: &'static str,
    pub robot: Option<String>,
    pub scheduled_start: Option<String>,
    pub scheduled_end: Option<String>,
    pub actual_start: Option<String>,
    pub actual_end: Option<String>,
    /// "success", or what stopped it; absent while it is not over.
    pub outcome: Option<String>,
}

/// One line saying what the task is, e.g. "Transport a bottle of water from 7705 to 7005".
pub fn summary(spec: &TaskSpec) -> String {
    match spec {
        TaskSpec::GoToRoom { room } => format!("Go to {room}"),
        TaskSpec::Transport { from, to, object } => {
            format!("Transport {object} from {from} to {to}")
        }
        TaskSpec::DeliverMessage { room, message } => {
            format!("Deliver a message to {room}: \u{201c}{message}\u{201d}")
        }
        TaskSpec::Escort { from, to } => format!("Escort a visitor from {from} to {to}"),
        TaskSpec::Telepresence { room, duration_s } => {
            format!("Telepresence in {room} for {} min", duration_s / 60)
        }
    }
}

/// The outcome text of a booking: "success" when completed, the recorded reason otherwise.
pub fn outcome_text(b: &BookingRecord) -> Option<String> {
    use umr_msgs::BookingStatus::*;
    match b.status {
        Completed => Some("success".into()),
        Cancelled => Some(
            b.outcome
                .clone()
                .unwrap_or_else(|| "cancelled by the user".into()),
        ),
        Failed | Aborted => Some(b.outcome.clone().unwrap_or_else(|| "failed".into())),
        Requested | Scheduled | Executing => None,
    }
}

pub fn booking_view(b: &BookingRecord) -> BookingView {
    let t = |x: Option<SimTime>| x.map(format_rfc3339);
    BookingView {
        id: b.id,
        user: b.user.clone(),
        kind: b.spec.kind_name(),
        task: b.spec.clone(),
        summary: summary(&b.spec),
        status: b.status,
        phase: if b.status.is_final() {
            "past"
        } else {
            "current"
        },
        robot: b.robot.clone(),
        scheduled_start: t(b.scheduled_start),
        scheduled_end: t(b.scheduled_end),
        actual_start: t(b.actual_start),
        actual_end: t(b.actual_end),
        outcome: outcome_text(b),
    }
}

/// Fastest telepresence drive command accepted, m/s and rad/s.
pub const MAX_TELEOP_SPEED_M_S: f64 = 1.0;
pub const MAX_TELEOP_TURN_RAD_S: f64 = 2.0;

/// Checks a telepresence command beyond its shape: speeds within limits, camera angles
/// within reach, a map click on a floor that exists and inside its map.
pub fn check_teleop(cmd: &Teleop, floors: &[FloorMap]) -> Result<(), ApiError> {
    cmd.validate().map_err(ApiError::bad_request)?;
    let bad = |d: String| Err(ApiError::bad_request(d));
    match cmd {
        Teleop::Drive { twist } => {
            if twist.vx.hypot(twist.vy) > MAX_TELEOP_SPEED_M_S {
                return bad(format!(
                    "drive speed must be at most {MAX_TELEOP_SPEED_M_S} m/s"
                ));
            }
            if twist.omega.abs() > MAX_TELEOP_TURN_RAD_S {
                return bad(format!(
                    "turn rate must be at most {MAX_TELEOP_TURN_RAD_S} rad/s"
                ));
            }
        }
        Teleop::Camera { pan, tilt } => {
            if pan.abs() > std::f64::consts::PI {
                return bad(format!("pan must be within ±π rad, got {pan}"));
            }
            if tilt.abs() > std::f64::consts::FRAC_PI_2 {
                return bad(format!("tilt must be within ±π/2 rad, got {tilt}"));
            }
        }
        Teleop::GoTo { floor, x, y } => {
            let Some(f) = floors.iter().find(|f| f.level == *floor) else {
                return bad(format!("there is no floor {floor}"));
            };
            let [x0, y0, w, h] = f.bounds;
            if !(x0..=x0 + w).contains(x) || !(y0..=y0 + h).contains(y) {
                return bad(format!("({x}, {y}) is outside the map of floor {floor}"));
            }
        }
        Teleop::Say { .. } | Teleop::Release => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timefmt::parse_rfc3339;

    fn locs() -> Vec<LocationInfo> {
        ["7705", "7005", "Kitchen-7"]
            .into_iter()
            .map(|n| LocationInfo {
                name: n.into(),
                kind: "office".into(),
                floor: 7,
                x: 0.0,
                y: 0.0,
            })
            .collect()
    }

    fn now() -> SimTime {
        parse_rfc3339("2026-12-14T18:35:00Z").unwrap()
    }

    fn body(json: &str) -> BookingBody {
        parse_body(json.as_bytes()).unwrap()
    }

    #[test]
    fn the_running_example_becomes_a_transport_asap() {
        let b = body(
            r#"{"kind":"transport","from":"7705","to":"7005","object":"a bottle of water","when":{"asap":true}}"#,
        );
        let user = User {
            name: "alice".into(),
            admin: false,
        };
        let req = b.to_request(&user, now(), Zone::UTC, &locs()).unwrap();
        assert_eq!(
            req.spec,
            TaskSpec::Transport {
                from: "7705".into(),
                to: "7005".into(),
                object: "a bottle of water".into()
            }
        );
        assert_eq!(req.when, TimeRequest::Asap);
        assert_eq!(req.user, "alice");
    }

    #[test]
    fn places_resolve_case_insensitively_and_unknown_ones_are_named() {
        let b = body(r#"{"kind":"goto","room":"kitchen-7","when":{"asap":true}}"#);
        assert_eq!(
            b.to_spec(&locs()).unwrap(),
            TaskSpec::GoToRoom {
                room: "Kitchen-7".into()
            }
        );
        let b = body(r#"{"kind":"goto","room":"7999","when":{"asap":true}}"#);
        let e = b.to_spec(&locs()).unwrap_err();
        assert_eq!(e.status, 400);
        assert!(e.detail.contains("\"7999\""), "{}", e.detail);
    }

    #[test]
    fn fields_must_fit_the_kind() {
        let cases = [
            (
                r#"{"kind":"goto","room":"7705","object":"x","when":{"asap":true}}"#,
                "object does not apply",
            ),
            (
                r#"{"kind":"transport","from":"7705","to":"7005","when":{"asap":true}}"#,
                "needs object",
            ),
            (
                r#"{"kind":"transport","from":"7705","to":"7705","object":"x","when":{"asap":true}}"#,
                "two different",
            ),
            (
                r#"{"kind":"message","room":"7705","message":"  ","when":{"asap":true}}"#,
                "needs message",
            ),
            (r#"{"kind":"fly","when":{"asap":true}}"#, "not one of"),
            (
                r#"{"kind":"telepresence","room":"7705","duration_min":0,"when":{"asap":true}}"#,
                "1 minute to 4 hours",
            ),
        ];
        for (json, want) in cases {
            let e = body(json).to_spec(&locs()).unwrap_err();
            assert!(e.detail.contains(want), "{json}: {}", e.detail);
        }
    }

    #[test]
    fn when_forms() {
        let n = now();
        let w = |j: &str| {
            parse_body::<WhenBody>(j.as_bytes())
                .unwrap()
                .to_time_request(n, Zone::UTC)
        };
        assert_eq!(w(r#"{"asap":true}"#).unwrap(), TimeRequest::Asap);
        assert_eq!(
            w(r#"{"at":"18:40"}"#).unwrap(),
            TimeRequest::At(parse_rfc3339("2026-12-14T18:40:00Z").unwrap())
        );
        assert_eq!(
            w(r#"{"window":["19:00","2026-12-14T20:00:00Z"]}"#).unwrap(),
            TimeRequest::Window(
                parse_rfc3339("2026-12-14T19:00:00Z").unwrap(),
                parse_rfc3339("2026-12-14T20:00:00Z").unwrap()
            )
        );
        // a window that has begun starts now
        assert_eq!(
            w(r#"{"window":["18:00","19:00"]}"#).unwrap(),
            TimeRequest::Window(n, parse_rfc3339("2026-12-14T19:00:00Z").unwrap())
        );
        for (j, want) in [
            (r#"{"at":"18:00"}"#, "in the past"),
            (r#"{"window":["19:00","18:50"]}"#, "after the start"),
            (r#"{"asap":true,"at":"19:00"}"#, "exactly one"),
            (r#"{}"#, "when must be"),
            (r#"{"asap":false}"#, "must be true"),
            (r#"{"at":"25:00"}"#, "when.at"),
        ] {
            let e = w(j).unwrap_err();
            assert!(e.detail.contains(want), "{j}: {}", e.detail);
        }
        assert!(parse_body::<WhenBody>(br#"{"soon":true}"#).is_err());
    }

    #[test]
    fn body_errors_are_400_with_serde_detail() {
        let e = parse_body::<BookingBody>(b"{not json").unwrap_err();
        assert_eq!(e.status, 400);
        assert!(e.detail.starts_with("body: "));
        let e = parse_body::<BookingBody>(b"").unwrap_err();
        assert!(e.detail.contains("empty"));
        let big = vec![b' '; MAX_BODY_BYTES + 1];
        assert!(parse_body::<BookingBody>(&big)
            .unwrap_err()
            .detail
            .contains("limit"));
    }

    #[test]
    fn a_booking_that_does_not_fit_is_409_with_proposals() {
        let t = parse_rfc3339("2026-12-14T19:00:00Z").unwrap();
        let e = booking_result(QuoteReply::DoesNotFit {
            reason: "cobot2 is busy".into(),
            conflicts: vec![3],
            proposals: vec![t],
        })
        .unwrap_err();
        assert_eq!(e.status, 409);
        let b = e.body();
        assert_eq!(b["error"], "does_not_fit");
        assert_eq!(b["detail"], "cobot2 is busy");
        assert_eq!(b["proposals"][0], "2026-12-14T19:00:00Z");
        let e = booking_result(QuoteReply::Invalid {
            error: "unknown room".into(),
        })
        .unwrap_err();
        assert_eq!(e.status, 400);
    }

    #[test]
    fn teleop_limits() {
        use umr_msgs::Twist;
        let floors = vec![FloorMap {
            level: 7,
            name: "Floor 7".into(),
            bounds: [0.0, 0.0, 50.0, 20.0],
            svg_body: String::new(),
        }];
        let drive = |vx, omega| Teleop::Drive {
            twist: Twist { vx, vy: 0.0, omega },
        };
        assert!(check_teleop(&drive(0.5, 0.5), &floors).is_ok());
        assert!(check_teleop(&drive(3.0, 0.0), &floors)
            .unwrap_err()
            .detail
            .contains("m/s"));
        assert!(check_teleop(&drive(0.0, 9.0), &floors).is_err());
        assert!(check_teleop(&drive(f64::NAN, 0.0), &floors).is_err());
        assert!(check_teleop(
            &Teleop::GoTo {
                floor: 7,
                x: 10.0,
                y: 5.0
            },
            &floors
        )
        .is_ok());
        assert!(check_teleop(
            &Teleop::GoTo {
                floor: 8,
                x: 10.0,
                y: 5.0
            },
            &floors
        )
        .is_err());
        assert!(check_teleop(
            &Teleop::GoTo {
                floor: 7,
                x: 60.0,
                y: 5.0
            },
            &floors
        )
        .is_err());
        assert!(check_teleop(
            &Teleop::Camera {
                pan: 4.0,
                tilt: 0.0
            },
            &floors
        )
        .is_err());
        assert!(check_teleop(&Teleop::Say { text: " ".into() }, &floors).is_err());
    }
}
