//! The robot side in the rapier sim, in process and in lockstep: the sim agent, the real
//! navigation core, the robot manager and the behaviour planner on the agents' in-memory
//! testbed, with a scripted person who presses the Done button a few seconds after each
//! prompt appears. Each test books one task through the robot manager's `task` key and follows
//! it to its end — in the building of `fixtures/two_floors.toml`.

use std::sync::Arc;

use umr_agent::testbed::Testbed;
use umr_agent::{Core, Input};
use umr_behavior_planner::{BehaviorPlanner, PlannerConfig, Site};
use umr_msgs::{
    decode, encode, keys, ElevatorRide, FailureReason, PlanMode, PlanStatus, SimTime, TaskCommand,
    TaskEvent, TaskSpec, UiPress, UiShow,
};
use umr_navigation::{NavConfig, NavCore};
use umr_robot_manager::{ManagerConfig, RobotManager};
use umr_sim::{SimAgent, SimConfig, World};

const R: &str = "cobot1";
const DT_S: f64 = 0.05;

/// The world and the robot's agents.
struct Lab {
    bed: Testbed<SimAgent>,
    /// The planner's slot.
    planner: usize,
    /// Presses the person will make: (when, press).
    presses: Vec<(SimTime, UiPress)>,
    /// Whether the person answers at all.
    helpful: bool,
    events: Vec<TaskEvent>,
    shows: Vec<UiShow>,
    rides: Vec<ElevatorRide>,
    statuses: Vec<PlanStatus>,
    warnings: Vec<String>,
}

impl Lab {
    fn new(sim_cfg: SimConfig, planner_cfg: PlannerConfig) -> Lab {
        let text = include_str!("fixtures/two_floors.toml");
        let building = umr_map::Building::from_toml_str(text, "two_floors.toml").unwrap();
        let sim_cfg = SimConfig {
            robots: vec![umr_sim::config::RobotSpawn {
                id: R.into(),
                start: "dock-1".into(),
            }],
            ..sim_cfg
        };
        let world = World::new(&building, sim_cfg).unwrap();
        let nav_cfg = NavConfig::default();
        let nav_site = umr_navigation::Site::build(
            building.clone(),
            &umr_map::PlannerConfig::default(),
            &nav_cfg,
        );
        let cores: Vec<Box<dyn Core>> = vec![
            Box::new(NavCore::new(R, Arc::new(nav_site), nav_cfg)),
            Box::new(RobotManager::new(ManagerConfig::new(R))),
            Box::new(BehaviorPlanner::new(
                planner_cfg,
                Site::from_building(&building),
            )),
        ];
        let sim = SimAgent::new(world);
        let now = sim.world().now();
        let watched = [
            keys::robot_task_event(R),
            keys::robot_ui_show(R),
            keys::robot_elevator(R),
            keys::robot_plan_status(R),
        ];
        let watched: Vec<&str> = watched.iter().map(String::as_str).collect();
        let mut bed = Testbed::new(sim, now, &watched, &[]);
        let slots: Vec<usize> = cores.into_iter().map(|c| bed.add(c)).collect();
        bed.start(&slots);
        let mut lab = Lab {
            bed,
            planner: slots[2],
            presses: vec![],
            helpful: true,
            events: vec![],
            shows: vec![],
            rides: vec![],
            statuses: vec![],
            warnings: vec![],
        };
        lab.observe();
        // Let odometry and the battery reach everyone before the first booking.
        for _ in 0..(2.0 / DT_S) as usize {
            lab.step();
        }
        lab
    }

    fn now(&self) -> SimTime {
        self.bed.now()
    }

    fn sim(&mut self) -> &mut SimAgent {
        self.bed.world_mut()
    }

    /// Publishes on the testbed, as another agent would, and takes in what follows.
    fn put(&mut self, key: &str, payload: &[u8]) {
        self.bed.put(key, payload);
        self.observe();
    }

    /// What the test watches, the person's reaction to the screen, and the agents' warnings.
    fn observe(&mut self) {
        for (key, payload) in self.bed.take_watched() {
            self.watched(&key, &payload);
        }
        for (_, _, text) in self.bed.log.drain(..) {
            if text.starts_with("WARN") || text.starts_with("ERROR") {
                self.warnings.push(text);
            }
        }
    }

