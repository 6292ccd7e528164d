//! The world's behaviour, on a small hand-made two-floor building.

use umr_map::Building;
use umr_msgs::{
    CameraImage, CameraRequest, Collision, ObstacleShape, SimCommand, Twist, WalkPoint,
};

use super::*;
use crate::config::{RobotSpawn, SimConfig};
use crate::SimError;

/// Two 10 m × 6 m floors joined by elevator A; a table on floor 1; a dock; a door on floor 2.
const BUILDING: &str = include_str!("../../tests/fixtures/two_floors.toml");

fn building() -> Building {
    Building::from_toml_str(BUILDING, "test building").expect("the test building loads")
}

fn config(robots: &[(&str, &str)]) -> SimConfig {
    SimConfig {
        robots: robots
            .iter()
            .map(|(id, start)| RobotSpawn {
                id: id.to_string(),
                start: start.to_string(),
            })
            .collect(),
        ..SimConfig::default()
    }
}

fn exact_odometry(mut c: SimConfig) -> SimConfig {
    c.odometry.trans_sigma_per_sqrt_m = 0.0;
    c.odometry.rot_sigma_per_sqrt_rad = 0.0;
    c.odometry.heading_drift_rad_per_m = 0.0;
    c
}

fn forward(v: f64) -> Twist {
    Twist {
        vx: v,
        vy: 0.0,
        omega: 0.0,
    }
}

/// Steps `seconds`, re-sending `cmd` every 0.1 s (as navigation does).
fn drive_for(w: &mut World, robot: &str, cmd: Twist, seconds: f64) {
    let n = (seconds / 0.1).round() as usize;
    for _ in 0..n {
        w.set_cmd_vel(robot, &cmd).unwrap();
        w.step(0.1);
    }
}

fn collisions(outputs: &[SimOutput]) -> Vec<&Collision> {
    outputs
        .iter()
        .filter_map(|o| match o {
            SimOutput::Collision { collision, .. } => Some(collision),
            _ => None,
        })
        .collect()
}

#[test]
fn a_robot_driven_into_a_wall_stops_at_it_and_the_collision_is_reported() {
    let mut w = World::new(&building(), config(&[("r1", "start")])).unwrap();
    // Facing west from x = 2: the wall at x = 0 is 2 m away; drive for 8 s at 0.5 m/s.
    drive_for(&mut w, "r1", forward(0.5), 8.0);
    let (floor, pose) = w.ground_truth("r1").unwrap();
    assert_eq!(floor, 1);
    let r = w.config().robot.radius_m;
    assert!(
        (pose.x - r).abs() < 0.03,
        "stopped at x = {}, expected about {r}",
        pose.x
    );
    assert!(
        (pose.y - 3.0).abs() < 0.03,
        "drifted sideways to y = {}",
        pose.y
    );
    let out = w.drain_outputs();
    let hits = collisions(&out);
    assert_eq!(hits.len(), 1, "one contact, one event: {hits:?}");
    assert_eq!(hits[0].with, "wall");
    assert!(
        hits[0].x.abs() < 0.05 && (hits[0].y - 3.0).abs() < 0.05,
        "{:?}",
        hits[0]
    );
    assert_eq!(w.stats(0.0).collisions, 1);
    // Backing off and driving in again is a second collision.
    drive_for(&mut w, "r1", forward(-0.5), 1.0);
    drive_for(&mut w, "r1", forward(0.5), 2.0);
    assert_eq!(collisions(&w.drain_outputs()).len(), 1);
    assert_eq!(w.stats(0.0).collisions, 2);
}

fn last_scan(outputs: &[SimOutput], laser: bool) -> &Scan {
    outputs
        .iter()
        .rev()
        .find_map(|o| match (o, laser) {
            (SimOutput::Scan { scan, .. }, false) | (SimOutput::Laser { scan, .. }, true) => {
                Some(scan)
            }
            _ => None,
        })
        .expect("a scan was produced")
}

fn middle(scan: &Scan) -> Option<f32> {
    scan.ranges[scan.ranges.len() / 2]
}

