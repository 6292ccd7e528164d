//! The executing manager against the real KBase core, with a scripted robot: on-time dispatch,
//! execution records, legs, aborts on cancel, and robots that vanish or go silent.

use umr_agent::{Input, Output};
use umr_executing_manager::{ExecSettings, ExecutingCore};
use umr_kbase::core::KbaseCore;
use umr_kbase::store::Store;
use umr_msgs::kbase::{Assignment, Booking, CreateBooking, KbaseReply, ListLegs, NavLeg};
use umr_msgs::*;
use umr_travel::Spot;
use umr_travel::TravelTable;

const T0: i64 = 1_797_273_300_000;

fn table() -> TravelTable {
    let spot = |x| Spot {
        floor: 7,
        x,
        y: 0.0,
    };
    TravelTable::new(
        vec!["dock-1".into(), "7705".into(), "7005".into()],
        vec![spot(0.0), spot(100.0), spot(40.0)],
        vec![vec![0, 100, 40], vec![100, 0, 60], vec![40, 60, 0]],
    )
}

struct World {
    em: ExecutingCore,
    kbase: KbaseCore,
    now: SimTime,
    published: Vec<(String, Vec<u8>)>,
    _dir: tempfile::TempDir,
}

impl World {
    fn new() -> World {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path().join("kb.sqlite")).unwrap();
        let mut w = World {
            em: ExecutingCore::new(table(), &["cobot1".into()], ExecSettings::default()),
            kbase: KbaseCore::new(store, 0.75),
            now: SimTime(T0),
            published: vec![],
            _dir: dir,
        };
        w.input(Input::Start);
        w.input(Input::Liveliness {
            key: keys::alive("robot-manager", "cobot1"),
            alive: true,
        });
        w.state(0.0);
        w
    }

    fn input(&mut self, input: Input) {
        for o in umr_kbase::harness::drive(&mut self.em, &mut self.kbase, self.now, input) {
            if let Output::Publish { key, payload, .. } = o {
                self.published.push((key, payload));
            }
        }
    }

    fn msg(&mut self, key: String, m: &impl serde::Serialize) {
        self.input(Input::Message {
            key,
            payload: encode(m),
        });
    }

    /// The robot reports itself at `x` on the corridor, idle.
    fn state(&mut self, x: f64) {
        self.state_with(x, RobotStatus::Idle);
    }

    fn book(&mut self, start: SimTime) -> PlannedTask {
        let spec = TaskSpec::Transport {
            from: "7705".into(),
            to: "7005".into(),
            object: "a bottle of water".into(),
        };
        let end = start.plus_secs(240.0);
        let create = CreateBooking {
            user: "alice".into(),
            spec: spec.clone(),
            when: TimeRequest::Asap,
            window_start: start,
            window_end: start.plus_secs(3600.0),
            schedule: Some(Assignment {
                robot: "cobot1".into(),
                planned_start: start,
                planned_end: end,
            }),
            stamp: Some(self.now),
        };
        let reply = self
            .kbase
            .handle_key("umr/kbase/bookings/create", &encode(&create), self.now);
        let b: KbaseReply<Booking> = serde_json::from_slice(&reply).unwrap();
        let b = b.into_result().unwrap();
        let task = PlannedTask {
            booking_id: b.id,
            user: "alice".into(),
            spec,
            start,
            end,
            start_location: "7705".into(),
            end_location: "7005".into(),
        };
        self.msg(
            keys::schedule("cobot1"),
            &RobotPlan {
                robot: "cobot1".into(),
                stamp: self.now,
                tasks: vec![task.clone()],
                charges: vec![],
            },
        );
        task
    }

    fn starts(&self) -> Vec<u64> {
        self.commands()
            .into_iter()
            .filter_map(|c| match c {
                TaskCommand::Start { booking_id, .. } => Some(booking_id),
                _ => None,
            })
            .collect()
    }

    fn commands(&self) -> Vec<TaskCommand> {
        let key = keys::robot_task("cobot1");
        self.published
            .iter()
            .filter(|(k, _)| *k == key)
            .map(|(_, p)| serde_json::from_slice(p).unwrap())
            .collect()
    }

    fn tick_at(&mut self, t: SimTime) {
        self.now = t;
        self.input(Input::Timer { id: 1 });
    }

    /// A tick with a fresh state from the robot at the dock.
    fn live_tick_at(&mut self, t: SimTime) {
        self.now = t;
        self.state(0.0);
        self.input(Input::Timer { id: 1 });
    }

    fn stored(&mut self, id: u64) -> Booking {
        let r = self.kbase.handle_key(
            "umr/kbase/bookings/get",
            &encode(&kbase::GetBooking { booking_id: id }),
            self.now,
        );
        let r: KbaseReply<kbase::BookingRecord> = serde_json::from_slice(&r).unwrap();
        r.into_result().unwrap().booking
    }

    fn event(&mut self, ev: TaskEvent) {
        self.msg(keys::robot_task_event("cobot1"), &ev);
    }
}

