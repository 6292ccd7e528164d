//! The scheduling core against the real KBase core (SQLite in a temp folder), with scripted
//! robots: booking, conflicts with proposals, cancels, several robots, robots going offline,
//! overruns, restarts, and bad requests.

use umr_agent::{Core, Input, Output, QueryId};
use umr_kbase::core::KbaseCore;
use umr_kbase::store::Store;
use umr_msgs::kbase::{Booking, KbaseReply};
use umr_msgs::*;
use umr_scheduling::{RobotSetup, SchedulingCore, Settings, TravelTable};
use umr_travel::Spot;

fn table() -> TravelTable {
    let names = ["dock-1", "dock-2", "7705", "7005", "7101"];
    let pos: [(f64, f64); 5] = [
        (0.0, 0.0),
        (80.0, 0.0),
        (10.0, 0.0),
        (60.0, 0.0),
        (30.0, 20.0),
    ];
    // A straight corridor-ish floor: 1 m/s, rounded.
    let secs = pos
        .iter()
        .map(|a| {
            pos.iter()
                .map(|b| ((a.0 - b.0).hypot(a.1 - b.1)).round() as i64)
                .collect()
        })
        .collect();
    TravelTable::new(
        names.iter().map(|s| s.to_string()).collect(),
        pos.iter()
            .map(|p| Spot {
                floor: 7,
                x: p.0,
                y: p.1,
            })
            .collect(),
        secs,
    )
}

struct World {
    sched: SchedulingCore,
    kbase: KbaseCore,
    now: SimTime,
    next_query: u64,
    replies: Vec<(QueryId, Vec<u8>)>,
    published: Vec<(String, Vec<u8>)>,
    _dir: tempfile::TempDir,
}

const T0: i64 = 1_797_273_300_000; // 2026-12-14 18:35 UTC

fn robots(n: usize) -> Vec<RobotSetup> {
    (1..=n)
        .map(|i| RobotSetup {
            id: format!("cobot{i}"),
            dock: format!("dock-{i}"),
        })
        .collect()
}

impl World {
    fn new(n_robots: usize) -> World {
        let dir = tempfile::tempdir().unwrap();
        Self::with_dir(dir, n_robots)
    }

    fn with_dir(dir: tempfile::TempDir, n_robots: usize) -> World {
        let store = Store::open(dir.path().join("kbase.sqlite")).unwrap();
        let mut w = World {
            sched: SchedulingCore::new(table(), &robots(n_robots), Settings::default()),
            kbase: KbaseCore::new(store, 0.75),
            now: SimTime(T0),
            next_query: 0,
            replies: Vec::new(),
            published: Vec::new(),
            _dir: dir,
        };
        w.input(Input::Start);
        for i in 1..=n_robots {
            w.set_online(&format!("cobot{i}"), true);
        }
        w
    }

    /// Feeds one input and carries out every output, answering KBase gets with the real core.
    fn input(&mut self, input: Input) {
        for o in umr_kbase::harness::drive(&mut self.sched, &mut self.kbase, self.now, input) {
            match o {
                Output::Get { selector, .. } => panic!("a get outside the KBase: {selector}"),
                Output::Reply { query, payload, .. } => self.replies.push((query, payload)),
                Output::Publish { key, payload, .. } => self.published.push((key, payload)),
                _ => {}
            }
        }
    }

    fn set_online(&mut self, robot: &str, alive: bool) {
        self.input(Input::Liveliness {
            key: keys::alive("robot-manager", robot),
            alive,
        });
    }

    fn ask<T: serde::de::DeserializeOwned>(
        &mut self,
        key: &str,
        body: &impl serde::Serialize,
    ) -> T {
        self.next_query += 1;
        let id = QueryId(self.next_query);
        self.input(Input::Query {
            id,
            key: key.into(),
            payload: encode(body),
        });
        let (_, payload) = self
            .replies
            .iter()
            .rev()
            .find(|(q, _)| *q == id)
            .cloned()
            .unwrap_or_else(|| panic!("no reply to {key}"));
        serde_json::from_slice(&payload).unwrap()
    }

    fn book(&mut self, user: &str, spec: TaskSpec, when: TimeRequest) -> QuoteReply {
        let req = BookingRequest {
            user: user.into(),
            spec,
            when,
        };
        self.ask(keys::SCHEDULING_BOOK, &req)
    }

    fn quote(&mut self, spec: TaskSpec, when: TimeRequest) -> QuoteReply {
        let req = BookingRequest {
            user: "alice".into(),
            spec,
            when,
        };
        self.ask(keys::SCHEDULING_QUOTE, &req)
    }

    fn cancel(&mut self, user: &str, id: u64, admin: bool) -> CancelReply {
        self.ask(
            keys::SCHEDULING_CANCEL,
            &CancelRequest {
                booking_id: id,
                user: user.into(),
                admin,
            },
        )
    }

