//! Navigation in the sim, in process and faster than real time (see `harness.rs`): crossing
//! the default floor among people, a trolley blocking a corridor, a dead end, a table whose
//! top overhangs its legs, and bad goals.

use std::sync::Arc;

use umr_map::{Building, PlannerConfig};
use umr_msgs::{NavState, NavTarget, Pose, Twist};
use umr_navigation::{NavConfig, SensorChoice, Site};
use umr_navsim::harness::{Delays, Ending, Trial};
use umr_sim::SimConfig;

fn office_floor_7() -> Building {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../maps/office.toml");
    let mut b = umr_map::load(path).expect("the default map loads");
    b.floors.retain(|f| f.level == 7);
    for e in &mut b.elevators {
        e.stops.retain(|s| s.floor == 7);
    }
    b
}

fn site(b: &Building, cfg: &NavConfig) -> Arc<Site> {
    Arc::new(Site::build(b.clone(), &PlannerConfig::default(), cfg))
}

fn go(name: &str) -> NavTarget {
    NavTarget::Location {
        name: name.to_string(),
    }
}

#[test]
fn crosses_the_floor_among_people_and_furniture() {
    let b = office_floor_7();
    let cfg = NavConfig::default();
    let s = site(&b, &cfg);
    let mut t = Trial::new(&b, s, SimConfig::default(), cfg, "cobot1", "7001").unwrap();
    // People walking the corridors the robot uses, against and across its way.
    t.add_walker("p1", 7, &[(90.0, 7.2), (10.0, 7.2)]).unwrap();
    t.add_walker("p2", 7, &[(50.0, 10.0), (50.0, 40.0)])
        .unwrap();
    t.add_walker("p3", 7, &[(20.0, 42.8), (95.0, 42.8)])
        .unwrap();
    let end = t.drive_to(1, go("7724"), 400.0);
    let sc = &t.score;
    eprintln!(
        "ending {end:?}; sim {:.0} s, collisions {}, min clearance {:.3} m, loc error mean {:.3} max {:.3} m, replans {}, control p99 {:.2} ms, nearest at {:?}",
        t.world.elapsed_s(),
        sc.collisions,
        sc.min_clearance_m,
        sc.loc_error_mean_m(),
        sc.loc_error_max_m(),
        sc.replans,
        sc.control_quantile_ms(0.99),
        sc.min_clearance_at
    );
    eprintln!(
        "control p50 {:.3} p90 {:.3} max {:.3} ms over {}",
        sc.control_quantile_ms(0.5),
        sc.control_quantile_ms(0.9),
        sc.control_quantile_ms(1.0),
        sc.control_ms.len()
    );
    assert_eq!(end, Ending::Status(NavState::Arrived));
    assert_eq!(sc.collisions, 0, "hit {:?}", sc.hit);
    assert!(sc.min_clearance_m > 0.0);
    assert!(
        sc.loc_error_max_m() < 0.2,
        "max error {:.3}",
        sc.loc_error_max_m()
    );
    let (_, at) = t.truth();
    assert!(at.dist(umr_map::Point::new(97.1, 45.4)) < 0.3, "{at:?}");
    // Progress was reported along the way, with the distance left falling.
    let lefts: Vec<f64> = sc
        .statuses
        .iter()
        .filter_map(|s| match s.state {
            NavState::Progress {
                distance_left_m, ..
            } => Some(distance_left_m),
            _ => None,
        })
        .collect();
    assert!(lefts.len() > 20);
    assert!(
        lefts[0] > 100.0 && *lefts.last().unwrap() < 5.0,
        "{lefts:?}"
    );
}

/// Seconds from the first moment the robot came within `m` metres of `(x, y)` to the end.
fn since_near(t: &Trial, x: f64, y: f64, m: f64) -> Option<f64> {
    let first = t
        .score
        .trail
        .iter()
        .find(|(_, px, py)| (px - x).hypot(py - y) < m)?;
    Some(t.world.elapsed_s() - first.0)
}

#[test]
fn a_trolley_in_the_corridor_is_driven_around_the_loop() {
    let b = office_floor_7();
    let cfg = NavConfig::default();
    let s = site(&b, &cfg);
    let mut t = Trial::new(&b, s, SimConfig::default(), cfg, "cobot1", "7005").unwrap();
    // The trolley fills the south corridor between 7005 and 7010.
    t.place_box("trolley", 7, (30.0, 6.0), (31.0, 8.4)).unwrap();
    let end = t.drive_to(1, go("7010"), 400.0);
    let sc = &t.score;
    eprintln!(
        "ending {end:?}; sim {:.0} s, replans {}, collisions {}, min clearance {:.3} m at {:?}",
        t.world.elapsed_s(),
        sc.replans,
        sc.collisions,
        sc.min_clearance_m,
        sc.min_clearance_at
    );
    assert_eq!(end, Ending::Status(NavState::Arrived));
    assert!(sc.replans >= 1);
    assert_eq!(sc.collisions, 0, "hit {:?}", sc.hit);
    // It went round by the core corridor (y 23.8–26.2), not through the trolley.
    let max_y = sc.trail.iter().map(|p| p.2).fold(f64::MIN, f64::max);
    assert!(max_y > 20.0, "never left the south side: max y {max_y:.1}");
    assert!(!sc
        .trail
        .iter()
        .any(|p| (29.7..31.3).contains(&p.1) && p.2 > 5.9 && p.2 < 8.5));
}