#[test]
fn the_depth_camera_sees_a_table_top_that_the_planar_laser_misses() {
    let mut c = config(&[("r1", "by-table")]);
    c.laser.enabled = true;
    c.laser.range_max_m = 10.0;
    c.depth_camera.rays = 65;
    let mut w = World::new(&building(), c).unwrap();
    w.step(0.2);
    let out = w.drain_outputs();
    // Facing east at y = 2.7: the table's edge is at x = 5.0, 1.5 m ahead; its legs stand at
    // y ≈ 2.1 and 3.3, so the plane at 0.3 m passes under the top to the wall at x = 10.
    let depth = middle(last_scan(&out, false)).expect("the depth camera sees something");
    assert!((depth - 1.5).abs() < 0.02, "depth camera read {depth}");
    let laser = middle(last_scan(&out, true)).expect("the laser sees the wall");
    assert!((laser - 6.5).abs() < 0.02, "laser read {laser}");
    // A ray of the laser that meets a leg reads the leg, 0.08 m behind the top's edge.
    let scan = last_scan(&out, true);
    let leg = scan
        .ranges
        .iter()
        .flatten()
        .any(|&r| (1.58..1.8).contains(&r));
    assert!(leg, "the laser sees the table's legs: {:?}", scan.ranges);
}

#[test]
fn depth_camera_does_not_see_closer_than_its_minimum_range() {
    let mut c = config(&[("r1", "by-table")]);
    c.depth_camera.range_min_m = 2.0;
    let mut w = World::new(&building(), c).unwrap();
    w.step(0.2);
    let out = w.drain_outputs();
    assert_eq!(middle(last_scan(&out, false)), None);
}

/// Everything that describes where the robots were and what they sensed, step by step.
fn replay(seed: u64) -> Vec<SimOutput> {
    let mut c = config(&[("r1", "start"), ("r2", "east")]);
    c.seed = seed;
    c.laser.enabled = true;
    let mut w = World::new(&building(), c).unwrap();
    w.command(&SimCommand::AddWanderer {
        id: "p1".into(),
        floor: 1,
        locations: vec![],
    })
    .unwrap();
    w.command(&SimCommand::AddPerson {
        id: "p2".into(),
        floor: 1,
        route: vec![
            WalkPoint {
                x: 4.0,
                y: 5.0,
                pause_s: 1.0,
            },
            WalkPoint {
                x: 4.0,
                y: 1.0,
                pause_s: 0.0,
            },
        ],
        looped: true,
        speed_m_s: None,
    })
    .unwrap();
    let mut out = Vec::new();
    for i in 0..300 {
        let t = f64::from(i) * 0.05;
        w.set_cmd_vel(
            "r1",
            &Twist {
                vx: 0.4,
                vy: 0.1,
                omega: (t * 0.7).sin(),
            },
        )
        .unwrap();
        w.set_cmd_vel(
            "r2",
            &Twist {
                vx: -0.3,
                vy: 0.2,
                omega: 0.3,
            },
        )
        .unwrap();
        w.step(0.05);
        out.extend(w.drain_outputs());
    }
    out
}

#[test]
fn same_seed_and_commands_replay_identically() {
    let a = replay(5);
    let b = replay(5);
    assert!(a.len() > 100, "only {} outputs", a.len());
    assert_eq!(a, b);
    // Another seed gives other odometry noise (and another wanderer), same kinds of output.
    let c = replay(6);
    assert_ne!(a, c);
}

#[test]
fn odometry_drifts_from_ground_truth_with_noise() {
    let mut c = config(&[("r1", "east")]);
    c.odometry.trans_sigma_per_sqrt_m = 0.05;
    c.odometry.heading_drift_rad_per_m = 0.02;
    let mut w = World::new(&building(), c).unwrap();
    drive_for(
        &mut w,
        "r1",
        Twist {
            vx: 0.0,
            vy: 0.5,
            omega: 0.0,
        },
        4.0,
    );
    let truth = w.ground_truth("r1").unwrap().1;
    let odom = w.odometry_pose("r1").unwrap();
    // 2 m at 0.5 m/s, less 0.125 m lost accelerating at 1 m/s².
    assert!((truth.y - 3.375).abs() < 0.02, "{truth:?}");
    let err = (truth.x - odom.x).hypot(truth.y - odom.y);
    assert!(err > 1e-4 && err < 0.5, "odometry error {err}");
    assert!(
        (odom.theta - truth.theta).abs() > 0.01,
        "heading drift shows"
    );

    let mut w = World::new(&building(), exact_odometry(config(&[("r1", "east")]))).unwrap();
    drive_for(
        &mut w,
        "r1",
        Twist {
            vx: 0.3,
            vy: 0.2,
            omega: 0.4,
        },
        3.0,
    );
    let truth = w.ground_truth("r1").unwrap().1;
    let odom = w.odometry_pose("r1").unwrap();
    assert!((truth.x - odom.x).abs() < 1e-4 && (truth.y - odom.y).abs() < 1e-4);
}

