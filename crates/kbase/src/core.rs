//! The kbase agent's core: one query in (key suffix, JSON body, the time now), one JSON reply
//! out, answered from the [`Store`]. No bus, no clock, no threads: the runtime feeds it and
//! tests call it directly.
//!
//! Every reply is a [`KbaseReply`]: a malformed or invalid request, an unknown booking or a
//! refused status change becomes an `error` reply naming the query and the problem; nothing a
//! client sends can panic the agent. A write is answered `ok` only after its commit.

use umr_msgs::kbase::{
    FitLegs, KbaseError, KbaseErrorKind, KbaseReply, KbaseRequest, StateRecorded, TravelFit,
    Written,
};
use umr_msgs::{keys, RobotState, SimTime};

use crate::calibration::fit_travel_time;
use crate::store::{Store, StoreError, FIT_WINDOW_LEGS};

/// The kbase's answers, over an open store.
pub struct KbaseCore {
    store: Store,
    nominal_speed_mps: f64,
}

impl KbaseCore {
    /// `nominal_speed_mps`: the travel-time fallback for robots without history (the map's
    /// nominal speed), used when a `legs/fit` request does not give its own.
    pub fn new(store: Store, nominal_speed_mps: f64) -> KbaseCore {
        KbaseCore {
            store,
            nominal_speed_mps,
        }
    }

    pub fn store(&self) -> &Store {
        &self.store
    }

    pub fn store_mut(&mut self) -> &mut Store {
        &mut self.store
    }

    /// Answers the query on `key` (a full `umr/kbase/...` key) with `body`, at sim time `now`.
    pub fn handle_key(&mut self, key: &str, body: &[u8], now: SimTime) -> Vec<u8> {
        match suffix_of(key) {
            Some(suffix) => self.handle(suffix, body, now),
            None => umr_msgs::encode(&KbaseReply::<()>::Error(KbaseError {
                kind: KbaseErrorKind::BadRequest,
                detail: format!(
                    "`{key}` is not a kbase key (they start with `{}/`)",
                    keys::KBASE_PREFIX
                ),
            })),
        }
    }

    /// Answers the query `suffix` (the key after `umr/kbase/`) with `body`, at sim time `now`:
    /// the JSON of a [`KbaseReply`].
    pub fn handle(&mut self, suffix: &str, body: &[u8], now: SimTime) -> Vec<u8> {
        let reply = KbaseRequest::parse(suffix, body).and_then(|req| self.apply(req, now));
        match reply {
            Ok(value) => umr_msgs::encode(&KbaseReply::Ok(value)),
            Err(e) => {
                match e.kind {
                    KbaseErrorKind::Storage => {
                        tracing::error!(query = suffix, "kbase storage error: {}", e.detail)
                    }
                    _ => tracing::debug!(query = suffix, "kbase refused: {}", e.detail),
                }
                umr_msgs::encode(&KbaseReply::<()>::Error(e))
            }
        }
    }

    /// Carries out one typed query; the reply value is the query's documented reply type.
    pub fn apply(
        &mut self,
        req: KbaseRequest,
        now: SimTime,
    ) -> Result<serde_json::Value, KbaseError> {
        let s = &mut self.store;
        Ok(match req {
            KbaseRequest::CreateBooking(b) => json(s.create_booking(&b, now)?),
            KbaseRequest::UpdateBooking(u) => json(s.update_booking(&u, now)?),
            KbaseRequest::GetBooking(g) => json(s.booking_record(g.booking_id)?),
            KbaseRequest::ListBookings(l) => {
                if let Some(user) = &l.user {
                    check_id("user", user)?;
                }
                json(s.list_bookings(&l)?)
            }
            KbaseRequest::SetPlan(plan) => {
                s.set_plan(&plan)?;
                json(Written { id: 0 })
            }
            KbaseRequest::GetPlan(g) => json(s.plan(&g.robot)?),
            KbaseRequest::ListPlans => json(s.plans()?),
            KbaseRequest::RecordState(state) => json(StateRecorded {
                stored: s.record_state(&state)?,
            }),
            KbaseRequest::StateHistory(h) => json(s.state_history(&h)?),
            KbaseRequest::RecordLeg(leg) => json(Written {
                id: s.record_leg(&leg)?,
            }),
            KbaseRequest::ListLegs(l) => json(s.legs(l.robot.as_deref(), l.limit)?),
            KbaseRequest::FitLegs(f) => json(self.fits(&f)?),
            KbaseRequest::Authenticate(a) => json(s.authenticate(&a.name, &a.password)?),
            KbaseRequest::ListUsers => json(s.users()?),
        })
    }