#[test]
fn a_blocked_dead_end_is_reported_within_the_configured_time() {
    let b = office_floor_7();
    let mut cfg = NavConfig::default();
    cfg.blocked.give_up_s = 8.0;
    let (stall, give_up, retry) = (
        cfg.blocked.stall_s,
        cfg.blocked.give_up_s,
        cfg.blocked.retry_s,
    );
    let s = site(&b, &cfg);
    let mut t = Trial::new(&b, s, SimConfig::default(), cfg, "cobot1", "kitchen-7").unwrap();
    // A trolley across the alcove (x 40–42, the only way to its end and the printer room).
    t.place_box("trolley", 7, (40.0, 20.0), (42.0, 20.8))
        .unwrap();
    let end = t.drive_to(1, go("alcove-7"), 200.0);
    let waited = since_near(&t, 41.0, 21.5, 1.6).expect("the robot reached the trolley");
    for (t, l) in &t.score.logs {
        eprintln!("{t:7.1} {l}");
    }
    eprintln!(
        "ending {end:?}; waited {waited:.1} s; replans {}",
        t.score.replans
    );

    let Ending::Status(NavState::Blocked {
        floor,
        x,
        y,
        detail,
        too_near,
    }) = end
    else {
        panic!("expected blocked, got {end:?}");
    };
    assert_eq!(floor, 7);
    // What closes the dead end was seen from afar: nobody needs to be asked to clear it.
    assert!(!too_near, "{detail}");
    assert!(
        (x - 41.0).abs() < 1.5 && (21.0..23.5).contains(&y),
        "blocked at ({x:.2}, {y:.2})"
    );
    assert!(detail.contains("no way through"), "{detail}");
    // From reaching the trolley: slowing and stopping in front of it, `stall_s` without
    // progress, asking to be let by (it might be people) while backing off to look again from
    // farther (the trolley is too near for the camera once the robot stands in front of it:
    // at most `LOOK_S`, 8 s), `stall_s` again, replanning finds no way, one more look, then
    // `give_up_s` of retries every `retry_s`.
    assert!(
        waited <= 2.0 * stall + 2.0 * 8.0 + give_up + 2.0 * retry + 5.0,
        "took {waited:.1} s after reaching the trolley"
    );
    assert!(waited >= give_up, "gave up after only {waited:.1} s");
    assert_eq!(t.score.collisions, 0, "hit {:?}", t.score.hit);
}

/// A way that blocked one goal is tried again by the next: what blocked it (people in a
/// doorway, a trolley) may have gone. The robot used to refuse every new goal that way for
/// `obstacle_ttl_s` (120 s) as having "no driveable path", so a task failed at once.
#[test]
fn a_way_blocked_before_is_tried_again_by_a_new_goal() {
    let b = office_floor_7();
    let mut cfg = NavConfig::default();
    cfg.blocked.give_up_s = 8.0;
    let s = site(&b, &cfg);
    let mut t = Trial::new(&b, s, SimConfig::default(), cfg, "cobot1", "7005").unwrap();
    // 7005's only door is the opening y = 6.0, x 20.6–21.6: boxes fill it.
    t.place_box("boxes", 7, (20.55, 6.0), (21.65, 6.3)).unwrap();
    let end = t.drive_to(1, go("7010"), 200.0);
    assert!(
        matches!(end, Ending::Status(NavState::Blocked { .. })),
        "expected blocked, got {end:?}"
    );
    assert!(
        !t.core.temporary_obstacles().is_empty(),
        "the boxes were not marked"
    );
    // Back into the office, away from the marks; the boxes are taken away meanwhile.
    let end = t.drive_to(2, go("7005"), 200.0);
    assert_eq!(end, Ending::Status(NavState::Arrived));
    t.remove("boxes").unwrap();
    let end = t.drive_to(3, go("7010"), 200.0);
    for (t, l) in &t.score.logs {
        eprintln!("{t:7.1} {l}");
    }
    assert_eq!(end, Ending::Status(NavState::Arrived));
    assert_eq!(t.score.collisions, 0, "hit {:?}", t.score.hit);
}