    fn stored(&mut self, id: u64) -> Booking {
        let reply = self.kbase.handle_key(
            "umr/kbase/bookings/get",
            &encode(&kbase::GetBooking { booking_id: id }),
            self.now,
        );
        let rec: KbaseReply<kbase::BookingRecord> = serde_json::from_slice(&reply).unwrap();
        rec.into_result().unwrap().booking
    }

    fn last_plan(&self, robot: &str) -> RobotPlan {
        let key = keys::schedule(robot);
        let (_, p) = self
            .published
            .iter()
            .rev()
            .find(|(k, _)| *k == key)
            .expect("a plan was published");
        serde_json::from_slice(p).unwrap()
    }

    fn advance(&mut self, secs: f64) {
        self.now = self.now.plus_secs(secs);
    }
}

fn water() -> TaskSpec {
    TaskSpec::Transport {
        from: "7705".into(),
        to: "7005".into(),
        object: "a bottle of water".into(),
    }
}

fn goto(room: &str) -> TaskSpec {
    TaskSpec::GoToRoom { room: room.into() }
}

fn fits(r: &QuoteReply) -> (u64, String, SimTime, SimTime) {
    match r {
        QuoteReply::Fits {
            booking_id,
            robot,
            start,
            end,
        } => (booking_id.unwrap_or(0), robot.clone(), *start, *end),
        other => panic!("expected fits, got {other:?}"),
    }
}

#[test]
fn the_papers_running_example_is_booked_asap_and_stored() {
    let mut w = World::new(1);
    let quote = w.quote(water(), TimeRequest::Asap);
    let (_, robot, qs, _) = fits(&quote);
    assert_eq!(robot, "cobot1");
    let reply = w.book("alice", water(), TimeRequest::Asap);
    let (id, robot, start, end) = fits(&reply);
    assert!(id > 0);
    assert_eq!(robot, "cobot1");
    assert_eq!(start, qs, "the quote and the booking agree");
    // ASAP: as soon as the robot can drive from its dock to 7705 (10 s) after the lead (30 s).
    assert_eq!(start, SimTime(T0).plus_secs(30.0));
    // Load 90 s + drive 50 s + unload 90 s.
    assert_eq!(end, start.plus_secs(230.0));
    let b = w.stored(id);
    assert_eq!(b.status, BookingStatus::Scheduled);
    assert_eq!(b.planned_start, Some(start));
    assert_eq!(b.robot.as_deref(), Some("cobot1"));
    let plan = w.last_plan("cobot1");
    assert_eq!(plan.tasks.len(), 1);
    assert_eq!(plan.tasks[0].booking_id, id);
    assert_eq!(plan.tasks[0].spec, water());
    assert_eq!(plan.tasks[0].user, "alice");
}

#[test]
fn a_colliding_request_is_refused_with_conflicts_and_proposals_that_fit() {
    let mut w = World::new(1);
    // A live clock is at some fraction of a second (the proposals are exact times).
    w.advance(0.25);
    let at = SimTime(T0).plus_secs(3600.0);
    let (first, _, _, _) = fits(&w.book("alice", water(), TimeRequest::At(at)));
    let second = w.book("bob", goto("7101"), TimeRequest::At(at.plus_secs(60.0)));
    let QuoteReply::DoesNotFit {
        reason,
        conflicts,
        proposals,
    } = second
    else {
        panic!("expected does-not-fit, got {second:?}");
    };
    assert_eq!(conflicts, vec![first]);
    assert!(reason.contains(&format!("#{first}")), "{reason}");
    assert!(!proposals.is_empty());
    assert!(proposals.windows(2).all(|p| p[0] < p[1]), "earliest first");
    for p in &proposals {
        assert_eq!(p.0 % 600_000, 0, "on the 10-minute grid");
        let (_, _, s, _) = fits(&w.quote(goto("7101"), TimeRequest::At(*p)));
        assert_eq!(s, *p);
    }
    // Accepted bookings never move to make room: the first one is still where it was.
    assert_eq!(w.stored(first).planned_start, Some(at));
}

#[test]
fn two_robots_share_simultaneous_requests() {
    let mut w = World::new(2);
    let at = SimTime(T0).plus_secs(1800.0);
    let (_, r1, _, _) = fits(&w.book("alice", goto("7705"), TimeRequest::At(at)));
    let (_, r2, _, _) = fits(&w.book("bob", goto("7005"), TimeRequest::At(at)));
    assert_ne!(r1, r2);
    assert_eq!(w.last_plan("cobot1").tasks.len(), 1);
    assert_eq!(w.last_plan("cobot2").tasks.len(), 1);
}