    fn watched(&mut self, key: &str, payload: &[u8]) {
        if key == keys::robot_task_event(R) {
            self.events.push(decode(key, payload).unwrap());
        } else if key == keys::robot_ui_show(R) {
            let show: UiShow = decode(key, payload).unwrap();
            if self.helpful && !show.buttons.is_empty() {
                let press = UiPress {
                    prompt_id: show.prompt_id,
                    button: show.buttons[0].clone(),
                };
                self.presses.push((self.now().plus_secs(4.0), press));
            }
            self.shows.push(show);
        } else if key == keys::robot_elevator(R) {
            self.rides.push(decode(key, payload).unwrap());
        } else if key == keys::robot_plan_status(R) {
            self.statuses.push(decode(key, payload).unwrap());
        }
    }

    fn step(&mut self) {
        let mut pubs = Vec::new();
        self.sim().advance(DT_S, 0.0, &mut pubs);
        let now = self.sim().world().now();
        let samples = pubs.into_iter().map(|p| (p.key, p.payload)).collect();
        self.bed.advance(now, samples);
        self.observe();
        let due: Vec<UiPress> = self
            .presses
            .iter()
            .filter(|(at, _)| *at <= now)
            .map(|(_, p)| p.clone())
            .collect();
        self.presses.retain(|(at, _)| *at > now);
        for p in due {
            self.put(&keys::robot_ui_press(R), &encode(&p));
        }
    }

    fn book(&mut self, booking_id: u64, spec: TaskSpec) {
        let cmd = TaskCommand::Start {
            booking_id,
            spec,
            user: "alice".into(),
            planned_start: self.now(),
            planned_end: self.now(),
        };
        self.put(&keys::robot_task(R), &encode(&cmd));
    }

    fn outcome(&self, booking_id: u64) -> Option<&TaskEvent> {
        self.events.iter().find(|e| {
            e.booking_id() == booking_id
                && matches!(e, TaskEvent::Done { .. } | TaskEvent::Failed { .. })
        })
    }

    /// Runs until the booking ends and the robot is idle (or charging) again.
    fn run_to_end(&mut self, booking_id: u64, limit_s: f64) -> TaskEvent {
        let end = self.now().plus_secs(limit_s);
        while self.now() < end {
            self.step();
            if self.outcome(booking_id).is_some() && self.idle() {
                return self.outcome(booking_id).unwrap().clone();
            }
        }
        panic!(
            "booking {booking_id} not over after {limit_s} s; said {:#?}; events {:#?}",
            self.texts(),
            self.events
        );
    }

    /// The planner's status now (asked by firing its status timer).
    fn plan_status(&mut self) -> PlanStatus {
        self.bed.input(self.planner, Input::Timer { id: 0 });
        self.observe();
        self.statuses.pop().expect("the planner reports its status")
    }

    /// Idle, or charging at the dock: no plan step running.
    fn idle(&mut self) -> bool {
        let s = self.plan_status();
        matches!(s.mode, PlanMode::Idle | PlanMode::Charging) && s.step.is_none()
    }

    fn texts(&self) -> Vec<String> {
        self.shows.iter().map(|s| s.text.clone()).collect()
    }

    fn truth(&self) -> (i32, f64, f64) {
        let (f, p) = self.bed.world().world().ground_truth(R).unwrap();
        (f, p.x, p.y)
    }

    fn near(&self, floor: i32, x: f64, y: f64) -> bool {
        let (f, px, py) = self.truth();
        f == floor && (px - x).hypot(py - y) < 0.5
    }
}

fn lab() -> Lab {
    Lab::new(SimConfig::default(), PlannerConfig::new(R, "dock-1"))
}

fn done_distance(e: &TaskEvent) -> f64 {
    match e {
        TaskEvent::Done { distance_m, .. } => *distance_m,
        other => panic!("not done: {other:?}"),
    }
}