/// Something stood in the only doorway and went while the robot, stopped in front of it, was
/// too near for the camera to see it go (the camera measures nothing nearer than 0.5 m). The
/// robot must not take the remembered point for an obstacle for ever: it backs off, looks
/// again, sees the doorway clear and drives through (it used to report the path blocked, and
/// every later goal from there too).
#[test]
fn what_went_while_too_near_to_see_is_looked_at_again() {
    let b = office_floor_7();
    let cfg = NavConfig::default();
    let s = site(&b, &cfg);
    let mut t = Trial::new(&b, s, SimConfig::default(), cfg, "cobot1", "7005").unwrap();
    // 7005's door is the opening y = 6.0, x 20.6–21.6; a person-sized box stands in it.
    t.place_box("person", 7, (20.95, 6.05), (21.25, 6.35))
        .unwrap();
    let from = t.score.statuses.len();
    t.send_goal(1, go("7010"), None);
    // Wait until the robot has stopped in front of it.
    let mut near_for = 0.0;
    for _ in 0..600 {
        t.run_for(0.1);
        let (_, p) = t.truth();
        if p.dist(umr_map::Point::new(21.1, 6.2)) < 0.75 {
            near_for += 0.1;
        }
        if near_for >= 1.0 {
            break;
        }
    }
    assert!(
        near_for >= 1.0,
        "the robot never came up to the box: at {:?}",
        t.truth()
    );
    let (_, stopped_at) = t.truth();
    t.remove("person").unwrap();
    let end = t.wait_for(1, from, 200.0);
    for (t, l) in &t.score.logs {
        eprintln!("{t:7.1} {l}");
    }
    eprintln!(
        "stopped at ({:.2}, {:.2}); ending {end:?}; collisions {}",
        stopped_at.x, stopped_at.y, t.score.collisions
    );
    assert_eq!(end, Ending::Status(NavState::Arrived));
    if let Some(h) = t.score.hit_at.first() {
        let near: Vec<_> = t
            .score
            .trail
            .iter()
            .filter(|p| (p.0 - h.0).abs() < 1.5)
            .map(|p| format!("{:.1}:({:.2},{:.2})", p.0, p.1, p.2))
            .collect();
        eprintln!("trail around the first hit: {}", near.join(" "));
    }
    assert_eq!(t.score.collisions, 0, "hit {:?}", t.score.hit_at);
}

/// A navigation core fed by hand: robot cobot1 held at `pose` on floor 7 (its odometry never
/// moves, its camera sees nothing), 10 steps a second from `t0`.
struct Held {
    core: umr_navigation::NavCore,
    pose: Pose,
    t0: umr_msgs::SimTime,
}

impl Held {
    fn new(cfg: NavConfig, pose: Pose, goal: NavTarget) -> Held {
        use umr_agent::Core;
        let s = site(&office_floor_7(), &cfg);
        let mut h = Held {
            core: umr_navigation::NavCore::new("cobot1", s, cfg),
            pose,
            t0: umr_msgs::SimTime(1_000_000),
        };
        let mut out = umr_agent::Outputs::new();
        h.core.handle(h.t0, umr_agent::Input::Start, &mut out);
        h.odom(h.t0, &mut out);
        let go = umr_msgs::NavCommand::Go {
            goal_id: 1,
            target: goal,
            max_speed: None,
            cleared: false,
        };
        h.feed(
            h.t0,
            umr_msgs::keys::robot_nav_goal("cobot1"),
            &go,
            &mut out,
        );
        h
    }

    fn feed<T: serde::Serialize>(
        &mut self,
        now: umr_msgs::SimTime,
        key: String,
        msg: &T,
        out: &mut umr_agent::Outputs,
    ) {
        use umr_agent::Core;
        let payload = umr_msgs::encode(msg);
        self.core
            .handle(now, umr_agent::Input::Message { key, payload }, out);
    }

    fn odom(&mut self, now: umr_msgs::SimTime, out: &mut umr_agent::Outputs) {
        let odom = umr_msgs::Odometry {
            stamp: now,
            floor: 7,
            pose: self.pose,
            velocity: Twist::default(),
        };
        self.feed(now, umr_msgs::keys::robot_odom("cobot1"), &odom, out);
    }

    /// Step `k` (at `t0 + k/10 s`): odometry and an empty scan, after whatever `before` feeds.
    fn step(
        &mut self,
        k: u64,
        before: impl FnOnce(&mut Held, umr_msgs::SimTime, &mut umr_agent::Outputs),
    ) -> umr_agent::Outputs {
        let now = self.t0.plus_secs(k as f64 * 0.1);
        let mut out = umr_agent::Outputs::new();
        before(self, now, &mut out);
        self.odom(now, &mut out);
        let scan = empty_scan(now);
        self.feed(now, umr_msgs::keys::robot_scan("cobot1"), &scan, &mut out);
        out
    }

    /// The velocities commanded in `out`, map frame.
    fn commands(&self, out: &umr_agent::Outputs) -> Vec<(f64, f64)> {
        let (s, c) = self.pose.theta.sin_cos();
        out.published::<umr_msgs::CmdVel>(&umr_msgs::keys::robot_cmd_vel("cobot1"))
            .iter()
            .map(|m| {
                (
                    c * m.twist.vx - s * m.twist.vy,
                    s * m.twist.vx + c * m.twist.vy,
                )
            })
            .collect()
    }
}