#[test]
fn cancels_are_checked_and_stored() {
    let mut w = World::new(1);
    let (id, _, _, _) = fits(&w.book("alice", water(), TimeRequest::Asap));
    assert!(matches!(
        w.cancel("bob", id, false),
        CancelReply::Refused {
            kind: CancelRefusal::Forbidden,
            ..
        }
    ));
    assert_eq!(
        w.cancel("alice", id, false),
        CancelReply::Cancelled {
            booking_id: id,
            was_executing: false
        }
    );
    assert_eq!(w.stored(id).status, BookingStatus::Cancelled);
    assert!(w.last_plan("cobot1").tasks.is_empty());
    assert!(matches!(
        w.cancel("alice", id, false),
        CancelReply::Refused {
            kind: CancelRefusal::AlreadyOver,
            ..
        }
    ));
    assert!(matches!(
        w.cancel("alice", 999, false),
        CancelReply::Refused {
            kind: CancelRefusal::NotFound,
            ..
        }
    ));
    // An admin may cancel anyone's.
    let (id2, _, _, _) = fits(&w.book("bob", goto("7101"), TimeRequest::Asap));
    assert!(matches!(
        w.cancel("admin", id2, true),
        CancelReply::Cancelled { .. }
    ));
    // The cancel went out as a booking event (the executing manager aborts on it).
    let events: Vec<BookingEvent> = w
        .published
        .iter()
        .filter(|(k, _)| k == keys::BOOKING_EVENTS)
        .map(|(_, p)| serde_json::from_slice(p).unwrap())
        .collect();
    assert!(events
        .iter()
        .any(|e| e.booking_id == id && e.status == BookingStatus::Cancelled));
}

#[test]
fn a_robot_going_offline_moves_its_tasks_or_they_are_abandoned() {
    let mut w = World::new(2);
    let at = SimTime(T0).plus_secs(1800.0);
    let (a, ra, _, _) = fits(&w.book("alice", goto("7705"), TimeRequest::At(at)));
    let (b, rb, _, _) = fits(&w.book("bob", goto("7005"), TimeRequest::At(at)));
    assert_ne!(ra, rb);
    // One robot goes away: within the grace period nothing moves (a restart is not a loss) …
    w.set_online(&ra, false);
    assert_eq!(w.stored(a).status, BookingStatus::Scheduled);
    assert_eq!(w.stored(b).status, BookingStatus::Scheduled);
    // … after it, only one of the two simultaneous tasks can stay.
    w.advance(61.0);
    w.input(Input::Timer { id: 4 });
    let sa = w.stored(a).status;
    let sb = w.stored(b).status;
    let statuses = [sa, sb];
    assert!(statuses.contains(&BookingStatus::Aborted), "{statuses:?}");
    assert!(statuses.contains(&BookingStatus::Scheduled), "{statuses:?}");
    let kept = if sa == BookingStatus::Scheduled { a } else { b };
    assert_eq!(w.stored(kept).robot.as_deref(), Some(rb.as_str()));
    let lost = if kept == a { b } else { a };
    let why = w.stored(lost).failure_detail.unwrap();
    assert!(why.contains(&format!("{ra} went offline")), "{why}");
    // With flexible windows both move to the remaining robot instead.
    let mut w = World::new(2);
    let win = TimeRequest::Window(at, at.plus_secs(3600.0));
    let (a, _, _, _) = fits(&w.book("alice", goto("7705"), win.clone()));
    let (b, _, _, _) = fits(&w.book("bob", goto("7005"), win));
    w.set_online("cobot1", false);
    w.advance(61.0);
    w.input(Input::Timer { id: 4 });
    for id in [a, b] {
        let s = w.stored(id);
        assert_eq!(s.status, BookingStatus::Scheduled, "#{id}");
        assert_eq!(s.robot.as_deref(), Some("cobot2"), "#{id}");
    }
}

/// Replans happen at any fraction of a second (a task event, a robot lost); an exact-time
/// booking must not read as passed because `now` is not on a whole second.
#[test]
fn an_exact_time_booking_survives_a_replan_at_a_fraction_of_a_second() {
    let mut w = World::new(2);
    w.advance(0.3);
    let at = SimTime(T0).plus_secs(1800.0);
    let (a, _, start, _) = fits(&w.book("alice", goto("7705"), TimeRequest::At(at)));
    assert_eq!(start, at);
    // A replan 61.4 s later: cobot2 went offline past the grace period.
    w.set_online("cobot2", false);
    w.advance(61.1);
    w.input(Input::Timer { id: 4 });
    let s = w.stored(a);
    assert_eq!(s.status, BookingStatus::Scheduled, "{:?}", s.failure_detail);
    assert_eq!(s.planned_start, Some(at));
}