#[test]
fn the_battery_drains_with_distance_and_time_and_charges_on_the_dock() {
    let mut c = config(&[("r1", "dock-1")]);
    c.battery.initial = 0.5;
    c.battery.charge_per_hour = 0.6;
    c.battery.drain_per_m = 0.01;
    let mut w = World::new(&building(), c.clone()).unwrap();
    // Ten minutes on the dock: gains (0.6 - 0.125) / 6.
    w.step(600.0);
    let b = w.battery("r1").unwrap();
    assert!(b.charging);
    let expected = 0.5 + (0.6 - c.battery.drain_per_hour) / 6.0;
    assert!(
        (b.charge - expected).abs() < 1e-6,
        "{} vs {expected}",
        b.charge
    );
    let reports: Vec<_> = w
        .drain_outputs()
        .into_iter()
        .filter_map(|o| match o {
            SimOutput::Battery { state, .. } => Some(state),
            _ => None,
        })
        .collect();
    assert!(reports.len() >= 600 && reports.iter().all(|s| s.charging));
    // Off the dock: 2 m driven costs 0.02 on top of the idle drain.
    let before = w.battery("r1").unwrap().charge;
    drive_for(
        &mut w,
        "r1",
        Twist {
            vx: 0.0,
            vy: 0.5,
            omega: 0.0,
        },
        5.0,
    );
    drive_for(&mut w, "r1", Twist::default(), 1.0);
    let b = w.battery("r1").unwrap();
    assert!(!b.charging);
    let driven = w.distance_m("r1").unwrap();
    assert!((driven - 2.5).abs() < 0.05, "drove {driven}");
    let idle = c.battery.drain_per_hour * 6.0 / 3600.0;
    assert!((before - b.charge - (0.01 * driven + idle)).abs() < 1e-4);
}

#[test]
fn a_worn_battery_drains_faster_than_a_new_one_driving_the_same() {
    let mut c = config(&[("r1", "east"), ("r2", "start")]);
    c.battery.drain_per_m = 0.01;
    let mut w = World::new(&building(), c).unwrap();
    w.set_battery_capacity("r2", 0.5).unwrap();
    for r in ["r1", "r2"] {
        w.set_battery(r, 0.8).unwrap();
    }
    // Both have about 1.75 m free ahead; drive 2 s at 0.5 m/s.
    for _ in 0..20 {
        for r in ["r1", "r2"] {
            w.set_cmd_vel(r, &forward(0.5)).unwrap();
        }
        w.step(0.1);
    }
    let used = |r: &str| 0.8 - w.battery(r).unwrap().charge;
    let (d1, d2) = (w.distance_m("r1").unwrap(), w.distance_m("r2").unwrap());
    assert!(d1 > 0.8 && (d1 - d2).abs() < 0.05, "drove {d1} and {d2}");
    assert!(
        (used("r2") - 2.0 * used("r1")).abs() < 1e-3,
        "{} vs {}",
        used("r2"),
        used("r1")
    );
    // A capacity the battery cannot have, and an unknown robot, are refused by name.
    let err = w.set_battery_capacity("r1", 0.0).unwrap_err().to_string();
    assert!(err.contains("battery_capacity"), "{err}");
    assert!(w.set_battery_capacity("r1", f64::NAN).is_err());
    assert!(matches!(
        w.set_battery_capacity("r9", 0.5),
        Err(SimError::UnknownRobot(_))
    ));
}

#[test]
fn an_empty_battery_stops_the_base() {
    let mut c = config(&[("r1", "east")]);
    c.battery.initial = 0.0;
    let mut w = World::new(&building(), c).unwrap();
    drive_for(&mut w, "r1", forward(0.5), 2.0);
    assert!(w.distance_m("r1").unwrap() < 1e-6);
}