fn pose_of(b: &Building, name: &str) -> Pose {
    let at = b.location(name).unwrap().pose;
    Pose {
        x: at.x,
        y: at.y,
        theta: at.theta,
    }
}

/// A robot held where it is (wheels slipping, or a person holding it) while its way looks
/// free: replanning finds the same path every time, so after `blocked.stuck_s` without
/// progress the goal ends blocked instead of replanning until the behaviour planner's leg
/// timeout.
#[test]
fn a_robot_that_cannot_move_gives_up_after_stuck_s() {
    use umr_msgs::{keys, NavStatus};
    let mut cfg = NavConfig::default();
    cfg.blocked.stuck_s = 30.0;
    let mut h = Held::new(cfg, pose_of(&office_floor_7(), "7001"), go("7010"));
    let mut ended: Option<(f64, NavState)> = None;
    let mut moving_cmds = 0;
    for k in 1..=1200 {
        let out = h.step(k, |_, _, _| {});
        moving_cmds += h
            .commands(&out)
            .iter()
            .filter(|c| c.0.hypot(c.1) > 0.01)
            .count();
        if let Some(st) = out
            .published::<NavStatus>(&keys::robot_nav_status("cobot1"))
            .into_iter()
            .find(|st| !matches!(st.state, NavState::Progress { .. }))
        {
            ended = Some((k as f64 * 0.1, st.state));
            break;
        }
    }
    let (after, state) = ended.expect("the goal never ended");
    assert!(moving_cmds > 50, "the robot never tried to drive");
    let NavState::Blocked { detail, .. } = &state else {
        panic!("expected blocked, got {state:?}");
    };
    assert!(detail.contains("no progress"), "{detail}");
    assert!((30.0..36.0).contains(&after), "ended after {after:.1} s");
}

/// A robot that creeps (at 0.05 m/s it gains less than a progress step within `stall_s`),
/// stalling and replanning over and over, still counts its way forward: it is not given up as
/// "no progress" after `stuck_s` while it gets nearer the goal. (Each replan used to start the
/// count again, and a robot creeping past people ended blocked.)
#[test]
fn a_robot_creeping_forward_is_not_given_up_as_stuck() {
    use umr_msgs::{keys, NavStatus};
    let mut cfg = NavConfig::default();
    cfg.blocked.stuck_s = 30.0;
    let start = pose_of(&office_floor_7(), "7001");
    let mut h = Held::new(cfg, start, go("7010"));
    let mut replans = 0;
    for k in 1..=900 {
        let out = h.step(k, |_, _, _| {});
        if let Some(st) = out
            .published::<NavStatus>(&keys::robot_nav_status("cobot1"))
            .into_iter()
            .find(|st| !matches!(st.state, NavState::Progress { .. }))
        {
            panic!(
                "the goal ended after {:.1} s: {:?}",
                k as f64 * 0.1,
                st.state
            );
        }
        replans += out
            .0
            .iter()
            .filter(
                |o| matches!(o, umr_agent::Output::Log { text, .. } if text.contains("replanned")),
            )
            .count();
        // The robot creeps where it is told, at 0.05 m/s at most.
        if let Some(&(vx, vy)) = h.commands(&out).last() {
            let v = vx.hypot(vy);
            if v > 1e-6 {
                let f = v.min(0.05) / v * 0.1;
                h.pose.x += vx * f;
                h.pose.y += vy * f;
            }
        }
    }
    let moved = (h.pose.x - start.x).hypot(h.pose.y - start.y);
    assert!(moved > 2.0, "it crept {moved:.2} m");
    assert!(replans >= 5, "it stalled and replanned {replans} times");
}

/// The velocities a core at 7001, sent toward 7010, commands over `secs` of empty scans,
/// with another robot of the fleet reported (on `umr/robot/cobot2/localization`) 0.55 m
/// along its path if `other` — beside or behind it the camera would not see it. Returns the
/// commands (map frame, the robot does not move) and the path's first direction. The robot
/// faces `theta` (default: the location's heading).
fn drive_with_other_robot(
    other: bool,
    theta: Option<f64>,
    secs: f64,
) -> (Vec<(f64, f64)>, (f64, f64)) {
    use umr_msgs::{keys, Localization};
    let mut pose = pose_of(&office_floor_7(), "7001");
    pose.theta = theta.unwrap_or(pose.theta);
    let mut h = Held::new(NavConfig::default(), pose, go("7010"));
    let loc = h
        .step(0, |_, _, _| {})
        .published::<Localization>(&keys::robot_localization("cobot1"))
        .pop()
        .expect("a localization");
    let next = loc
        .path
        .iter()
        .find(|p| (p[0] - pose.x).hypot(p[1] - pose.y) > 0.3)
        .expect("a path");
    let d = (next[0] - pose.x).hypot(next[1] - pose.y);
    let u = ((next[0] - pose.x) / d, (next[1] - pose.y) / d);
    let mut cmds = Vec::new();
    for k in 1..=(secs * 10.0) as u64 {
        let out = h.step(k, |h, now, out| {
            if other {
                let l = Localization {
                    stamp: now,
                    floor: 7,
                    pose: Pose {
                        x: pose.x + 0.55 * u.0,
                        y: pose.y + 0.55 * u.1,
                        theta: 0.0,
                    },
                    std_xy_m: 0.03,
                    std_theta_rad: 0.01,
                    path: Vec::new(),
                };
                h.feed(now, keys::robot_localization("cobot2"), &l, out);
            }
        });
        cmds.extend(h.commands(&out));
    }
    (cmds, u)
}