#[test]
fn dispatches_on_time_and_records_the_execution() {
    let mut w = World::new();
    let start = SimTime(T0).plus_secs(1000.0);
    let task = w.book(start);
    let id = task.booking_id;
    // The drive from the dock to 7705 is 100 s, the margin 30 s: leave at start − 130 s.
    w.live_tick_at(start.plus_secs(-131.0));
    assert!(w.starts().is_empty(), "too early");
    w.live_tick_at(start.plus_secs(-129.0));
    assert_eq!(w.starts(), vec![id]);
    w.live_tick_at(start.plus_secs(-128.0));
    assert_eq!(w.starts(), vec![id], "sent once");

    w.event(TaskEvent::Accepted {
        booking_id: id,
        stamp: w.now,
    });
    let s = w.stored(id);
    assert_eq!(s.status, BookingStatus::Executing);
    assert_eq!(s.actual_start, Some(w.now));

    w.now = start.plus_secs(60.0);
    w.event(TaskEvent::Leg {
        booking_id: id,
        stamp: w.now,
        distance_m: 100.0,
        duration_s: 150.0,
        arrived: true,
    });
    let legs = w
        .kbase
        .handle_key("umr/kbase/legs/list", &encode(&ListLegs::default()), w.now);
    let legs: KbaseReply<Vec<NavLeg>> = serde_json::from_slice(&legs).unwrap();
    let legs = legs.into_result().unwrap();
    assert_eq!(legs.len(), 1);
    assert_eq!(legs[0].robot, "cobot1");
    assert_eq!(legs[0].distance_m, 100.0);

    w.now = start.plus_secs(300.0);
    w.event(TaskEvent::Done {
        booking_id: id,
        stamp: w.now,
        distance_m: 160.0,
    });
    let s = w.stored(id);
    assert_eq!(s.status, BookingStatus::Completed);
    assert_eq!(s.actual_end, Some(w.now));
    assert_eq!(s.distance_m, Some(160.0));
    // The completion was announced after it was stored, and the task is not sent again.
    let events: Vec<BookingEvent> = w
        .published
        .iter()
        .filter(|(k, _)| k == keys::BOOKING_EVENTS)
        .map(|(_, p)| serde_json::from_slice(p).unwrap())
        .collect();
    let statuses: Vec<_> = events.iter().map(|e| e.status).collect();
    assert_eq!(
        statuses,
        vec![BookingStatus::Executing, BookingStatus::Completed]
    );
    w.live_tick_at(start.plus_secs(400.0));
    assert_eq!(w.starts(), vec![id]);
}