    /// Records a robot state received on `umr/robot/{id}/state` (sampled; see the store).
    pub fn on_robot_state(&mut self, state: &RobotState) -> Result<bool, KbaseError> {
        Ok(self.store.record_state(state)?)
    }

    /// The travel-time fit of one robot, or of every robot that has legs.
    pub fn fits(&self, req: &FitLegs) -> Result<Vec<TravelFit>, KbaseError> {
        let nominal = req.nominal_speed_mps.unwrap_or(self.nominal_speed_mps);
        let robots: Vec<(String, u32)> = match &req.robot {
            Some(r) => {
                check_id("robot", r)?;
                vec![(r.clone(), self.store.leg_count(r)?)]
            }
            None => self.store.leg_counts()?,
        };
        robots
            .into_iter()
            .map(|(robot, total)| {
                let legs = self.store.legs(Some(&robot), Some(FIT_WINDOW_LEGS))?;
                let mut fit = fit_travel_time(&robot, &legs, nominal);
                fit.legs_total = total;
                Ok(fit)
            })
            .collect()
    }
}

/// The query suffix of a kbase key: `umr/kbase/bookings/get` → `bookings/get`.
pub fn suffix_of(key: &str) -> Option<&str> {
    key.strip_prefix(keys::KBASE_PREFIX)?.strip_prefix('/')
}

fn check_id(what: &str, id: &str) -> Result<(), KbaseError> {
    if keys::valid_id(id) {
        Ok(())
    } else {
        Err(KbaseError {
            kind: KbaseErrorKind::BadRequest,
            detail: format!("{what} {id:?} is not a valid name"),
        })
    }
}

fn json<T: serde::Serialize>(v: T) -> serde_json::Value {
    // Our reply types are plain data and always serialise.
    serde_json::to_value(v).expect("kbase replies serialise")
}

impl From<StoreError> for KbaseError {
    fn from(e: StoreError) -> KbaseError {
        let kind = match &e {
            StoreError::NotFound { .. } => KbaseErrorKind::NotFound,
            StoreError::InvalidTransition { .. } | StoreError::UserExists(_) => {
                KbaseErrorKind::Conflict
            }
            StoreError::Invalid { .. } => KbaseErrorKind::BadRequest,
            StoreError::Open { .. }
            | StoreError::NotADatabase { .. }
            | StoreError::Foreign { .. }
            | StoreError::TooNew { .. }
            | StoreError::Corrupt { .. }
            | StoreError::Sqlite { .. }
            | StoreError::BadRow { .. }
            | StoreError::Hash(_) => KbaseErrorKind::Storage,
        };
        KbaseError {
            kind,
            detail: e.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json as j, Value};
    use umr_msgs::kbase::*;
    use umr_msgs::BookingStatus;

    fn core() -> (tempfile::TempDir, KbaseCore) {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path().join("kbase.sqlite")).unwrap();
        (dir, KbaseCore::new(store, 1.0))
    }

    /// Sends a query; returns `Ok(value)` or `Err((kind, detail))`, from the raw reply bytes.
    fn ask(core: &mut KbaseCore, suffix: &str, body: Value) -> Result<Value, (String, String)> {
        ask_raw(core, suffix, body.to_string().as_bytes())
    }