/// Another robot the camera does not see (the robots know each other's positions from the
/// bus): the safety layer never drives toward it.
#[test]
fn another_robot_of_the_fleet_is_kept_clear_of_unseen() {
    let toward = |(cmds, u): (Vec<(f64, f64)>, (f64, f64))| {
        cmds.iter()
            .map(|c| c.0 * u.0 + c.1 * u.1)
            .fold(f64::MIN, f64::max)
    };
    // Facing the way its path leaves (the robot is held there: odometry does not move).
    let (_, u) = drive_with_other_robot(false, None, 0.1);
    let facing = Some(u.1.atan2(u.0));
    let alone = toward(drive_with_other_robot(false, facing, 2.0));
    assert!(alone > 0.1, "alone it drives off: {alone:.3} m/s");
    let with = toward(drive_with_other_robot(true, facing, 2.0));
    assert!(
        with <= 0.01,
        "drove toward the other robot at {with:.3} m/s"
    );
}

/// A person stands in the only doorway of the room the robot leaves (a dead end while they
/// stand there): the robot asks to be let by, they step aside into the corridor, and it drives
/// out — instead of giving up on a blocked path.
#[test]
fn a_person_standing_in_the_way_is_asked_to_make_way() {
    let b = office_floor_7();
    let cfg = NavConfig::default();
    let s = site(&b, &cfg);
    let mut t = Trial::new(&b, s, SimConfig::default(), cfg, "cobot1", "7005").unwrap();
    // 7005's door is the opening y = 6.0, x 20.6–21.6; the person stands just outside it, in
    // the corridor, for ten minutes.
    t.add_stander("chatting", 7, (21.1, 6.35), 600.0).unwrap();
    let end = t.drive_to(1, go("7010"), 300.0);
    let sc = &t.score;
    for (t, l) in &sc.logs {
        eprintln!("{t:7.1} {l}");
    }
    eprintln!(
        "ending {end:?}; sim {:.0} s, excuses {:?}, collisions {}, min clearance {:.3} m at {:?}",
        t.world.elapsed_s(),
        sc.excuses,
        sc.collisions,
        sc.min_clearance_m,
        sc.min_clearance_at
    );
    assert_eq!(end, Ending::Status(NavState::Arrived));
    assert!(
        sc.excuses.iter().any(|e| e.1 == 1),
        "nobody made way: {:?}",
        sc.excuses
    );
    assert_eq!(sc.collisions, 0, "hit {:?}", sc.hit);
    assert!(sc.min_clearance_m > 0.0);
    // It waited for them rather than marking them as an obstacle and giving up.
    assert!(
        sc.logs.iter().any(|l| l.1.contains("asking to be let by")),
        "{:?}",
        sc.logs
    );
    assert!(
        !sc.logs.iter().any(|l| l.1.contains("no driveable path")),
        "it replanned round them: {:?}",
        sc.logs
    );
}

fn table_room() -> (Building, Building) {
    let text = include_str!("fixtures/table_room.toml");
    let with_table = Building::from_toml_str(text, "table_room.toml").unwrap();
    let mut without = with_table.clone();
    without.floors[0].furniture.clear();
    (with_table, without)
}

/// Distance from `(x, y)` to the table top's footprint.
fn to_table_top(x: f64, y: f64) -> f64 {
    umr_map::Rect::from_corners(umr_map::Point::new(5.0, 1.6), umr_map::Point::new(6.8, 6.4))
        .distance(umr_map::Point::new(x, y))
}

#[test]
fn a_table_the_map_lacks_is_driven_around_not_under() {
    // The sim has the table; navigation's map does not (it was moved in).
    let (sim_b, nav_b) = table_room();
    let cfg = NavConfig::default();
    let s = site(&nav_b, &cfg);
    let mut t = Trial::new(&sim_b, s, SimConfig::default(), cfg, "cobot1", "west").unwrap();
    let end = t.drive_to(1, go("east"), 120.0);
    let sc = &t.score;
    let closest = sc
        .trail
        .iter()
        .map(|p| to_table_top(p.1, p.2))
        .fold(f64::MAX, f64::min);
    for (t, l) in &sc.logs {
        eprintln!("{t:7.1} {l}");
    }
    eprintln!(
        "ending {end:?}; replans {}, collisions {} at {:?}, closest to the top {closest:.2} m",
        sc.replans, sc.collisions, sc.hit_at
    );
    assert_eq!(end, Ending::Status(NavState::Arrived));
    assert_eq!(sc.collisions, 0, "hit {:?}", sc.hit);
    assert!(
        closest > 0.25,
        "the robot's centre came {closest:.2} m from the top"
    );
    assert!(sc.replans >= 1);
}