#[test]
fn an_elevator_ride_moves_the_robot_to_the_chosen_floor_after_the_ride_time() {
    let mut w = World::new(&building(), config(&[("r1", "lobby-1"), ("r2", "start")])).unwrap();
    w.step(0.1);
    // Not from far away, not to a floor it does not serve, not an unknown elevator.
    assert!(matches!(
        w.ride_elevator("r2", "A", 2),
        Err(SimError::ElevatorRefused { .. })
    ));
    assert!(matches!(
        w.ride_elevator("r1", "A", 3),
        Err(SimError::ElevatorRefused { .. })
    ));
    assert!(matches!(
        w.ride_elevator("r1", "B", 2),
        Err(SimError::UnknownElevator(_))
    ));
    assert_eq!(w.stats(0.0).refused_commands, 3);
    let t0 = w.now();
    let arrival = w.ride_elevator("r1", "A", 2).unwrap();
    assert_eq!(arrival.secs_since(t0), 8.0);
    assert_eq!(w.is_riding("r1"), Some(true));
    w.step(7.9);
    assert_eq!(w.ground_truth("r1").unwrap().0, 1, "still in the car");
    w.step(0.2);
    let (floor, pose) = w.ground_truth("r1").unwrap();
    assert_eq!(floor, 2);
    assert!((pose.x - 8.0).abs() < 0.01 && (pose.y - 4.2).abs() < 0.01);
    assert_eq!(w.is_riding("r1"), Some(false));
    let rides: Vec<_> = w
        .drain_outputs()
        .into_iter()
        .filter_map(|o| match o {
            SimOutput::Elevator { ride, .. } => Some(ride),
            _ => None,
        })
        .collect();
    assert_eq!(
        rides,
        vec![ElevatorRide::Arrived {
            elevator: "A".into(),
            floor: 2
        }]
    );
    // On floor 2 it drives, faces west (the lobby's heading), and odometry follows.
    drive_for(&mut w, "r1", forward(0.5), 2.0);
    let (_, pose) = w.ground_truth("r1").unwrap();
    assert!(pose.x < 7.2, "{pose:?}");
    assert!(collisions(&w.drain_outputs()).is_empty());
}

#[test]
fn bad_commands_are_refused_and_counted_and_the_world_goes_on() {
    let mut w = World::new(&building(), config(&[("r1", "east")])).unwrap();
    let bad = [
        Twist {
            vx: f64::NAN,
            vy: 0.0,
            omega: 0.0,
        },
        Twist {
            vx: 0.1,
            vy: f64::INFINITY,
            omega: 0.0,
        },
        Twist {
            vx: 0.0,
            vy: 0.0,
            omega: f64::NEG_INFINITY,
        },
        Twist {
            vx: 1e6,
            vy: 0.0,
            omega: 0.0,
        },
        Twist {
            vx: 0.0,
            vy: 0.0,
            omega: 1e3,
        },
    ];
    for t in &bad {
        assert!(
            matches!(w.set_cmd_vel("r1", t), Err(SimError::BadCommand { .. })),
            "{t:?}"
        );
        w.step(0.1);
    }
    assert!(matches!(
        w.set_cmd_vel("nobody", &forward(0.1)),
        Err(SimError::UnknownRobot(_))
    ));
    assert!(w
        .command(&SimCommand::RemoveObstacle { id: "none".into() })
        .is_err());
    assert_eq!(w.stats(0.0).refused_commands, 7);
    w.step(1.0);
    let (_, pose) = w.ground_truth("r1").unwrap();
    assert!(
        (pose.x - 8.0).abs() < 1e-6 && (pose.y - 1.5).abs() < 1e-6,
        "{pose:?}"
    );
    // A fast but sane command is clamped to the speed limit, not refused.
    drive_for(
        &mut w,
        "r1",
        Twist {
            vx: 0.0,
            vy: 3.0,
            omega: 0.0,
        },
        2.0,
    );
    let speed = w.robots[0].velocity.1;
    assert!((speed - 0.75).abs() < 1e-3, "speed {speed}");
    // And with no command for a while the base stops by itself.
    w.step(2.0);
    assert!(w.robots[0].velocity.1.abs() < 1e-6);
}

/// Adds a person walking `route` ((x, y, pause_s) on floor 1) once, at 1 m/s.
fn add_walker(w: &mut World, id: &str, route: &[(f64, f64, f64)]) {
    w.command(&SimCommand::AddPerson {
        id: id.into(),
        floor: 1,
        route: route
            .iter()
            .map(|&(x, y, pause_s)| WalkPoint { x, y, pause_s })
            .collect(),
        looped: false,
        speed_m_s: Some(1.0),
    })
    .unwrap();
}