    fn ask_raw(core: &mut KbaseCore, suffix: &str, body: &[u8]) -> Result<Value, (String, String)> {
        let reply: Value =
            serde_json::from_slice(&core.handle(suffix, body, SimTime(1_000))).unwrap();
        if let Some(ok) = reply.get("ok") {
            return Ok(ok.clone());
        }
        let e = &reply["error"];
        Err((
            e["kind"].as_str().unwrap().to_string(),
            e["detail"].as_str().unwrap().to_string(),
        ))
    }

    fn booking_body(user: &str) -> Value {
        j!({
            "user": user,
            "spec": {"kind": "transport", "from": "7705", "to": "7005", "object": "a bottle of water"},
            "when": "asap",
            "window_start": 1000,
            "window_end": 600000,
            "schedule": {"robot": "cobot1", "planned_start": 5000, "planned_end": 65000}
        })
    }

    #[test]
    fn booking_goes_through_its_life_over_queries() {
        let (_d, mut core) = core();
        let b = ask(&mut core, BOOKINGS_CREATE, booking_body("ann")).unwrap();
        let id = b["id"].as_u64().unwrap();
        assert_eq!(b["status"], "scheduled");
        assert_eq!(b["robot"], "cobot1");
        ask(
            &mut core,
            BOOKINGS_UPDATE,
            j!({"booking_id": id, "change": {"status": "executing", "actual_start": 5100}}),
        )
        .unwrap();
        let done = ask(
            &mut core,
            BOOKINGS_UPDATE,
            j!({"booking_id": id, "stamp": 70000, "change": {"status": "completed", "actual_end": 70000, "distance_m": 31.5}}),
        )
        .unwrap();
        assert_eq!(done["status"], "completed");
        let rec: BookingRecord =
            serde_json::from_value(ask(&mut core, BOOKINGS_GET, j!({"booking_id": id})).unwrap())
                .unwrap();
        assert_eq!(
            rec.history.iter().map(|h| h.status).collect::<Vec<_>>(),
            [
                BookingStatus::Requested,
                BookingStatus::Scheduled,
                BookingStatus::Executing,
                BookingStatus::Completed
            ]
        );
        assert_eq!(
            rec.history[2].stamp,
            SimTime(1_000),
            "no stamp given: the kbase's now"
        );
        let past = ask(
            &mut core,
            BOOKINGS_LIST,
            j!({"user": "ann", "filter": "past"}),
        )
        .unwrap();
        assert_eq!(past.as_array().unwrap().len(), 1);
        let current = ask(
            &mut core,
            BOOKINGS_LIST,
            j!({"user": "ann", "filter": "current"}),
        )
        .unwrap();
        assert!(current.as_array().unwrap().is_empty());
        // A finished booking cannot be cancelled.
        let (kind, detail) = ask(
            &mut core,
            BOOKINGS_UPDATE,
            j!({"booking_id": id, "change": {"status": "cancelled"}}),
        )
        .unwrap_err();
        assert_eq!(kind, "conflict");
        assert!(detail.contains("Completed"), "{detail}");
    }

