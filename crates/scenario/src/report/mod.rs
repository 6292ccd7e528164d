//! The report of a run: each booking with its request, what it got, its final status and
//! scheduled and actual times; each robot's distance; collisions; navigation legs; and every
//! expectation with whether it held. Built from what was recorded, with no I/O.

mod bookings;
mod model;
mod per_booking;
mod robots;
mod status;
mod text;
mod whole_run;

pub use model::{
    BookResult, BookingReport, CollisionReport, EndedAt, ExpectResult, FinalBooking, Inputs,
    LocErrorReport, Report, RobotReport, Summary,
};
use status::fmt;

/// Builds the report and checks every expectation: those of each request, of each
/// `[[expect]]`, then of the whole run.
pub fn build(i: Inputs<'_>) -> Report {
    let sc = i.scenario;
    let mut exps = Vec::new();
    let (bookings, summary) = bookings::reports(&i, &mut exps);
    let mut follows = Vec::new();
    per_booking::check(&i, &bookings, &mut exps, &mut follows);
    whole_run::check(&i, &bookings, &summary, &mut exps);
    let sim_minutes = match (i.record.first, i.record.last) {
        (Some(a), Some(b)) => b.secs_since(a) / 60.0,
        _ => 0.0,
    };
    Report {
        scenario: sc.name.clone(),
        description: sc.description.clone(),
        mode: i.mode.to_string(),
        bus: String::new(),
        seed: sc.seed,
        rtf: sc.rtf,
        start: fmt(sc.start),
        sim_end: i.record.last.map(fmt),
        sim_minutes,
        wall_s: i.wall_s,
        passed: exps.iter().all(|e| e.ok),
        expectations: exps,
        summary,
        bookings,
        robots: robots::reports(sc, i.record),
        collisions: robots::collisions(i.record),
        legs: i.legs.to_vec(),
        follows,
        figures: Vec::new(),
        ended: String::new(),
        trajectory_data: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use umr_interface::timefmt;
    use umr_msgs::kbase::NavLeg;
    use umr_msgs::{BookingEvent, BookingStatus, SimTime};

    use super::*;
    use crate::file::test_scenario as scenario;
    use crate::file::Scenario;
    use crate::follow::{FollowLog, Truth};
    use crate::record::Recorder;

    const WATER: &str = r#"
[[book]]
label = "water"
at = "18:36"
user = "alice"
request = { kind = "transport", from = "7705", to = "7005", object = "a bottle of water", when = { asap = true } }

[[expect]]
booking = "water"
status = ["completed"]
followed_live = true
"#;

    fn t(s: &str) -> SimTime {
        timefmt::parse_rfc3339(s).unwrap()
    }

    /// The booking made and completed by cobot1 from 18:40 to 18:41.
    fn inputs_for<'a>(
        sc: &'a Scenario,
        booked: &'a [Option<BookResult>],
        finals: &'a BTreeMap<u64, FinalBooking>,
        record: &'a Recorder,
        follows: &'a BTreeMap<String, FollowLog>,
        truth: Option<&'a Truth>,
    ) -> Inputs<'a> {
        Inputs {
            scenario: sc,
            mode: "test",
            wall_s: 1.0,
            booked,
            finals,
            finals_read: true,
            legs: &[],
            record,
            prompts_seen: 0,
            prompts_answered: 0,
            follows,
            truth,
        }
    }

    fn made() -> (Vec<Option<BookResult>>, BTreeMap<u64, FinalBooking>) {
        let booked = vec![Some(BookResult {
            result: "fits".into(),
            http_status: 201,
            booking_id: Some(12),
            detail: None,
            planned_robot: Some("cobot1".into()),
            planned_start: None,
            planned_end: None,
            requested_at: "2026-12-14T18:36:00Z".into(),
        })];
        let finals = BTreeMap::from([(
            12,
            FinalBooking {
                id: 12,
                user: "alice".into(),
                status: "completed".into(),
                outcome: Some("success".into()),
                robot: Some("cobot1".into()),
                actual_start: Some("2026-12-14T18:40:00Z".into()),
                actual_end: Some("2026-12-14T18:41:00Z".into()),
                ..FinalBooking::default()
            },
        )]);
        (booked, finals)
    }

    #[test]
    fn followed_live_fails_when_she_saw_nothing_and_passes_on_a_live_feed() {
        let sc = scenario(WATER);
        let (booked, finals) = made();
        let record = Recorder::default();
        let mut truth = Truth::default();
        let mut log = FollowLog::new("alice");
        let t0 = t("2026-12-14T18:40:00Z");
        for i in 0..=600 {
            let at = t0.plus_secs(i as f64 * 0.1);
            let x = 20.0 + 0.05 * i as f64;
            truth.add(
                "cobot1",
                crate::follow::TruthPoint {
                    t: at,
                    floor: 7,
                    x,
                    y: 44.0,
                },
            );
            if i % 5 == 0 {
                let data = serde_json::json!({"state": {
                    "robot": "cobot1", "stamp": at.0, "floor": 7,
                    "pose": {"x": x, "y": 44.0, "theta": 0.0}, "battery": 0.9,
                    "status": "executing", "booking_id": 12, "step": null,
                    "progress": "Going to 7705 to pick up a bottle of water", "path": []}});
                log.event(at, "robot", &data.to_string());
            }
        }
        let empty = BTreeMap::from([("alice".to_string(), FollowLog::new("alice"))]);
        let r = build(inputs_for(
            &sc,
            &booked,
            &finals,
            &record,
            &empty,
            Some(&truth),
        ));
        let e = r
            .expectations
            .iter()
            .find(|e| e.what.contains("followed"))
            .unwrap();
        assert!(!e.ok && e.checked, "{e:?}");
        assert!(
            e.detail.contains("no update of cobot1 reached alice"),
            "{e:?}"
        );
        assert!(!r.passed);

        let logs = BTreeMap::from([("alice".to_string(), log)]);
        let r = build(inputs_for(
            &sc,
            &booked,
            &finals,
            &record,
            &logs,
            Some(&truth),
        ));
        assert!(r.passed, "{:?}", r.expectations);
        assert_eq!(r.follows.len(), 1);
        assert_eq!(r.follows[0].updates, 121);
        assert!(r.follows[0].task_text_seen);
    }

    /// Five bookings (one completed, one failed for a low battery, one refused that was to fit,
    /// one never made, one gone by the end), a collision of each kind, a robot that charged, and
    /// every kind of expectation: the whole report, pinned.
    const RICH: &str = r#"