#[test]
fn an_overrun_reschedules_the_next_task_or_abandons_it() {
    let mut w = World::new(1);
    let (first, _, start, end) = fits(&w.book("alice", water(), TimeRequest::Asap));
    let later = end.plus_secs(120.0);
    let (flexible, _, _, _) = fits(&w.book(
        "bob",
        goto("7101"),
        TimeRequest::Window(later, later.plus_secs(3600.0)),
    ));
    let (exact, _, _, _) = fits(&w.book(
        "carol",
        goto("7005"),
        TimeRequest::At(later.plus_secs(1200.0)),
    ));
    w.now = start;
    w.input(Input::Message {
        key: keys::robot_task_event("cobot1"),
        payload: encode(&TaskEvent::Accepted {
            booking_id: first,
            stamp: start,
        }),
    });
    // The first task runs 40 minutes over its plan.
    w.now = end.plus_secs(2400.0);
    w.input(Input::Timer { id: 1 });
    let f = w.stored(flexible);
    assert_eq!(f.status, BookingStatus::Scheduled);
    assert!(f.planned_start.unwrap() > w.now, "moved after the overrun");
    assert_eq!(w.stored(exact).status, BookingStatus::Aborted);
}

#[test]
fn a_restarted_scheduler_loses_nothing_that_was_confirmed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().to_path_buf();
    let at = SimTime(T0).plus_secs(3600.0);
    let id = {
        let mut w = World::with_dir(tempfile::TempDir::new_in(&path).unwrap(), 1);
        let dir_path = w._dir.path().to_path_buf();
        let (id, _, _, _) = fits(&w.book("alice", water(), TimeRequest::At(at)));
        drop(w.sched);
        // A new scheduling core on the same store.
        let store = Store::open(dir_path.join("kbase.sqlite")).unwrap();
        w.kbase = KbaseCore::new(store, 0.75);
        w.sched = SchedulingCore::new(table(), &robots(1), Settings::default());
        w.published.clear();
        w.input(Input::Start);
        w.set_online("cobot1", true);
        let plan = w.last_plan("cobot1");
        assert_eq!(plan.tasks.len(), 1);
        assert_eq!(plan.tasks[0].booking_id, id);
        assert_eq!(plan.tasks[0].start, at);
        // And the slot is still taken.
        assert!(matches!(
            w.quote(goto("7101"), TimeRequest::At(at)),
            QuoteReply::DoesNotFit { .. }
        ));
        id
    };
    assert!(id > 0);
}

#[test]
fn bad_requests_get_clear_errors() {
    let mut w = World::new(1);
    let invalid = |r: QuoteReply| match r {
        QuoteReply::Invalid { error } => error,
        other => panic!("expected invalid, got {other:?}"),
    };
    let e = invalid(w.quote(goto("9999"), TimeRequest::Asap));
    assert!(e.contains("9999"), "{e}");
    let e = invalid(w.quote(goto("7705"), TimeRequest::At(SimTime(T0 - 60_000))));
    assert!(e.contains("past"), "{e}");
    // A body that is not a booking request at all.
    w.next_query += 1;
    let id = QueryId(w.next_query);
    w.input(Input::Query {
        id,
        key: keys::SCHEDULING_BOOK.into(),
        payload:
            br#"{"user":"alice","spec":{"kind":"goto","room":"7705"},"when":{"window":[10,5]}}"#
                .to_vec(),
    });
    let (_, p) = w.replies.iter().find(|(q, _)| *q == id).unwrap();
    let r: QuoteReply = serde_json::from_slice(p).unwrap();
    assert!(invalid(r).contains("window"));
    // No robot online: refused, saying so.
    w.set_online("cobot1", false);
    w.advance(61.0);
    match w.quote(goto("7705"), TimeRequest::Asap) {
        QuoteReply::DoesNotFit { reason, .. } => assert!(reason.contains("no robot"), "{reason}"),
        other => panic!("{other:?}"),
    }
    let _ = w.now;
    w.advance(1.0);
}

#[test]
fn the_default_maps_travel_table_covers_the_papers_rooms() {
    let map = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../maps/office.toml");
    let t = TravelTable::from_map(&map).unwrap();
    let (a, b) = (t.index("7705").unwrap(), t.index("7005").unwrap());
    assert!(t.secs(a, b) > 0 && t.secs(a, b) == t.secs(b, a));
    assert_eq!(t.secs(a, a), 0);
    // The nearest named location to 7705's own stop is 7705.
    let dock = t.index("dock-1").expect("the default map has dock-1");
    assert!(t.secs(dock, a) > 0);
    // Lengths come with the table: at the nominal speed they give back its drive times.
    let nominal = t.length_m(a, b) / t.nominal_speed_mps();
    assert!(
        (nominal.ceil() as i64 - t.secs(a, b)).abs() <= 1,
        "{nominal}"
    );
    // A slow robot's table of this map is a valid scheduling matrix (shortest paths).
    let fit = kbase::TravelFit {
        robot: "cobot1".into(),
        method: kbase::FitMethod::TheilSen,
        intercept_s: 3.0,
        speed_mps: 0.3,
        legs_total: 20,
        legs_used: 20,
        outliers: 0,
        median_abs_error_s: 1.0,
        inlier_rmse_s: 1.0,
        nominal_median_abs_error_s: 10.0,
        note: None,
    };
    let slow = t.calibrated(&fit);
    assert!(slow.secs(a, b) > t.secs(a, b));
    let inst = umr_schedule::Instance {
        name: None,
        locations: slow.names().to_vec(),
        travel_s: slow.matrix().to_vec(),
        robots: None,
        tasks: vec![],
        objective: umr_schedule::Objective::SumStart,
    };
    inst.validate().unwrap();
}