#[test]
fn people_wait_for_a_robot_in_their_way_then_walk_round_it() {
    let mut w = World::new(&building(), config(&[("r1", "by-table")])).unwrap();
    // Walks south along x = 3.5, straight at the robot standing at (3.5, 2.7).
    add_walker(&mut w, "walker", &[(3.5, 5.5, 0.0), (3.5, 0.5, 0.0)]);
    w.step(3.0);
    let (_, _, y) = w.person_position("walker").unwrap();
    let gap = y - 2.7;
    // Centre to centre: the two radii (0.25, 0.22) and the yield gap (0.6).
    assert!(
        gap > 0.95 && gap < 1.2,
        "person waits in front of the robot, gap {gap}"
    );
    // Then passes beside it (the room is open) and walks on to the end of the route.
    let mut nearest = f64::INFINITY;
    for _ in 0..100 {
        w.step(0.1);
        let (_, x, y) = w.person_position("walker").unwrap();
        nearest = nearest.min((x - 3.5).hypot(y - 2.7));
    }
    let (_, x, y) = w.person_position("walker").unwrap();
    assert!(
        (x - 3.5).abs() < 1e-6 && (y - 0.5).abs() < 1e-6,
        "at ({x}, {y})"
    );
    assert!(
        nearest > 0.47 + 0.2 && nearest < 1.0,
        "passed the robot's centre {nearest:.2} m away"
    );
    assert!(collisions(&w.drain_outputs()).is_empty());
    assert!(
        w.command(&SimCommand::AddPerson {
            id: "walker".into(),
            floor: 1,
            route: vec![WalkPoint {
                x: 1.0,
                y: 1.0,
                pause_s: 0.0
            }],
            looped: false,
            speed_m_s: None,
        })
        .is_err(),
        "duplicate ids are refused"
    );
}

#[test]
fn a_person_who_walks_into_a_robot_is_a_collision() {
    let mut c = config(&[("r1", "by-table")]);
    c.people.yield_gap_m = 0.0;
    let mut w = World::new(&building(), c).unwrap();
    add_walker(&mut w, "careless", &[(3.5, 5.5, 0.0), (3.5, 0.5, 0.0)]);
    w.step(4.0);
    let out = w.drain_outputs();
    let hits = collisions(&out);
    assert!(!hits.is_empty());
    assert_eq!(hits[0].with, "person:careless");
}

#[test]
fn wanderers_walk_between_locations() {
    let mut c = config(&[]);
    c.people.pause_min_s = 0.5;
    c.people.pause_max_s = 1.0;
    let mut w = World::new(&building(), c).unwrap();
    w.command(&SimCommand::AddWanderer {
        id: "w".into(),
        floor: 1,
        locations: vec!["start".into(), "east".into()],
    })
    .unwrap();
    let mut visited = Vec::new();
    for _ in 0..120 {
        w.step(0.5);
        let (_, x, y) = w.person_position("w").unwrap();
        for (name, px, py) in [("start", 2.0, 3.0), ("east", 8.0, 1.5)] {
            if (x - px).hypot(y - py) < 0.05 && visited.last() != Some(&name) {
                visited.push(name);
            }
        }
    }
    assert!(visited.len() >= 3, "visited {visited:?}");
    assert!(w
        .command(&SimCommand::AddWanderer {
            id: "x".into(),
            floor: 1,
            locations: vec!["nowhere".into()],
        })
        .is_err());
}

#[test]
fn wanderers_told_no_locations_keep_away_from_the_docks() {
    let mut c = config(&[]);
    c.people.pause_min_s = 0.2;
    c.people.pause_max_s = 0.5;
    let mut w = World::new(&building(), c).unwrap();
    w.command(&SimCommand::AddWanderer {
        id: "w".into(),
        floor: 1,
        locations: vec![],
    })
    .unwrap();
    let mut nearest = f64::INFINITY;
    for _ in 0..600 {
        w.step(0.5);
        let (_, x, y) = w.person_position("w").unwrap();
        nearest = nearest.min((x - 1.0).hypot(y - 1.0));
    }
    // dock-1 is at (1, 1), in a corner away from every other location's way.
    assert!(
        nearest > 0.5,
        "a wanderer came {nearest:.2} m from the dock"
    );
}

/// Floor 2: robot r2 drives east into the 1 m doorway in the wall at x = 5 (y 2..3) and
/// stops there, while person "p" comes west through it (no room beside the robot).
fn robot_in_a_doorway_and_a_person_coming() -> World {
    let mut w = World::new(&building(), exact_odometry(config(&[("r2", "west-2")]))).unwrap();
    drive_for(&mut w, "r2", forward(0.5), 6.2);
    drive_for(&mut w, "r2", forward(0.0), 1.0);
    let door = w.ground_truth("r2").unwrap().1;
    assert!((door.x - 5.0).abs() < 0.2, "robot at {door:?}");
    w.command(&SimCommand::AddPerson {
        id: "p".into(),
        floor: 2,
        route: [(8.0, 2.5), (1.0, 2.5)]
            .iter()
            .map(|&(x, y)| WalkPoint { x, y, pause_s: 0.0 })
            .collect(),
        looped: false,
        speed_m_s: Some(1.0),
    })
    .unwrap();
    w
}