/// Telepresence drive commands straight at the table, through the safety layer.
fn teleop_at_table(sensor: SensorChoice) -> Trial {
    let (sim_b, nav_b) = table_room();
    let cfg = NavConfig {
        sensor,
        ..NavConfig::default()
    };
    let mut sim_cfg = SimConfig::default();
    sim_cfg.laser.enabled = sensor == SensorChoice::Laser;
    let s = site(&nav_b, &cfg);
    let mut t = Trial::new(&sim_b, s, sim_cfg, cfg, "cobot1", "west").unwrap();
    for _ in 0..40 {
        t.teleop(
            Twist {
                vx: 0.5,
                vy: 0.0,
                omega: 0.0,
            },
            0.5,
        );
        t.run_for(0.3);
    }
    t
}

#[test]
fn teleop_stops_at_an_overhanging_table_top_with_the_depth_camera_not_with_a_laser() {
    let depth = teleop_at_table(SensorChoice::Scan);
    let (_, at) = depth.truth();
    eprintln!(
        "depth camera: stopped at x {:.2}, collisions {} {:?}",
        at.x, depth.score.collisions, depth.score.hit
    );
    assert_eq!(depth.score.collisions, 0, "hit {:?}", depth.score.hit);
    assert!(at.x > 3.0, "it did drive toward the table: x {:.2}", at.x);
    assert!(to_table_top(at.x, at.y) > 0.25);
    // For comparison: a planar laser sees only the legs, so the same commands drive the robot
    // under the top, into its edge.
    let laser = teleop_at_table(SensorChoice::Laser);
    let (_, at) = laser.truth();
    eprintln!(
        "laser: stopped at x {:.2}, collisions {} {:?}",
        at.x, laser.score.collisions, laser.score.hit
    );
    assert!(laser.score.collisions > 0);
    assert!(
        laser.score.hit.iter().any(|h| h.contains("long-table")),
        "{:?}",
        laser.score.hit
    );
}

#[test]
fn bad_goals_are_refused_with_a_reason() {
    let (b, _) = table_room();
    let cfg = NavConfig::default();
    let s = site(&b, &cfg);
    let mut t = Trial::new(&b, s, SimConfig::default(), cfg, "cobot1", "west").unwrap();
    let refused = |t: &mut Trial, id: u64, target: NavTarget| match t.drive_to(id, target, 1.0) {
        Ending::Status(NavState::Refused { reason }) => reason,
        other => panic!("goal {id}: expected refused, got {other:?}"),
    };
    let r = refused(&mut t, 1, go("nowhere"));
    assert!(
        r.contains("unknown location") && r.contains("nowhere"),
        "{r}"
    );
    let pose = |floor, x, y| NavTarget::Pose {
        floor,
        pose: Pose { x, y, theta: 0.0 },
    };
    let r = refused(&mut t, 2, pose(3, 2.0, 2.0));
    assert!(r.contains("no floor 3"), "{r}");
    // Inside the table's legs/top: not free space.
    let r = refused(&mut t, 3, pose(1, 5.9, 4.0));
    assert!(r.contains("not free space"), "{r}");
    // Inside the closet with no door: free, but no path reaches it.
    let r = refused(&mut t, 4, pose(1, 10.0, 6.9));
    assert!(r.contains("no driveable path"), "{r}");
    let r = refused(&mut t, 5, pose(1, 200.0, 4.0));
    assert!(!r.is_empty());
    // The robot did not move for any of them.
    let (_, at) = t.truth();
    assert!(at.dist(umr_map::Point::new(1.5, 4.0)) < 0.05);
}

/// From 7005 into 7110, 7005, 7120, 7108 and 7112 and out again (five doors) with the loop
/// late by `delays`: the trial and how each leg ended.
fn door_tour(b: &Building, s: &Arc<Site>, cfg: &NavConfig, delays: Delays) -> (Trial, Vec<Ending>) {
    let mut t = Trial::new(
        b,
        s.clone(),
        SimConfig::default(),
        cfg.clone(),
        "cobot1",
        "7005",
    )
    .unwrap();
    t.set_delays(delays);
    let ends = ["7110", "7005", "7120", "7108", "7112"]
        .iter()
        .enumerate()
        .map(|(k, room)| t.drive_to(k as u64 + 1, go(room), 200.0))
        .collect();
    (t, ends)
}