#[test]
fn its_declarations_are_valid_key_expressions() {
    let core = SchedulingCore::new(table(), &robots(1), Settings::default());
    let d = core.declarations();
    for k in d
        .subscriptions
        .iter()
        .chain(&d.queryables)
        .chain(&d.liveliness_subscriptions)
    {
        umr_keyexpr::KeyExpr::new(k.as_str()).unwrap_or_else(|e| panic!("{k}: {e}"));
    }
}

// ----- travel-time calibration, batteries, and the rest of the issue's list -----

impl World {
    /// The KBase records six legs of `robot` at `speed` m/s (5 s overhead each); the robot then
    /// reports a leg, and the next fit refresh (30 s later) brings the new fit.
    fn drive_legs(&mut self, robot: &str, speed: f64) {
        for d in [10.0, 20.0, 30.0, 40.0, 50.0, 60.0] {
            let leg = kbase::NavLeg {
                robot: robot.into(),
                booking_id: None,
                stamp: self.now,
                distance_m: d,
                duration_s: d / speed,
                arrived: true,
            };
            let reply =
                self.kbase
                    .handle_key(&keys::kbase(kbase::LEGS_RECORD), &encode(&leg), self.now);
            let r: KbaseReply<kbase::Written> = serde_json::from_slice(&reply).unwrap();
            r.into_result().unwrap();
        }
        self.input(Input::Message {
            key: keys::robot_task_event(robot),
            payload: encode(&TaskEvent::Leg {
                booking_id: 0,
                stamp: self.now,
                distance_m: 60.0,
                duration_s: 60.0 / speed,
                arrived: true,
            }),
        });
        self.advance(30.0);
        self.input(Input::Timer { id: 5 });
    }

    fn state(&mut self, robot: &str, x: f64, y: f64, battery: f64, status: RobotStatus) {
        let s = RobotState {
            robot: robot.into(),
            stamp: self.now,
            floor: 7,
            pose: Pose { x, y, theta: 0.0 },
            battery,
            status,
            booking_id: None,
            step: None,
            progress: None,
            path: vec![],
        };
        self.input(Input::Message {
            key: keys::robot_state(robot),
            payload: encode(&s),
        });
    }

    fn accepted(&mut self, robot: &str, booking_id: u64) {
        self.input(Input::Message {
            key: keys::robot_task_event(robot),
            payload: encode(&TaskEvent::Accepted {
                booking_id,
                stamp: self.now,
            }),
        });
    }

    fn events(&self) -> Vec<BookingEvent> {
        self.published
            .iter()
            .filter(|(k, _)| k == keys::BOOKING_EVENTS)
            .map(|(_, p)| serde_json::from_slice(p).unwrap())
            .collect()
    }
}

#[test]
fn a_slower_robot_gets_longer_travel_once_its_legs_are_fitted() {
    let mut w = World::new(1);
    // Nominal (1 m/s in this table): dock-1 → 7101 is 36 s.
    let (_, _, s, _) = fits(&w.quote(goto("7101"), TimeRequest::Asap));
    assert_eq!(s, w.now.plus_secs(36.0));
    let (id, _, start, _) = fits(&w.book("alice", goto("7101"), TimeRequest::Asap));
    assert_eq!(start, w.now.plus_secs(36.0));
    assert!(w.sched.travel_fit("cobot1").is_none());
    // Its legs say 0.5 m/s: the fit arrives and the booking is moved, stored and published.
    w.drive_legs("cobot1", 0.5);
    let fit = w.sched.travel_fit("cobot1").expect("a fit");
    assert_eq!(fit.method, kbase::FitMethod::TheilSen);
    assert!((fit.speed_mps - 0.5).abs() < 1e-9, "{fit:?}");
    let moved = w.now.plus_secs(72.0);
    assert_eq!(w.stored(id).planned_start, Some(moved));
    assert_eq!(w.last_plan("cobot1").tasks[0].start, moved);
    // A new quote pays the slow drive too: after the booking (60 s), 7101 → 7005 is 36 s at
    // 1 m/s, 72 s at 0.5.
    let (_, _, s, _) = fits(&w.quote(goto("7005"), TimeRequest::Asap));
    assert_eq!(s, moved.plus_secs(60.0 + 72.0));
    // A transport's own drive (7705 → 7005, 50 m) is part of its duration: 90 + 100 + 90.
    let (_, _, s, e) = fits(&w.quote(water(), TimeRequest::Asap));
    assert_eq!(e, s.plus_secs(280.0));
}