#[test]
fn a_person_held_up_in_a_doorway_steps_aside_and_lets_the_robot_out() {
    let mut w = robot_in_a_doorway_and_a_person_coming();
    w.step(5.5);
    let (_, x, y) = w.person_position("p").unwrap();
    assert!(
        x > 5.5 && (y - 2.5).abs() > 0.6,
        "stepped aside to ({x:.2}, {y:.2})"
    );
    // The robot drives out along the person's way, past them; they walk on through.
    drive_for(&mut w, "r2", forward(0.5), 5.0);
    w.step(10.0);
    let (_, x, y) = w.person_position("p").unwrap();
    assert!(
        (x - 1.0).abs() < 1e-6 && (y - 2.5).abs() < 1e-6,
        "at ({x}, {y})"
    );
    assert!(collisions(&w.drain_outputs()).is_empty());
}

#[test]
fn a_person_squeezes_past_a_robot_that_stays_in_the_doorway_only_after_trying_ways_round() {
    let mut w = robot_in_a_doorway_and_a_person_coming();
    // Steps aside and back twice (the robot stays), never west of the door meanwhile.
    for _ in 0..300 {
        w.step(0.1);
        let (_, x, _) = w.person_position("p").unwrap();
        assert!(x > 5.5, "went through at x {x:.2}");
    }
    // Each try waits at most 10 s for the robot to go; then the person squeezes past.
    w.step(60.0);
    let (_, x, y) = w.person_position("p").unwrap();
    assert!(
        (x - 1.0).abs() < 1e-6 && (y - 2.5).abs() < 1e-6,
        "at ({x}, {y})"
    );
    assert!(collisions(&w.drain_outputs()).is_empty());
}

#[test]
fn a_person_squeezing_past_stays_clear_of_the_robot_until_past_it() {
    let mut w = World::new(&building(), config(&[("r1", "by-table")])).unwrap();
    // Walks straight at the robot standing at (3.5, 2.7) and stops right where it stands
    // for a while (a wanderer's pause at a location the robot stands on).
    add_walker(
        &mut w,
        "walker",
        &[(3.5, 5.5, 0.0), (3.5, 2.7, 8.0), (3.5, 0.5, 0.0)],
    );
    w.step(30.0);
    let (_, _, y) = w.person_position("walker").unwrap();
    assert!((y - 0.5).abs() < 1e-6, "the person got to the end: y {y}");
    let out = w.drain_outputs();
    assert!(collisions(&out).is_empty(), "{:?}", collisions(&out));
}

#[test]
fn obstacles_and_doors_block_and_unblock() {
    let mut c = config(&[("r1", "by-table")]);
    c.depth_camera.rays = 65;
    let mut w = World::new(&building(), c).unwrap();
    w.command(&SimCommand::PlaceObstacle {
        id: "trolley".into(),
        floor: 1,
        shape: ObstacleShape::Box {
            x: 4.5,
            y: 2.7,
            half_x: 0.2,
            half_y: 0.4,
            theta: 0.0,
        },
        height_m: 1.0,
    })
    .unwrap();
    w.step(0.2);
    let r = middle(last_scan(&w.drain_outputs(), false)).unwrap();
    assert!((r - 0.8).abs() < 0.02, "trolley at {r}");
    drive_for(&mut w, "r1", forward(0.5), 2.0);
    let hits: Vec<String> = collisions(&w.drain_outputs())
        .iter()
        .map(|c| c.with.clone())
        .collect();
    assert_eq!(hits, vec!["obstacle:trolley".to_string()]);
    w.command(&SimCommand::RemoveObstacle {
        id: "trolley".into(),
    })
    .unwrap();
    w.step(0.2);
    let r = middle(last_scan(&w.drain_outputs(), false)).unwrap();
    assert!(r > 0.9, "the trolley is gone, reads {r}");

    // Floor 2: a wall at x = 5 with a doorway between y = 2 and 3.
    let mut w = World::new(&building(), exact_odometry(config(&[("r2", "west-2")]))).unwrap();
    w.command(&SimCommand::SetDoor {
        floor: 2,
        door: "d-2".into(),
        closed: true,
    })
    .unwrap();
    drive_for(&mut w, "r2", forward(0.6), 6.0);
    let x = w.ground_truth("r2").unwrap().1.x;
    assert!((x - 4.75).abs() < 0.03, "stopped at the closed door: {x}");
    let hits = collisions(&w.drain_outputs())
        .iter()
        .map(|c| c.with.clone())
        .collect::<Vec<_>>();
    assert_eq!(hits, vec!["door:d-2".to_string()]);
    w.command(&SimCommand::SetDoor {
        floor: 2,
        door: "d-2".into(),
        closed: false,
    })
    .unwrap();
    drive_for(&mut w, "r2", forward(0.6), 3.0);
    assert!(w.ground_truth("r2").unwrap().1.x > 5.5);
    assert!(matches!(
        w.command(&SimCommand::SetDoor {
            floor: 9,
            door: "d-2".into(),
            closed: true
        }),
        Err(SimError::UnknownFloor(9))
    ));
}