#[test]
fn a_cancelled_booking_is_aborted_on_the_robot() {
    let mut w = World::new();
    let task = w.book(SimTime(T0).plus_secs(60.0));
    let id = task.booking_id;
    w.tick_at(SimTime(T0).plus_secs(1.0));
    assert_eq!(w.starts(), vec![id]);
    w.event(TaskEvent::Accepted {
        booking_id: id,
        stamp: w.now,
    });
    // The scheduling agent stored the cancel and announced it.
    w.msg(
        keys::BOOKING_EVENTS.into(),
        &BookingEvent {
            booking_id: id,
            user: "alice".into(),
            status: BookingStatus::Cancelled,
            robot: Some("cobot1".into()),
            planned_start: None,
            planned_end: None,
            detail: Some("cancelled by the user".into()),
            stamp: w.now,
        },
    );
    assert!(w.commands().iter().any(|c| matches!(
        c,
        TaskCommand::Abort { booking_id, reason } if *booking_id == id && reason.contains("cancelled")
    )));
    // The robot stops; its Failed(aborted) does not overwrite the cancel.
    let update = kbase::UpdateBooking {
        booking_id: id,
        stamp: Some(w.now),
        change: kbase::BookingChange::Cancelled {
            detail: "cancelled by the user".into(),
            actual_end: Some(w.now),
            distance_m: None,
        },
    };
    w.kbase
        .handle_key("umr/kbase/bookings/update", &encode(&update), w.now);
    w.event(TaskEvent::Failed {
        booking_id: id,
        stamp: w.now,
        reason: FailureReason::Aborted,
        detail: "aborted".into(),
        distance_m: 3.0,
    });
    assert_eq!(w.stored(id).status, BookingStatus::Cancelled);
}

#[test]
fn a_vanished_robot_fails_its_task_with_that_reason() {
    let mut w = World::new();
    let task = w.book(SimTime(T0).plus_secs(60.0));
    w.tick_at(SimTime(T0).plus_secs(1.0));
    w.event(TaskEvent::Accepted {
        booking_id: task.booking_id,
        stamp: w.now,
    });
    w.input(Input::Liveliness {
        key: keys::alive("robot-manager", "cobot1"),
        alive: false,
    });
    let s = w.stored(task.booking_id);
    assert_eq!(s.status, BookingStatus::Failed);
    assert_eq!(s.failure_reason, Some(FailureReason::RobotOffline));
}

#[test]
fn a_silent_robot_is_treated_as_offline() {
    let mut w = World::new();
    let task = w.book(SimTime(T0).plus_secs(60.0));
    w.tick_at(SimTime(T0).plus_secs(1.0));
    w.event(TaskEvent::Accepted {
        booking_id: task.booking_id,
        stamp: w.now,
    });
    // No state for 20 s (the limit is 15 s).
    w.tick_at(SimTime(T0).plus_secs(21.0));
    let s = w.stored(task.booking_id);
    assert_eq!(s.status, BookingStatus::Failed);
    assert_eq!(s.failure_reason, Some(FailureReason::RobotOffline));
    assert!(s.failure_detail.unwrap().contains("stopped reporting"));
}

#[test]
fn a_task_the_robot_never_accepts_fails() {
    let mut w = World::new();
    let task = w.book(SimTime(T0).plus_secs(60.0));
    w.tick_at(SimTime(T0).plus_secs(1.0));
    assert_eq!(w.starts(), vec![task.booking_id]);
    for t in [10.0, 20.0, 30.0, 40.0, 50.0, 62.0] {
        w.now = SimTime(T0).plus_secs(t);
        w.state(0.0);
        w.tick_at(w.now);
    }
    let s = w.stored(task.booking_id);
    assert_eq!(s.status, BookingStatus::Failed);
    assert_eq!(s.failure_reason, Some(FailureReason::Refused));
}

impl World {
    /// The robot reports itself at `x` on the corridor with `status`.
    fn state_with(&mut self, x: f64, status: RobotStatus) {
        self.msg(
            keys::robot_state("cobot1"),
            &RobotState {
                robot: "cobot1".into(),
                stamp: self.now,
                floor: 7,
                pose: Pose {
                    x,
                    y: 0.0,
                    theta: 0.0,
                },
                battery: 0.9,
                status,
                booking_id: None,
                step: None,
                progress: None,
                path: vec![],
            },
        );
    }