#[test]
fn each_robot_is_timed_with_its_own_fit() {
    let mut w = World::new(2);
    w.drive_legs("cobot1", 0.5);
    // Only cobot2 (nominal speed) is left: its drive from dock-2 to 7101 is 54 s, not the
    // 108 s the slow robot would need.
    w.set_online("cobot1", false);
    w.advance(61.0);
    w.input(Input::Timer { id: 4 });
    let (_, robot, s, _) = fits(&w.quote(goto("7101"), TimeRequest::Asap));
    assert_eq!((robot.as_str(), s), ("cobot2", w.now.plus_secs(54.0)));
    // With both back, the instance is planned on the slower table (cobot2's drive from
    // dock-2 to 7005, 20 m, counts 40 s there), but cobot2's plan is timed with its own: the
    // lead (30 s) decides, not 40 s.
    w.set_online("cobot1", true);
    let (id, robot, s, _) = fits(&w.book("alice", goto("7005"), TimeRequest::Asap));
    assert_eq!((robot.as_str(), s), ("cobot2", w.now.plus_secs(30.0)));
    assert_eq!(w.stored(id).planned_start, Some(s));
    assert_eq!(w.last_plan("cobot2").tasks[0].start, s);
}

#[test]
fn a_low_battery_gets_a_charge_stop_in_the_plan_before_the_task() {
    let mut w = World::new(1);
    // At its dock with 30.5 %: a 36 s drive (1e-4/s) and a 60 s task (5e-5/s) would take it
    // below the 30 % reserve.
    w.state("cobot1", 0.0, 0.0, 0.305, RobotStatus::Idle);
    let (id, _, start, _) = fits(&w.book("alice", goto("7101"), TimeRequest::Asap));
    let plan = w.last_plan("cobot1");
    assert_eq!(plan.charges.len(), 1, "{plan:?}");
    let c = &plan.charges[0];
    assert_eq!(c.dock, "dock-1");
    assert_eq!(c.start, w.now);
    // From 30.5 % to 95 % at 1e-4 per second: 6450 s; then the drive to 7101.
    assert_eq!(c.end, c.start.plus_secs(6450.0));
    assert_eq!(start, c.end.plus_secs(36.0));
    assert_eq!(w.stored(id).planned_start, Some(start));
    // With a fuller battery there is no stop, and the republished plan drops it.
    w.state("cobot1", 0.0, 0.0, 0.9, RobotStatus::Idle);
    let (id2, _, _, _) = fits(&w.book("bob", goto("7705"), TimeRequest::Asap));
    assert!(w.last_plan("cobot1").charges.is_empty());
    assert!(w.stored(id).planned_start.unwrap() < start);
    assert!(w.stored(id2).planned_start.is_some());
    // A robot already below its reserve is still sent to charge first, not written off.
    let mut w = World::new(1);
    w.state("cobot1", 10.0, 0.0, 0.2, RobotStatus::Idle);
    let (_, _, start, _) = fits(&w.book("alice", goto("7101"), TimeRequest::Asap));
    let plan = w.last_plan("cobot1");
    assert_eq!(plan.charges.len(), 1, "{plan:?}");
    assert_eq!(
        plan.charges[0].start,
        w.now.plus_secs(10.0),
        "the drive to the dock"
    );
    assert!(start > plan.charges[0].end);
    // With the model off, the battery is left to the robot.
    let mut w = World::new(1);
    w.sched = SchedulingCore::new(
        table(),
        &robots(1),
        Settings {
            battery: umr_scheduling::BatteryModel {
                enabled: false,
                ..Default::default()
            },
            ..Settings::default()
        },
    );
    w.input(Input::Start);
    w.set_online("cobot1", true);
    w.state("cobot1", 0.0, 0.0, 0.305, RobotStatus::Idle);
    let (_, _, start, _) = fits(&w.book("alice", goto("7101"), TimeRequest::Asap));
    assert_eq!(start, w.now.plus_secs(36.0));
    assert!(w.last_plan("cobot1").charges.is_empty());
}

#[test]
fn a_draining_battery_reschedules_with_a_charge_stop() {
    let mut w = World::new(1);
    w.state("cobot1", 0.0, 0.0, 0.9, RobotStatus::Idle);
    let at = w.now.plus_secs(3.0 * 3600.0);
    let (id, _, _, _) = fits(&w.book(
        "alice",
        goto("7101"),
        TimeRequest::Window(at, at.plus_secs(3600.0)),
    ));
    assert!(w.last_plan("cobot1").charges.is_empty());
    // Small changes do nothing; a drop past the reserve's reach at the next check reschedules.
    w.state("cobot1", 0.0, 0.0, 0.88, RobotStatus::Idle);
    w.advance(30.0);
    let n = w.published.len();
    w.input(Input::Timer { id: 1 });
    assert_eq!(w.published.len(), n, "no reschedule for 2 %");
    w.state("cobot1", 0.0, 0.0, 0.305, RobotStatus::Idle);
    w.advance(30.0);
    w.input(Input::Timer { id: 1 });
    let plan = w.last_plan("cobot1");
    assert_eq!(plan.charges.len(), 1, "{plan:?}");
    assert!(plan.charges[0].end <= at);
    assert_eq!(
        w.stored(id).planned_start,
        Some(at),
        "the booking keeps its time"
    );
}