#[test]
fn the_camera_renders_png_and_jpeg_with_pan_and_tilt() {
    use base64::Engine as _;
    let mut w = World::new(&building(), config(&[("r1", "by-table")])).unwrap();
    w.command(&SimCommand::AddPerson {
        id: "p".into(),
        floor: 1,
        route: vec![WalkPoint {
            x: 4.5,
            y: 4.5,
            pause_s: 0.0,
        }],
        looped: false,
        speed_m_s: None,
    })
    .unwrap();
    w.step(0.1);
    let req = CameraRequest {
        width: Some(64),
        height: Some(48),
        ..CameraRequest::default()
    };
    let img = w.camera_image("r1", &req).unwrap();
    assert_eq!(
        (img.width, img.height, img.format.as_str()),
        (64, 48, "png")
    );
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(&img.data_base64)
        .unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (64, 48));
    let pixels = &buf[..info.buffer_size()];
    let distinct: std::collections::BTreeSet<&[u8]> = pixels.chunks(3).collect();
    assert!(distinct.len() > 20, "a picture, not a flat colour");
    // Looking at the person (pan left, towards (4.5, 4.5)) shows the person's red.
    let pan = (4.5f64 - 2.7).atan2(4.5 - 3.5);
    let at_person = w
        .camera_image("r1", &CameraRequest { pan, ..req.clone() })
        .unwrap();
    let looking_away = w
        .camera_image(
            "r1",
            &CameraRequest {
                pan: -pan,
                ..req.clone()
            },
        )
        .unwrap();
    let reds = |img: &CameraImage| {
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(&img.data_base64)
            .unwrap();
        let mut r = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        buf[..info.buffer_size()]
            .chunks(3)
            .filter(|p| {
                p[0] > 100
                    && u16::from(p[0]) > 2 * u16::from(p[1])
                    && u16::from(p[0]) > 2 * u16::from(p[2])
            })
            .count()
    };
    assert!(reds(&at_person) > 20, "the person shows");
    assert_eq!(reds(&looking_away), 0);
    // Tilting down shows more floor than tilting up; JPEG works too.
    let jpeg = w
        .camera_image(
            "r1",
            &CameraRequest {
                tilt: -0.4,
                format: Some("jpeg".into()),
                ..req.clone()
            },
        )
        .unwrap();
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(&jpeg.data_base64)
        .unwrap();
    assert_eq!(&bytes[..2], &[0xff, 0xd8]);
    assert!(w
        .camera_image(
            "r1",
            &CameraRequest {
                width: Some(5),
                ..req.clone()
            }
        )
        .is_err());
    assert!(matches!(
        w.camera_image("ghost", &req),
        Err(SimError::UnknownRobot(_))
    ));
}

#[test]
fn a_building_with_a_bad_spawn_is_refused() {
    let err = World::new(&building(), config(&[("r1", "nowhere")]))
        .err()
        .unwrap();
    assert_eq!(err, SimError::UnknownLocation("nowhere".into()));
    let mut c = config(&[]);
    c.physics_dt_s = 0.0;
    assert!(matches!(
        World::new(&building(), c),
        Err(SimError::Config(_))
    ));
}

#[test]
fn a_scenario_sets_a_robots_battery_by_command() {
    let mut w = World::new(&building(), config(&[("r1", "east")])).unwrap();
    let reply = w
        .command(&SimCommand::SetBattery {
            robot: "r1".into(),
            charge: 0.12,
        })
        .unwrap();
    assert!(reply.contains("12 %"), "{reply}");
    assert!((w.battery("r1").unwrap().charge - 0.12).abs() < 1e-12);
    assert!(matches!(
        w.command(&SimCommand::SetBattery {
            robot: "r9".into(),
            charge: 0.5
        }),
        Err(SimError::UnknownRobot(_))
    ));
    // Out of range on the wire is refused before it reaches the world.
    let bad = br#"{"command":"set_battery","robot":"r1","charge":1.5}"#;
    let err = umr_msgs::decode::<SimCommand>(umr_msgs::keys::SIM_CONTROL, bad).unwrap_err();
    assert!(err.to_string().contains("charge"), "{err}");
}