/// Into offices and out again through their doors with the loop late, as the bus and a loaded
/// machine make it at a high real-time factor. Before navigation steered from where the robot
/// is by then (turned as it will be), it touched door jambs in the first two (3 and 4
/// contacts).
#[test]
fn doors_are_passed_clear_with_a_late_loop() {
    let b = office_floor_7();
    let cfg = NavConfig::default();
    let s = site(&b, &cfg);
    let late = [
        // Scans and commands a tenth of a second late, and navigation not run at all for
        // 0.15 s every two seconds (the longest the sim agent runs a robot on one command
        // before it waits for the controller).
        Delays {
            sense_s: 0.1,
            act_s: 0.1,
            stall_every_s: 2.0,
            stall_s: 0.15,
        },
        // Scans 0.2 s late.
        Delays {
            sense_s: 0.2,
            ..Delays::default()
        },
        Delays {
            sense_s: 0.15,
            act_s: 0.05,
            stall_every_s: 2.0,
            stall_s: 0.1,
        },
    ];
    for delays in late {
        let (t, ends) = door_tour(&b, &s, &cfg, delays);
        let sc = &t.score;
        eprintln!(
            "{delays:?}: ends {ends:?}; sim {:.0} s, collisions {} at {:?}, min clearance {:.3} m at {:?}",
            t.world.elapsed_s(),
            sc.collisions,
            sc.hit_at,
            sc.min_clearance_m,
            sc.min_clearance_at
        );
        assert!(
            ends.iter().all(|e| *e == Ending::Status(NavState::Arrived)),
            "{delays:?}: {ends:?}"
        );
        assert_eq!(sc.collisions, 0, "{delays:?}: hit {:?}", sc.hit_at);
        assert!(sc.min_clearance_m > 0.0);
    }
}

/// A depth scan at `now` that sees nothing (64 rays, 57°, 0.5–4 m).
fn empty_scan(now: umr_msgs::SimTime) -> umr_msgs::Scan {
    umr_msgs::Scan {
        stamp: now,
        angle_min: -0.5,
        angle_step: 1.0 / 63.0,
        range_min_m: 0.5,
        range_max_m: 4.0,
        ranges: vec![None; 64],
    }
}

/// Feeds `core` odometry on `floor` at `pose` and an empty scan, at `now`.
fn odom_and_scan(
    core: &mut umr_navigation::NavCore,
    now: umr_msgs::SimTime,
    floor: i32,
    pose: Pose,
    out: &mut umr_agent::Outputs,
) {
    use umr_agent::Core;
    let odom = umr_msgs::Odometry {
        stamp: now,
        floor,
        pose,
        velocity: Twist::default(),
    };
    let scan = empty_scan(now);
    for (key, payload) in [
        (
            umr_msgs::keys::robot_odom("cobot1"),
            umr_msgs::encode(&odom),
        ),
        (
            umr_msgs::keys::robot_scan("cobot1"),
            umr_msgs::encode(&scan),
        ),
    ] {
        core.handle(now, umr_agent::Input::Message { key, payload }, out);
    }
}

/// The end of an elevator ride reaches the behaviour planner, which sends the goal on the new
/// floor, on another stream than the odometry from that floor: the goal waits a moment for the
/// robot to be there, and is refused only if it never is.
#[test]
fn a_goal_on_the_floor_the_robot_is_arriving_on_waits_for_it() {
    use umr_agent::Core;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../maps/office.toml");
    let b = umr_map::load(path).expect("the default map loads");
    let cfg = NavConfig::default();
    let s = site(&b, &cfg);
    let lobby = |floor: i32| pose_of(&b, &format!("elevator-A-{floor}"));
    let statuses = |out: &umr_agent::Outputs| -> Vec<umr_msgs::NavStatus> {
        out.published(&umr_msgs::keys::robot_nav_status("cobot1"))
    };
    for arrives in [true, false] {
        let mut core = umr_navigation::NavCore::new("cobot1", s.clone(), cfg.clone());
        let t0 = umr_msgs::SimTime(1_000_000);
        let mut out = umr_agent::Outputs::new();
        core.handle(t0, umr_agent::Input::Start, &mut out);
        odom_and_scan(&mut core, t0, 7, lobby(7), &mut out);
        let go = umr_msgs::NavCommand::Go {
            goal_id: 5,
            target: go("8001"),
            max_speed: None,
            cleared: false,
        };
        let key = umr_msgs::keys::robot_nav_goal("cobot1");
        core.handle(
            t0,
            umr_agent::Input::Message {
                key,
                payload: umr_msgs::encode(&go),
            },
            &mut out,
        );
        assert!(statuses(&out).is_empty(), "{:?}", statuses(&out));
        // Still floor 7 for a second.
        for k in 1..=10 {
            odom_and_scan(
                &mut core,
                t0.plus_secs(k as f64 * 0.1),
                7,
                lobby(7),
                &mut out,
            );
        }
        assert!(statuses(&out).is_empty(), "{:?}", statuses(&out));
        let floor = if arrives { 8 } else { 7 };
        for k in 11..=40 {
            let p = if arrives { lobby(8) } else { lobby(7) };
            odom_and_scan(&mut core, t0.plus_secs(k as f64 * 0.1), floor, p, &mut out);
        }
        let st = statuses(&out);
        assert!(!st.is_empty());
        assert_eq!(st[0].goal_id, 5);
        match (&st[0].state, arrives) {
            (NavState::Progress { .. }, true) => {
                assert_eq!(st[0].stamp, t0.plus_secs(1.1), "{st:?}");
            }
            (NavState::Refused { reason }, false) => {
                assert!(reason.contains("ride an elevator first"), "{reason}");
                assert_eq!(st[0].stamp, t0.plus_secs(3.0), "{st:?}");
                assert_eq!(st.len(), 1, "{st:?}");
            }
            other => panic!("{other:?}"),
        }
    }
}