    fn plan(&mut self, tasks: Vec<PlannedTask>, charges: Vec<PlannedCharge>) {
        self.msg(
            keys::schedule("cobot1"),
            &RobotPlan {
                robot: "cobot1".into(),
                stamp: self.now,
                tasks,
                charges,
            },
        );
    }

    fn charges_sent(&self) -> usize {
        self.commands()
            .iter()
            .filter(|c| matches!(c, TaskCommand::Charge { .. }))
            .count()
    }
}

#[test]
fn a_planned_charge_stop_sends_the_robot_to_its_dock_before_the_next_task() {
    let mut w = World::new();
    let task = w.book(SimTime(T0).plus_secs(5200.0));
    let stop = PlannedCharge {
        start: SimTime(T0).plus_secs(1000.0),
        end: SimTime(T0).plus_secs(5000.0),
        dock: "dock-1".into(),
    };
    w.plan(vec![task.clone()], vec![stop.clone()]);
    // At 7005 (40 s from the dock), margin 30 s: it leaves at the stop's start − 70 s.
    w.now = SimTime(T0).plus_secs(929.0);
    w.state_with(40.0, RobotStatus::Idle);
    w.input(Input::Timer { id: 1 });
    assert_eq!(w.charges_sent(), 0, "too early");
    w.now = SimTime(T0).plus_secs(931.0);
    w.state_with(40.0, RobotStatus::Idle);
    w.input(Input::Timer { id: 1 });
    assert_eq!(w.charges_sent(), 1);
    match w.commands().last().unwrap() {
        TaskCommand::Charge { reason } => {
            assert!(
                reason.contains("dock-1") && reason.contains(&format!("#{}", task.booking_id)),
                "{reason}"
            )
        }
        other => panic!("{other:?}"),
    }
    assert!(w.starts().is_empty(), "the task waits for its time");
    // Not sent again while the robot goes (or is) charging, nor within the retry time.
    w.now = SimTime(T0).plus_secs(945.0);
    w.state_with(40.0, RobotStatus::Idle);
    w.input(Input::Timer { id: 1 });
    w.now = SimTime(T0).plus_secs(2000.0);
    w.state_with(0.0, RobotStatus::Charging);
    w.input(Input::Timer { id: 1 });
    assert_eq!(w.charges_sent(), 1);
    // Charged sooner than planned and idle at the dock: the stop was carried out, it is not
    // sent again.
    w.now = SimTime(T0).plus_secs(3000.0);
    w.state_with(0.0, RobotStatus::Idle);
    w.input(Input::Timer { id: 1 });
    w.now = SimTime(T0).plus_secs(3100.0);
    w.state_with(0.0, RobotStatus::Idle);
    w.input(Input::Timer { id: 1 });
    assert_eq!(w.charges_sent(), 1);
    // The task is sent at its own time (the drive from the dock to 7705: 100 s), which ends
    // the charge.
    w.now = task.start.plus_secs(-131.0);
    w.state_with(0.0, RobotStatus::Charging);
    w.input(Input::Timer { id: 1 });
    assert!(w.starts().is_empty());
    w.now = task.start.plus_secs(-129.0);
    w.state_with(0.0, RobotStatus::Charging);
    w.input(Input::Timer { id: 1 });
    assert_eq!(w.starts(), vec![task.booking_id]);
    assert_eq!(w.charges_sent(), 1);
}