    #[test]
    fn bad_requests_get_clear_errors() {
        let (_d, mut core) = core();
        let cases: Vec<(&str, Vec<u8>, &str, &str)> = vec![
            ("bookings/destroy", b"{}".to_vec(), "bad_request", "unknown kbase query"),
            (BOOKINGS_CREATE, b"\xff\xfe not json".to_vec(), "bad_request", "not valid UTF-8 JSON"),
            (BOOKINGS_CREATE, b"[1,2,3]".to_vec(), "bad_request", "CreateBooking"),
            (BOOKINGS_GET, br#"{"booking_id": -4}"#.to_vec(), "bad_request", "GetBooking"),
            (BOOKINGS_GET, br#"{"booking_id": 77}"#.to_vec(), "not_found", "no booking"),
            (
                BOOKINGS_CREATE,
                {
                    let mut b = booking_body("ann");
                    b["window_end"] = j!(0);
                    b.to_string().into_bytes()
                },
                "bad_request",
                "window_end is before window_start",
            ),
            (BOOKINGS_CREATE, booking_body("ann'; --").to_string().into_bytes(), "bad_request", "not a valid user name"),
            (
                BOOKINGS_CREATE,
                {
                    let mut b = booking_body("ann");
                    b["spec"]["to"] = j!("");
                    b.to_string().into_bytes()
                },
                "bad_request",
                "must name a location",
            ),
            (
                BOOKINGS_UPDATE,
                br#"{"booking_id": 1, "change": {"status": "exploded"}}"#.to_vec(),
                "bad_request",
                "UpdateBooking",
            ),
            (
                BOOKINGS_UPDATE,
                br#"{"booking_id": 1, "change": {"status": "completed", "actual_end": 5, "distance_m": -3}}"#.to_vec(),
                "bad_request",
                "distance_m",
            ),
            (LEGS_RECORD, br#"{"robot": "r1", "stamp": 1, "distance_m": 5, "duration_s": -1, "arrived": true}"#.to_vec(), "bad_request", "duration_s"),
            (LEGS_FIT, br#"{"nominal_speed_mps": 0}"#.to_vec(), "bad_request", "nominal_speed_mps"),
            (LEGS_FIT, br#"{"robot": "../etc"}"#.to_vec(), "bad_request", "not a valid name"),
            (BOOKINGS_LIST, br#"{"user": "a b"}"#.to_vec(), "bad_request", "not a valid name"),
            (USERS_AUTHENTICATE, br#"{"name": "ann"}"#.to_vec(), "bad_request", "password"),
            (SCHEDULE_GET, b"".to_vec(), "bad_request", "robot"),
        ];
        for (suffix, body, kind, needle) in cases {
            let (k, detail) = ask_raw(&mut core, suffix, &body).expect_err(suffix);
            assert_eq!(k, kind, "{suffix}: {detail}");
            assert!(
                detail.contains(needle),
                "{suffix}: {detail:?} lacks {needle:?}"
            );
        }
        // Nothing was stored by any of them.
        assert_eq!(ask(&mut core, BOOKINGS_LIST, j!({})).unwrap(), j!([]));
        // And a key outside the prefix.
        let reply: Value =
            serde_json::from_slice(&core.handle_key("umr/other/x", b"{}", SimTime(0))).unwrap();
        assert_eq!(reply["error"]["kind"], "bad_request");
        assert_eq!(suffix_of("umr/kbase/users/list"), Some("users/list"));
        assert_eq!(suffix_of("umr/kbaseX/users"), None);
    }

    #[test]
    fn authenticate_and_list_users() {
        let (_d, mut core) = core();
        core.store_mut()
            .add_user("ann", "s3cret pass", false, false)
            .unwrap();
        core.store_mut()
            .add_user("adm", "root pass", true, false)
            .unwrap();
        assert_eq!(
            ask(
                &mut core,
                USERS_AUTHENTICATE,
                j!({"name": "adm", "password": "root pass"})
            )
            .unwrap(),
            j!({"result": "accepted", "name": "adm", "admin": true})
        );
        for (name, pw) in [("ann", "wrong"), ("nobody", "s3cret pass"), ("ann", "")] {
            assert_eq!(
                ask(
                    &mut core,
                    USERS_AUTHENTICATE,
                    j!({"name": name, "password": pw})
                )
                .unwrap(),
                j!({"result": "refused"}),
                "{name}/{pw}"
            );
        }
        let users = ask(&mut core, USERS_LIST, j!({})).unwrap();
        assert_eq!(users.as_array().unwrap().len(), 2);
        assert!(
            !users.to_string().contains("argon2"),
            "a hash leaked: {users}"
        );
    }

    #[test]
    fn plans_states_and_legs_over_queries() {
        let (_d, mut core) = core();
        let plan = j!({"robot": "cobot1", "stamp": 5, "tasks": [
            {"booking_id": 1, "user": "ann", "spec": {"kind": "goto", "room": "7005"},
             "start": 10, "end": 20, "start_location": "7705", "end_location": "7005"}]});
        ask(&mut core, SCHEDULE_SET, plan.clone()).unwrap();
        assert_eq!(
            ask(&mut core, SCHEDULE_GET, j!({"robot": "cobot1"})).unwrap(),
            plan
        );
        assert_eq!(
            ask(&mut core, SCHEDULE_GET, j!({"robot": "cobot2"})).unwrap(),
            Value::Null
        );
        assert_eq!(ask(&mut core, SCHEDULE_LIST, j!({})).unwrap(), j!([plan]));

        let state = j!({"robot": "cobot1", "stamp": 100, "floor": 7, "pose": {"x": 1.0, "y": 2.0, "theta": 0.0},
            "battery": 0.9, "status": "idle", "booking_id": null, "step": null, "progress": null, "path": []});
        assert_eq!(
            ask(&mut core, STATES_RECORD, state.clone()).unwrap(),
            j!({"stored": true})
        );
        assert_eq!(
            ask(&mut core, STATES_RECORD, state.clone()).unwrap(),
            j!({"stored": false})
        );
        let mut bad = state.clone();
        bad["battery"] = j!(1.5);
        assert_eq!(
            ask(&mut core, STATES_RECORD, bad).unwrap_err().0,
            "bad_request"
        );
        assert_eq!(
            ask(&mut core, STATES_HISTORY, j!({"robot": "cobot1"})).unwrap(),
            j!([state])
        );

        for i in 1..=8 {
            let d = 10.0 * i as f64;
            ask(&mut core, LEGS_RECORD, j!({"robot": "cobot1", "stamp": i, "distance_m": d, "duration_s": 3.0 + d / 0.5, "arrived": true})).unwrap();
        }
        ask(&mut core, LEGS_RECORD, j!({"robot": "cobot2", "stamp": 1, "distance_m": 10.0, "duration_s": 12.0, "arrived": true})).unwrap();
        let fits: Vec<TravelFit> =
            serde_json::from_value(ask(&mut core, LEGS_FIT, j!({})).unwrap()).unwrap();
        assert_eq!(fits.len(), 2);
        assert_eq!(fits[0].robot, "cobot1");
        assert_eq!(fits[0].method, FitMethod::TheilSen);
        assert!((fits[0].speed_mps - 0.5).abs() < 1e-9);
        assert!((fits[0].intercept_s - 3.0).abs() < 1e-9);
        assert_eq!(fits[1].method, FitMethod::Nominal);
        assert_eq!(fits[1].legs_total, 1);
        let one: Vec<TravelFit> = serde_json::from_value(
            ask(
                &mut core,
                LEGS_FIT,
                j!({"robot": "cobot9", "nominal_speed_mps": 0.7}),
            )
            .unwrap(),
        )
        .unwrap();
        assert_eq!(one[0].method, FitMethod::Nominal);
        assert_eq!(one[0].speed_mps, 0.7);
        let legs = ask(&mut core, LEGS_LIST, j!({"robot": "cobot1", "limit": 3})).unwrap();
        assert_eq!(legs.as_array().unwrap().len(), 3);
        assert_eq!(legs[0]["stamp"], 8);
    }

    #[test]
    fn typed_requests_round_trip_through_handle() {
        let (_d, mut core) = core();
        let req = KbaseRequest::ListBookings(ListBookings::default());
        let reply: KbaseReply<Vec<Booking>> =
            serde_json::from_slice(&core.handle(req.suffix(), &req.body(), SimTime(0))).unwrap();
        assert_eq!(reply.into_result().unwrap(), vec![]);
    }
}