#[test]
fn a_cancel_while_executing_is_stored_and_announced_for_the_abort() {
    let mut w = World::new(1);
    let (id, _, start, _) = fits(&w.book("alice", water(), TimeRequest::Asap));
    w.now = start;
    w.accepted("cobot1", id);
    // Not bob's to cancel, even while it runs.
    assert!(matches!(
        w.cancel("bob", id, false),
        CancelReply::Refused {
            kind: CancelRefusal::Forbidden,
            ..
        }
    ));
    w.advance(20.0);
    assert_eq!(
        w.cancel("alice", id, false),
        CancelReply::Cancelled {
            booking_id: id,
            was_executing: true
        }
    );
    let b = w.stored(id);
    assert_eq!(b.status, BookingStatus::Cancelled);
    assert_eq!(b.actual_end, Some(w.now));
    assert!(w.events().iter().any(|e| e.booking_id == id
        && e.status == BookingStatus::Cancelled
        && e.robot.as_deref() == Some("cobot1")));
    assert!(w.last_plan("cobot1").tasks.is_empty());
    // The robot is free at once: the next request is not held up by the cancelled task.
    let (_, _, s, _) = fits(&w.quote(goto("7705"), TimeRequest::Asap));
    assert!(s <= w.now.plus_secs(60.0), "{s:?}");
}

#[test]
fn a_robot_lost_mid_task_has_its_later_tasks_moved_to_the_other() {
    let mut w = World::new(2);
    let at = w.now.plus_secs(600.0);
    let win = |t: SimTime| TimeRequest::Window(t, t.plus_secs(3600.0));
    let (a, ra, sa, _) = fits(&w.book("alice", water(), TimeRequest::At(at)));
    // A later task of the same robot (flexible window), and one of the other robot.
    let (b, rb, _, _) = fits(&w.book("bob", goto("7101"), TimeRequest::At(at.plus_secs(400.0))));
    assert_eq!(rb, ra, "the robot that is nearby after the transport");
    let (c, _, _, _) = fits(&w.book("carol", goto("7705"), win(at.plus_secs(2000.0))));
    w.now = sa;
    w.accepted(&ra, a);
    // Its robot manager dies mid-task: the executing manager fails the running task; here, it
    // leaves the active set, and after the grace period the rest moves to the other robot.
    w.set_online(&ra, false);
    w.advance(61.0);
    w.input(Input::Timer { id: 4 });
    let other = if ra == "cobot1" { "cobot2" } else { "cobot1" };
    for id in [b, c] {
        let s = w.stored(id);
        assert_eq!(s.status, BookingStatus::Scheduled, "#{id}");
        assert_eq!(s.robot.as_deref(), Some(other), "#{id}");
    }
    assert!(w.last_plan(&ra).tasks.is_empty());
    assert_eq!(w.last_plan(other).tasks.len(), 2);
}

#[test]
fn abandoned_bookings_are_told_why_and_never_dropped_silently() {
    let mut w = World::new(1);
    // A transport first (ASAP), then three exact times after it, at 7705, 7005 and 7101.
    let (first, _, start, end) = fits(&w.book("dave", water(), TimeRequest::Asap));
    let at = end.plus_secs(111.0);
    let (a, _, _, _) = fits(&w.book("alice", goto("7705"), TimeRequest::At(at)));
    let (b, _, _, _) = fits(&w.book("bob", goto("7005"), TimeRequest::At(at.plus_secs(200.0))));
    let (c, _, _, _) = fits(&w.book("carol", goto("7101"), TimeRequest::At(at.plus_secs(400.0))));
    w.now = start;
    w.accepted("cobot1", first);
    // The transport overruns: seen 31 s after its planned end, it is expected to take another
    // minute, so the robot reaches 7705 (50 s from 7005) 30 s after #a's time, which has not
    // passed yet. Dropping #a alone is the fewest.
    w.now = end.plus_secs(31.0);
    w.input(Input::Timer { id: 1 });
    // Only #a (exact, missed) has to go; #b and #c keep their times.
    assert_eq!(w.stored(a).status, BookingStatus::Aborted);
    let detail = w.stored(a).failure_detail.unwrap();
    assert_eq!(
        detail,
        format!(
            "abandoned: booking #{first} ran over its planned end, and the bookings no longer \
             all fit (no schedule fits every booking)"
        )
    );
    assert_eq!(w.stored(b).status, BookingStatus::Scheduled);
    assert_eq!(w.stored(c).status, BookingStatus::Scheduled);
    let told = w
        .events()
        .into_iter()
        .find(|e| e.booking_id == a && e.status == BookingStatus::Aborted)
        .expect("alice is told");
    assert_eq!(told.user, "alice");
    assert_eq!(told.detail, Some(detail));
}