#[test]
fn a_charge_stop_after_the_next_task_waits_for_it() {
    let mut w = World::new();
    let task = w.book(SimTime(T0).plus_secs(200.0));
    let stop = PlannedCharge {
        start: SimTime(T0).plus_secs(500.0),
        end: SimTime(T0).plus_secs(4000.0),
        dock: "dock-1".into(),
    };
    w.plan(vec![task.clone()], vec![stop]);
    w.live_tick_at(SimTime(T0).plus_secs(100.0));
    assert_eq!(w.starts(), vec![task.booking_id]);
    assert_eq!(w.charges_sent(), 0);
    // Once the task is done, the stop is next.
    w.event(TaskEvent::Accepted {
        booking_id: task.booking_id,
        stamp: w.now,
    });
    w.now = SimTime(T0).plus_secs(460.0);
    w.event(TaskEvent::Done {
        booking_id: task.booking_id,
        stamp: w.now,
        distance_m: 150.0,
    });
    w.now = SimTime(T0).plus_secs(461.0);
    w.state_with(40.0, RobotStatus::Idle);
    w.input(Input::Timer { id: 1 });
    assert_eq!(w.charges_sent(), 1);
}

#[test]
fn dispatch_uses_the_robots_fitted_travel_times() {
    let mut w = World::new();
    // cobot1's legs say 0.5 m/s (the table assumes 1 m/s).
    for d in [10.0, 20.0, 30.0, 40.0, 50.0, 60.0] {
        let leg = NavLeg {
            robot: "cobot1".into(),
            booking_id: None,
            stamp: w.now,
            distance_m: d,
            duration_s: d / 0.5,
            arrived: true,
        };
        w.kbase
            .handle_key("umr/kbase/legs/record", &encode(&leg), w.now);
    }
    w.event(TaskEvent::Leg {
        booking_id: 99,
        stamp: w.now,
        distance_m: 60.0,
        duration_s: 120.0,
        arrived: true,
    });
    assert!(
        w.em.travel_fit("cobot1").is_none(),
        "not before the refresh"
    );
    w.now = SimTime(T0).plus_secs(30.0);
    w.input(Input::Timer { id: 2 });
    let fit = w.em.travel_fit("cobot1").expect("fitted");
    assert!((fit.speed_mps - 0.5).abs() < 1e-9, "{fit:?}");
    // The drive from the dock to 7705 now takes 200 s: leave at start − 230 s.
    let start = SimTime(T0).plus_secs(2000.0);
    let task = w.book(start);
    w.live_tick_at(start.plus_secs(-231.0));
    assert!(w.starts().is_empty());
    w.live_tick_at(start.plus_secs(-229.0));
    assert_eq!(w.starts(), vec![task.booking_id]);
}

#[test]
fn bad_messages_are_logged_and_change_nothing() {
    let mut w = World::new();
    let task = w.book(SimTime(T0).plus_secs(2000.0));
    for (key, payload) in [
        (
            keys::schedule("cobot1"),
            br#"{"robot":"cobot1","tasks":7}"#.to_vec(),
        ),
        (keys::robot_state("cobot1"), b"{}".to_vec()),
        (keys::robot_task_event("cobot1"), b"[1,2]".to_vec()),
        (
            keys::BOOKING_EVENTS.to_string(),
            br#"{"status":"cancelled"}"#.to_vec(),
        ),
    ] {
        let outs = umr_kbase::harness::drive(
            &mut w.em,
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
    }
    // The plan it had still stands: the task goes out on time.
    w.live_tick_at(task.start.plus_secs(-129.0));
    assert_eq!(w.starts(), vec![task.booking_id]);
}

#[test]
fn bad_settings_are_refused_by_name() {
    assert!(ExecSettings::default().validate().is_ok());
    let e = ExecSettings {
        fit_refresh_s: 0.0,
        ..ExecSettings::default()
    }
    .validate()
    .unwrap_err();
    assert!(e.contains("fit_refresh_s"), "{e}");
    let e = ExecSettings {
        dispatch_margin_s: f64::NAN,
        ..ExecSettings::default()
    }
    .validate()
    .unwrap_err();
    assert!(e.contains("dispatch_margin_s"), "{e}");
}