#[test]
fn transport_on_one_floor_in_the_sim() {
    let mut lab = lab();
    lab.book(
        1,
        TaskSpec::Transport {
            from: "101".into(),
            to: "102".into(),
            object: "a bottle of water".into(),
        },
    );
    let end = lab.run_to_end(1, 600.0);
    let d = done_distance(&end);
    assert!(d > 8.0, "drove {d} m");
    let texts = lab.texts();
    for t in [
        "Going to 101 to pick up a bottle of water and bring it to 102",
        "Please place a bottle of water on me to deliver",
        "Please press 'Done' to release me from my task",
        "Going home",
    ] {
        assert!(texts.contains(&t.to_string()), "{t:?} not in {texts:#?}");
    }
    let legs = lab
        .events
        .iter()
        .filter(|e| matches!(e, TaskEvent::Leg { arrived: true, .. }))
        .count();
    assert_eq!(legs, 2);
    assert!(lab.near(1, 1.0, 1.0), "home at the dock: {:?}", lab.truth());
}

#[test]
fn two_floor_transport_through_the_elevator_in_the_sim() {
    let mut lab = lab();
    lab.book(
        2,
        TaskSpec::Transport {
            from: "102".into(),
            to: "201".into(),
            object: "a parcel".into(),
        },
    );
    let end = lab.run_to_end(2, 1200.0);
    done_distance(&end);
    assert!(lab.rides.contains(&ElevatorRide::Request {
        elevator: "A".into(),
        from_floor: 1,
        to_floor: 2
    }));
    assert!(lab.rides.contains(&ElevatorRide::Arrived {
        elevator: "A".into(),
        floor: 2
    }));
    // And back down to the dock afterwards.
    assert!(lab.rides.contains(&ElevatorRide::Arrived {
        elevator: "A".into(),
        floor: 1
    }));
    assert!(lab.near(1, 1.0, 1.0), "home at the dock: {:?}", lab.truth());
}

#[test]
fn every_other_kind_in_the_sim() {
    let mut lab = lab();
    let specs = [
        TaskSpec::GoToRoom { room: "102".into() },
        TaskSpec::DeliverMessage {
            room: "101".into(),
            message: "Lunch is here".into(),
        },
        TaskSpec::Escort {
            from: "101".into(),
            to: "102".into(),
        },
    ];
    for (i, spec) in specs.into_iter().enumerate() {
        let b = 10 + i as u64;
        lab.book(b, spec);
        done_distance(&lab.run_to_end(b, 900.0));
    }
    assert!(lab.warnings.is_empty(), "{:#?}", lab.warnings);
}

#[test]
fn nobody_answers_in_the_sim() {
    let mut lab = lab();
    lab.helpful = false;
    lab.book(
        3,
        TaskSpec::Transport {
            from: "101".into(),
            to: "102".into(),
            object: "a bottle of water".into(),
        },
    );
    match lab.run_to_end(3, 600.0) {
        TaskEvent::Failed { reason, .. } => assert_eq!(reason, FailureReason::NoResponse),
        other => panic!("{other:?}"),
    }
    assert!(lab.near(1, 1.0, 1.0), "home at the dock: {:?}", lab.truth());
}

#[test]
fn low_battery_in_the_sim_sends_the_robot_to_charge() {
    let mut sim = SimConfig::default();
    sim.battery.initial = 0.17;
    sim.battery.drain_per_m = 0.004;
    sim.battery.charge_per_hour = 20.0;
    let planner = PlannerConfig {
        min_start_battery: 0.16,
        ..PlannerConfig::new(R, "dock-1")
    };
    let mut lab = Lab::new(sim, planner);
    lab.book(
        4,
        TaskSpec::Transport {
            from: "102".into(),
            to: "101".into(),
            object: "a bottle of water".into(),
        },
    );
    match lab.run_to_end(4, 900.0) {
        TaskEvent::Failed { reason, .. } => assert_eq!(reason, FailureReason::LowBattery),
        other => panic!("{other:?}"),
    }
    // It drove to the dock and charges there until full, then is idle.
    assert!(lab.near(1, 1.0, 1.0), "at the dock: {:?}", lab.truth());
    assert!(lab.texts().iter().any(|t| t.ends_with("Going to charge")));
    let end = lab.now().plus_secs(3600.0);
    while lab.now() < end && lab.bed.world().world().battery(R).unwrap().charge < 0.95 {
        lab.step();
    }
    assert!(lab.bed.world().world().battery(R).unwrap().charge >= 0.95);
    // The planner hears it with the next battery reading.
    let end = lab.now().plus_secs(10.0);
    while lab.now() < end && lab.plan_status().mode != PlanMode::Idle {
        lab.step();
    }
    assert_eq!(lab.plan_status().mode, PlanMode::Idle);
    // Charged, it takes tasks again.
    lab.book(5, TaskSpec::GoToRoom { room: "101".into() });
    assert!(lab
        .events
        .iter()
        .any(|e| matches!(e, TaskEvent::Accepted { booking_id: 5, .. })));
}