#[test]
fn more_bad_requests_get_clear_errors() {
    let mut w = World::new(1);
    let invalid = |r: QuoteReply| match r {
        QuoteReply::Invalid { error } => error,
        other => panic!("expected invalid, got {other:?}"),
    };
    // A window wholly in the past, and an end before the start given as typed values.
    let past = TimeRequest::Window(w.now.plus_secs(-600.0), w.now.plus_secs(-60.0));
    assert!(invalid(w.quote(goto("7705"), past)).contains("past"));
    let backwards = TimeRequest::Window(w.now.plus_secs(900.0), w.now.plus_secs(600.0));
    let e = invalid(w.book("alice", goto("7705"), backwards));
    assert!(
        e.contains("ends before it starts") || e.contains("before its start"),
        "{e}"
    );
    // An unknown place in each field of a transport is named.
    let e = invalid(w.book(
        "alice",
        TaskSpec::Transport {
            from: "7705".into(),
            to: "7999".into(),
            object: "a box".into(),
        },
        TimeRequest::Asap,
    ));
    assert!(e.contains("drop-off") && e.contains("7999"), "{e}");
    // Nothing was stored for any of them.
    assert!(w.last_plan("cobot1").tasks.is_empty());
}

#[test]
fn bad_messages_from_the_robots_are_logged_and_change_nothing() {
    let mut w = World::new(1);
    let (id, _, start, _) = fits(&w.book("alice", goto("7101"), TimeRequest::Asap));
    for (key, payload) in [
        (
            keys::robot_state("cobot1"),
            br#"{"robot":"cobot1","battery":7}"#.to_vec(),
        ),
        (keys::robot_task_event("cobot1"), b"not json".to_vec()),
        (
            keys::robot_task_event("cobot1"),
            br#"{"event":"done","booking_id":"one"}"#.to_vec(),
        ),
    ] {
        let outs = umr_kbase::harness::drive(
            &mut w.sched,
            &mut w.kbase,
            w.now,
            Input::Message {
                key: key.clone(),
                payload,
            },
        );
        let logged = outs.iter().any(|o| {
            matches!(o, Output::Log { level, text }
                if *level == tracing::Level::WARN && text.contains(&key))
        });
        assert!(logged, "{key}: {outs:?}");
        assert!(
            !outs.iter().any(|o| matches!(o, Output::Publish { .. })),
            "{key}"
        );
    }
    assert_eq!(w.stored(id).planned_start, Some(start));
    assert_eq!(w.stored(id).status, BookingStatus::Scheduled);
}

#[test]
fn bad_settings_are_refused_by_name() {
    assert!(Settings::default().validate().is_ok());
    let mut s = Settings::default();
    s.battery.reserve = 0.99;
    let e = s.validate().unwrap_err();
    assert!(e.contains("reserve") && e.contains("capacity"), "{e}");
    let mut s = Settings::default();
    s.battery.charge_per_s = 0.0;
    assert!(s.validate().unwrap_err().contains("charge_per_s"));
    let s = Settings {
        fit_refresh_s: 0,
        ..Settings::default()
    };
    assert!(s.validate().unwrap_err().contains("fit_refresh_s"));
    // Unknown keys are refused by name, nested tables too.
    let table: toml::Table = toml::from_str("[battery]\nreserv = 0.2\n").unwrap();
    let e = umr_agent::settings::parse::<Settings>("scheduling", &table, &[]).unwrap_err();
    assert!(e.to_string().contains("reserv"), "{e}");
}

#[test]
fn the_solve_deadlines_come_from_the_clock_the_core_is_given() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;
    use std::time::{Duration, Instant};
    use umr_scheduling::solve_clock::SolveClock;

    /// The wall clock, counting the deadlines asked of it.
    struct Counting(Arc<AtomicUsize>);
    impl SolveClock for Counting {
        fn deadline(&self, budget: Duration) -> Instant {
            self.0.fetch_add(1, Ordering::SeqCst);
            Instant::now() + budget
        }
    }

    let mut w = World::new(1);
    let asked = Arc::new(AtomicUsize::new(0));
    w.sched = SchedulingCore::new(table(), &robots(1), Settings::default())
        .with_solve_clock(Counting(asked.clone()));
    w.input(Input::Start);
    w.set_online("cobot1", true);
    let at = SimTime(T0).plus_secs(3600.0);
    fits(&w.book("alice", water(), TimeRequest::At(at)));
    assert!(
        asked.load(Ordering::SeqCst) > 0,
        "no deadline was asked for"
    );
}