/// The same tour over a grid of late loops, printed (`cargo test -p umr-navigation --test sim
/// sweep_late_loops -- --ignored --nocapture`); docs/navigation.md has its figures.
#[test]
#[ignore]
fn sweep_late_loops() {
    let b = office_floor_7();
    let cfg = NavConfig::default();
    let s = site(&b, &cfg);
    for sense in [0.05, 0.1, 0.15, 0.2] {
        for act in [0.0, 0.05, 0.1] {
            for stall in [0.0, 0.1, 0.15, 0.25] {
                let d = Delays {
                    sense_s: sense,
                    act_s: act,
                    stall_every_s: 2.0,
                    stall_s: stall,
                };
                let (t, ends) = door_tour(&b, &s, &cfg, d);
                let ok = ends
                    .iter()
                    .filter(|e| **e == Ending::Status(NavState::Arrived))
                    .count();
                eprintln!(
                    "SWEEP sense {sense} act {act} stall {stall}: arrived {ok}/5 collisions {} min {:.3}",
                    t.score.collisions, t.score.min_clearance_m
                );
            }
        }
    }
}

/// A robot in 7005 just inside its door, held there, with something 0.55 m ahead in the
/// doorway that the camera saw once and cannot measure any more (nearer than 0.6 m): the
/// only way out is shut by what it cannot tell gone. The goal ends blocked `too_near`; a new
/// goal sent `cleared` (a person looked and pressed Done) forgets it and drives out, while a
/// new goal without `cleared` still knows it. Returns how the first goal ended, the fastest
/// northward command and the nearest gap of the 2 s after the second goal.
fn hemmed_in_then_sent_again(cleared: bool) -> (NavState, f64, f64) {
    use umr_msgs::{keys, NavStatus};
    let pose = Pose {
        x: 21.1,
        y: 5.4,
        theta: std::f64::consts::FRAC_PI_2,
    };
    let mut h = Held::new(NavConfig::default(), pose, go("7010"));
    let mut ended = None;
    for k in 1..=1500 {
        let out = h.step(k, |h, now, out| {
            if k == 1 {
                // Seen once, straight ahead (the rays round 0 rad) at 0.55 m.
                let mut scan = empty_scan(now);
                for r in &mut scan.ranges[29..=34] {
                    *r = Some(0.55);
                }
                h.feed(now, keys::robot_scan("cobot1"), &scan, out);
            }
        });
        if let Some(st) = out
            .published::<NavStatus>(&keys::robot_nav_status("cobot1"))
            .into_iter()
            .find(|st| !matches!(st.state, NavState::Progress { .. }))
        {
            ended = Some((k, st.state));
            break;
        }
    }
    let (k, state) = ended.expect("the goal never ended");
    eprintln!("goal 1 ended after {:.1} s: {state:?}", k as f64 * 0.1);
    let go2 = umr_msgs::NavCommand::Go {
        goal_id: 2,
        target: go("7010"),
        max_speed: None,
        cleared,
    };
    let mut north = 0.0f64;
    let mut gap = f64::MAX;
    for j in 1..=20 {
        let out = h.step(k + j, |h, now, out| {
            if j == 1 {
                h.feed(now, keys::robot_nav_goal("cobot1"), &go2, out);
            }
        });
        north = h.commands(&out).iter().map(|c| c.1).fold(north, f64::max);
        gap = gap.min(h.core.last_step().nearest_gap_m);
    }
    (state, north, gap)
}

#[test]
fn a_robot_hemmed_in_by_what_it_cannot_measure_goes_on_once_a_person_cleared_the_way() {
    let (state, north, gap) = hemmed_in_then_sent_again(true);
    let NavState::Blocked {
        too_near, detail, ..
    } = &state
    else {
        panic!("expected blocked, got {state:?}");
    };
    assert!(*too_near, "{detail}");
    assert!(detail.contains("too near to measure"), "{detail}");
    assert!(
        north > 0.1,
        "cleared, it drove north at {north:.3} m/s at most"
    );
    assert!(gap > 0.45, "cleared, the nearest thing was {gap:.2} m away");

    // The control: sent again without `cleared`, it still knows the point ahead (and the
    // safety layer keeps its gap from it).
    let (_, _, gap) = hemmed_in_then_sent_again(false);
    assert!(gap < 0.35, "the point ahead was {gap:.2} m away");
}