#[test]
fn a_standing_person_steps_back_from_a_robot_driving_past_too_close() {
    let mut w = World::new(&building(), exact_odometry(config(&[("r1", "by-table")]))).unwrap();
    // r1 stands at (3.5, 2.7) facing east; the person stands 0.1 m (rim to rim) off the line
    // it will drive along, 1 m ahead, for a long while.
    let y0 = 2.7 + 0.25 + 0.22 + 0.1;
    add_walker(&mut w, "p", &[(4.5, y0, 60.0)]);
    w.step(0.5);
    let mut nearest = f64::INFINITY;
    for _ in 0..40 {
        w.set_cmd_vel("r1", &forward(0.3)).unwrap();
        w.step(0.1);
        let (_, px, py) = w.person_position("p").unwrap();
        let r = w.ground_truth("r1").unwrap().1;
        nearest = nearest.min((px - r.x).hypot(py - r.y));
    }
    let (_, x, y) = w.person_position("p").unwrap();
    assert!(
        (x - 4.5).abs() < 0.3 && y > y0 + 0.1,
        "stepped back to ({x:.2}, {y:.2})"
    );
    assert!(
        nearest > 0.47 + 0.1,
        "the robot passed {nearest:.2} m from them"
    );
    assert!(collisions(&w.drain_outputs()).is_empty());
}

#[test]
fn people_standing_in_a_robots_way_make_way_when_it_asks_and_come_back_after() {
    let mut w = World::new(&building(), exact_odometry(config(&[("r1", "by-table")]))).unwrap();
    // r1 stands at (3.5, 2.7) facing east; the person stands on its way, 0.8 m ahead, for two
    // minutes; another stands well off it.
    add_walker(&mut w, "p", &[(4.3, 2.7, 120.0)]);
    add_walker(&mut w, "q", &[(2.0, 5.0, 120.0)]);
    w.step(1.0);
    // The way round the table's north side.
    let path = [[3.5, 2.7], [4.7, 2.7], [4.7, 4.7], [8.0, 4.7]];
    let off_way = |x: f64, y: f64| {
        let c = umr_map::Point::new(x, y);
        path.windows(2)
            .map(|s| {
                umr_map::geometry::segment_distance(
                    c,
                    umr_map::Point::new(s[0][0], s[0][1]),
                    umr_map::Point::new(s[1][0], s[1][1]),
                )
            })
            .fold(f64::INFINITY, f64::min)
    };
    assert_eq!(w.excuse_me("r1", 1, &path).unwrap(), 1);
    w.step(3.0);
    let (_, x, y) = w.person_position("p").unwrap();
    assert!(
        off_way(x, y) >= 0.22 + 0.25 + 0.3,
        "p stepped only to ({x:.2}, {y:.2})"
    );
    assert!(
        (x - 4.3).hypot(y - 2.7) < 1.5,
        "p went far, to ({x:.2}, {y:.2})"
    );
    assert_eq!(
        w.person_position("q").unwrap().1,
        2.0,
        "q was not in the way"
    );
    // The robot drives by where p stood, and backs away again.
    let mut nearest = f64::INFINITY;
    for v in [0.3, -0.3] {
        for _ in 0..40 {
            w.set_cmd_vel("r1", &forward(v)).unwrap();
            w.step(0.1);
            let (_, px, py) = w.person_position("p").unwrap();
            let r = w.ground_truth("r1").unwrap().1;
            nearest = nearest.min((px - r.x).hypot(py - r.y));
        }
    }
    assert!(
        nearest > 0.47 + 0.2,
        "the robot passed {nearest:.2} m from p"
    );
    assert!(collisions(&w.drain_outputs()).is_empty());
    // p waits while the robot stays near (it may be about to come by), at most 20 s from
    // being asked, then comes back and stands out the rest of the pause.
    drive_for(&mut w, "r1", forward(0.0), 5.0);
    let (_, x, y) = w.person_position("p").unwrap();
    assert!((x - 4.3).hypot(y - 2.7) > 0.5, "p came back too soon");
    drive_for(&mut w, "r1", forward(0.0), 10.0);
    let (_, x, y) = w.person_position("p").unwrap();
    assert!((x - 4.3).hypot(y - 2.7) < 0.05, "p is at ({x:.2}, {y:.2})");
    drive_for(&mut w, "r1", forward(0.0), 10.0);
    let (_, x2, y2) = w.person_position("p").unwrap();
    assert_eq!((x, y), (x2, y2), "p stands on");
    // Asked from another floor, or by a robot the sim does not know.
    assert_eq!(w.excuse_me("r1", 2, &path).unwrap(), 0);
    assert!(w.excuse_me("r9", 1, &path).is_err());
}