[[book]]
label = "water"
at = "18:36"
user = "alice"
request = { kind = "transport", from = "7705", to = "7005", object = "a bottle of water", when = { asap = true } }
[[book]]
label = "visit"
at = "18:37"
user = "bob"
request = { kind = "goto", room = "7024", when = { asap = true } }
[[book]]
label = "crowded"
at = "18:38"
user = "bob"
request = { kind = "goto", room = "7024", when = { asap = true } }
[[book]]
label = "late"
at = "19:20"
user = "alice"
request = { kind = "goto", room = "7024", when = { asap = true } }
expect = "does_not_fit"
[[book]]
label = "lost"
at = "18:39"
user = "alice"
request = { kind = "goto", room = "7024", when = { asap = true } }
expect = "any"
[[expect]]
booking = "water"
status = ["completed"]
robot = "cobot1"
outcome_contains = "SUCC"
start_before = "18:45"
end_before = "18:41"
start_after = "18:39"
[[expect]]
booking = "*"
status = ["completed", "aborted"]
robot = "cobot2"
[[expect]]
booking = "crowded"
start_before = "18:50"
[[expect]]
booking = "visit"
outcome_contains = "reserve"
followed_live = true
[expect_all]
max_collisions = 0
min_completed = 2
min_success_rate = 0.5
min_outcomes = { "low battery" = 1, "blocked" = 1 }
"#;

    /// What the five bookings of [`RICH`] got (in the order they are made) and how the three
    /// accepted ones ended (one is not listed at the end).
    fn rich_booked() -> (Vec<Option<BookResult>>, BTreeMap<u64, FinalBooking>) {
        let res = |id: Option<u64>, result: &str, status: u16, robot: Option<&str>| {
            Some(BookResult {
                result: result.into(),
                http_status: status,
                booking_id: id,
                detail: (status != 201).then(|| "no robot is free then".into()),
                planned_robot: robot.map(String::from),
                planned_start: robot.map(|_| "2026-12-14T18:40:00Z".into()),
                planned_end: None,
                requested_at: "2026-12-14T18:36:00Z".into(),
            })
        };
        let booked = vec![
            res(Some(12), "fits", 201, Some("cobot1")),
            res(Some(13), "fits", 201, Some("cobot2")),
            res(None, "does_not_fit", 409, None),
            None,
            res(Some(14), "fits", 201, Some("cobot2")),
        ];
        let fin =
            |id: u64, user: &str, status: &str, outcome: Option<&str>, robot: &str| FinalBooking {
                id,
                user: user.into(),
                status: status.into(),
                outcome: outcome.map(String::from),
                robot: Some(robot.into()),
                actual_start: Some("2026-12-14T18:40:00Z".into()),
                actual_end: Some("2026-12-14T18:41:00Z".into()),
                ..FinalBooking::default()
            };
        let finals = BTreeMap::from([
            (12, fin(12, "alice", "completed", Some("success"), "cobot1")),
            (
                13,
                fin(
                    13,
                    "bob",
                    "failed",
                    Some("low battery: battery at 14% is below the 15% reserve"),
                    "cobot2",
                ),
            ),
        ]);
        (booked, finals)
    }

    /// Cobot1 driving, two collisions (one its doing), cobot2 charging, localization errors and
    /// booking changes.
    fn rich_record() -> Recorder {
        let mut record = Recorder::default();
        record.clock(t("2026-12-14T18:35:00Z"));
        record.clock(t("2026-12-14T18:50:30Z"));
        let odom = |x: f64, vx: f64| umr_msgs::Odometry {
            stamp: t("2026-12-14T18:40:00Z"),
            floor: 7,
            pose: umr_msgs::Pose {
                x,
                y: 44.0,
                theta: 0.0,
            },
            velocity: umr_msgs::Twist {
                vx,
                vy: 0.0,
                omega: 0.0,
            },
        };
        for k in 0..=20 {
            record.ground_truth("cobot1", &odom(20.0 + k as f64 * 0.5, 0.5));
        }
        let hit = |x: f64, with: &str| umr_msgs::Collision {
            stamp: t("2026-12-14T18:41:00Z"),
            floor: 7,
            x,
            y: 44.0,
            with: with.into(),
        };
        record.collision("cobot1", hit(30.5, "wall"));
        record.collision("cobot1", hit(29.5, "person:p1"));
        record.battery("cobot2", 0.5);
        record.battery("cobot2", 0.14);
        record.battery("cobot2", 0.2);
        record.charging("cobot2", true, t("2026-12-14T18:45:00Z"));
        record.last_status.insert(
            "cobot2".into(),
            (umr_msgs::RobotStatus::Charging, t("2026-12-14T18:50:00Z")),
        );
        record
            .loc_errors
            .insert("cobot1".into(), vec![0.01, 0.02, 0.1]);
        let ev = |id: u64, status, at: &str| BookingEvent {
            booking_id: id,
            user: "bob".into(),
            status,
            robot: None,
            planned_start: None,
            planned_end: None,
            detail: Some("why".into()),
            stamp: t(at),
        };
        record.booking(&ev(13, BookingStatus::Scheduled, "2026-12-14T18:37:00Z"));
        record.booking(&ev(13, BookingStatus::Executing, "2026-12-14T18:40:00Z"));
        record.booking(&ev(13, BookingStatus::Failed, "2026-12-14T18:41:00Z"));
        record.booking(&ev(14, BookingStatus::Completed, "2026-12-14T18:44:00Z"));
        record
    }

    fn rich_report() -> Report {
        let sc = scenario(RICH);
        let (booked, finals) = rich_booked();
        let record = rich_record();
        let legs = vec![NavLeg {
            robot: "cobot1".into(),
            booking_id: Some(12),
            stamp: t("2026-12-14T18:41:00Z"),
            distance_m: 30.0,
            duration_s: 90.0,
            arrived: true,
        }];
        let follows = BTreeMap::new();
        let mut i = inputs_for(&sc, &booked, &finals, &record, &follows, None);
        i.legs = &legs;
        i.prompts_seen = 3;
        i.prompts_answered = 2;
        build(i)
    }

    #[test]
    fn the_whole_report_is_pinned() {
        let r = rich_report();
        let got = format!(
            "{}\n{}",
            serde_json::to_string_pretty(&r).unwrap(),
            r.text()
        );
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("src/report/testdata/rich-report.txt");
        if std::env::var_os("UMR_PIN_WRITE").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &got).unwrap();
        }
        let want = std::fs::read_to_string(&path).unwrap();
        assert!(got == want, "the report changed; got:\n{got}");
    }

    #[test]
    fn min_outcomes_counts_the_reasons_of_failures() {
        let sc = scenario(
            "[[book]]\nlabel = \"v\"\nat = \"18:36\"\nuser = \"bob\"\n\
             request = { kind = \"goto\", room = \"7024\", when = { asap = true } }\n\
             [expect_all]\nmin_outcomes = { \"low battery\" = 1 }\n",
        );
        let (booked, mut finals) = made();
        let record = Recorder::default();
        let ok = |finals: &BTreeMap<u64, FinalBooking>| {
            let r = build(inputs_for(
                &sc,
                &booked,
                finals,
                &record,
                &BTreeMap::new(),
                None,
            ));
            let e = r
                .expectations
                .iter()
                .find(|e| e.what.contains("low battery"))
                .unwrap()
                .clone();
            e.ok
        };
        assert!(!ok(&finals), "a completed booking is no low battery");
        let f = finals.get_mut(&12).unwrap();
        f.status = "failed".into();
        f.outcome = Some("low battery: battery at 14% is below the 15% reserve".into());
        assert!(ok(&finals));
    }
}