#[test]
fn telepresence_in_the_sim_drives_for_its_user_only() {
    let mut lab = lab();
    lab.book(
        6,
        TaskSpec::Telepresence {
            room: "101".into(),
            duration_s: 300,
        },
    );
    let end = lab.now().plus_secs(300.0);
    while lab.now() < end && lab.plan_status().mode != PlanMode::Teleop {
        lab.step();
    }
    assert_eq!(lab.plan_status().mode, PlanMode::Teleop);
    let teleop = |lab: &mut Lab, user: &str, command: umr_msgs::Teleop| {
        let req = umr_msgs::TeleopRequest {
            user: user.into(),
            command,
        };
        lab.put(&keys::robot_teleop(R), &encode(&req));
    };
    let drive = umr_msgs::Teleop::Drive {
        twist: umr_msgs::Twist {
            vx: 0.3,
            vy: 0.0,
            omega: 0.0,
        },
    };
    // Someone else's commands do not move it.
    let before = lab.truth();
    for _ in 0..40 {
        teleop(&mut lab, "mallory", drive.clone());
        lab.step();
    }
    let after = lab.truth();
    assert!(
        (after.1 - before.1).hypot(after.2 - before.2) < 0.05,
        "{before:?} → {after:?}"
    );
    // Alice's do.
    for _ in 0..40 {
        teleop(&mut lab, "alice", drive.clone());
        lab.step();
    }
    let moved = lab.truth();
    assert!(
        (moved.1 - after.1).hypot(moved.2 - after.2) > 0.2,
        "{after:?} → {moved:?}"
    );
    // A click on the map sends it there.
    teleop(
        &mut lab,
        "alice",
        umr_msgs::Teleop::GoTo {
            floor: 1,
            x: 2.0,
            y: 3.0,
        },
    );
    for _ in 0..(30.0 / DT_S) as usize {
        lab.step();
    }
    assert!(lab.near(1, 2.0, 3.0), "{:?}", lab.truth());
    teleop(&mut lab, "alice", umr_msgs::Teleop::Release);
    done_distance(&lab.run_to_end(6, 300.0));
    assert!(lab.near(1, 1.0, 1.0), "home at the dock: {:?}", lab.truth());
}

#[test]
fn a_blocked_doorway_in_the_sim_ends_the_task_and_the_robot_goes_home() {
    let mut lab = lab();
    // A trolley in the only doorway between the two halves of floor 1 (the map has none).
    let cmd = br#"{"command":"place_obstacle","id":"trolley","floor":1,"shape":"disc","x":6.0,"y":3.1,"radius":0.5}"#;
    lab.sim().on_query(keys::SIM_CONTROL, cmd).unwrap();
    lab.book(
        7,
        TaskSpec::Transport {
            from: "101".into(),
            to: "102".into(),
            object: "a bottle of water".into(),
        },
    );
    match lab.run_to_end(7, 900.0) {
        TaskEvent::Failed { reason, detail, .. } => {
            assert_eq!(reason, FailureReason::BlockedPath, "{detail}")
        }
        other => panic!("{other:?}"),
    }
    assert!(lab.near(1, 1.0, 1.0), "home at the dock: {:?}", lab.truth());
}

#[test]
fn an_abort_in_the_sim_stops_the_robot_and_sends_it_home() {
    let mut lab = lab();
    lab.book(8, TaskSpec::GoToRoom { room: "102".into() });
    for _ in 0..(8.0 / DT_S) as usize {
        lab.step();
    }
    let abort = TaskCommand::Abort {
        booking_id: 8,
        reason: "cancelled by alice".into(),
    };
    lab.put(&keys::robot_task(R), &encode(&abort));
    match lab.run_to_end(8, 300.0) {
        TaskEvent::Failed { reason, .. } => assert_eq!(reason, FailureReason::Aborted),
        other => panic!("{other:?}"),
    }
    assert!(lab.near(1, 1.0, 1.0), "home at the dock: {:?}", lab.truth());
}
