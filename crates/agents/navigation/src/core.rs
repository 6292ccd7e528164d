//! The navigation core of one robot: odometry, scans, goals and telepresence drive commands
//! in; velocity commands, goal statuses and the pose estimate out. No I/O, no clock: time is
//! the `now` of each input, and the control loop runs once per scan.
//!
//! A goal (a named location or a pose on the robot's floor) is planned on the map with
//! [`umr_map::NavMap::plan_avoiding`] and followed by steering to a carrot on the path; every
//! velocity passes the [`SafetyLayer`]. When the robot makes no progress for
//! `blocked.stall_s`, what it sees on the path ahead becomes temporary obstacles of the
//! planner and it replans (the corridors form loops, so there is often another way); with no
//! way through for `blocked.give_up_s` the goal ends `Blocked` with where.
//!
//! Elevators: the behaviour planner sends the robot to the lobby (or to a pose inside the
//! car, which means the same: the map's and the sim's cars are closed boxes and the sim moves
//! a robot standing at the lobby), the robot stops there facing the car, and after the ride
//! odometry restarts at the new floor's lobby, where localization starts again. A robot that
//! finds itself inside a car's footprint (an open car on a real robot) drives straight out to
//! the lobby before following its path.

use std::sync::Arc;

use umr_agent::{Core, Declarations, Input, Outputs};
use umr_map::{Blocker, Leg, Place, Point, Shape};
use umr_msgs::{
    decode, keys, CmdVel, ExcuseMe, Localization, NavCommand, NavState, NavStatus, NavTarget,
    Odometry, Pose, Scan, SimTime, TeleopDrive, Twist,
};

use crate::config::{NavConfig, SensorChoice};
use crate::follow::{eta_s, PathFollower};
use crate::localize::{Estimate, ParticleFilter};
use crate::pose::{between, compose, inverse, point, to_local, to_parent, wrap};
use crate::safety::{LocalPoint, ObstacleMemory, SafeCommand, SafetyLayer};
use crate::site::Site;

struct Keys {
    odom: String,
    sensor: String,
    /// The planar laser, when localization uses it beside the depth camera.
    laser: Option<String>,
    goal: String,
    teleop: String,
    cmd_vel: String,
    status: String,
    excuse: String,
    localization: String,
    /// Every robot's localization (the fleet's own positions: other robots are obstacles
    /// the camera may not see, beside or behind).
    fleet: String,
}

/// Another robot of the fleet, from its localization.
struct OtherRobot {
    floor: i32,
    at: Point,
    stamp: SimTime,
    /// Velocity from its last two poses, m/s (map frame).
    vel: (f64, f64),
}

/// A goal being driven to.
struct Run {
    goal_id: u64,
    floor: i32,
    goal: Pose,
    /// Whether the goal's heading matters (a location's stop pose, a car pose).
    face_goal: bool,
    max_speed: f64,
    follower: PathFollower,
    /// The least distance left along the path when progress was last counted.
    best_left_m: f64,
    /// The distance left along the path at the last control step.
    left_m: f64,
    /// The stall timer: the last progress, or the last replan or look.
    progress_at: SimTime,
    /// The last real progress along the path (for `blocked.stuck_s`).
    moved_at: SimTime,
    /// Backing off to look again at what is too near to be measured.
    look: Option<LookAgain>,
    /// How many looks this goal has had.
    looks: u32,
    /// What a look found still there (odometry frame): not looked at again.
    confirmed: Vec<Point>,
    /// Of those, what a look found still there having backed off far enough to see it
    /// (odometry frame): real, so not "too near to measure" when the goal ends blocked.
    seen_still: Vec<Point>,
    /// The first time a replan found no way through.
    no_way_since: Option<SimTime>,
    /// Why the last replan found no way.
    no_way: Option<String>,
    last_report: Option<SimTime>,
    /// When the robot last asked to be let by.
    excused_at: Option<SimTime>,
}

enum Mode {
    Idle,
    Goal(Box<Run>),
    Teleop { twist: Twist, until: SimTime },
}

/// The robot backs away from remembered points too near for the camera to measure (which
/// it therefore can neither confirm nor see gone), facing them, until they are far enough
/// to be seen again: a person who stood there and walked on is then seen gone.
struct LookAgain {
    /// The points' centre, odometry frame.
    at: Point,
    until: SimTime,
}

/// How long one look may take, and how many a goal may have.
const LOOK_S: f64 = 8.0;
const LOOKS_PER_GOAL: u32 = 3;
/// What is still seen within `CONFIRM_AROUND_M` of a look's spot after it is real: points
/// within `CONFIRM_M` of it are not looked at again.
const CONFIRM_AROUND_M: f64 = 1.5;
const CONFIRM_M: f64 = 0.1;
/// Backing-off speed (the safety layer caps it further in directions the camera misses).
const LOOK_SPEED_M_S: f64 = 0.1;
/// Room the robot wants free the way it backs off to look again, metres (from 0.43 m to 0.68,
/// where the camera sees again).
const LOOK_ROOM_M: f64 = 0.25;

/// A temporary obstacle of the planner.
struct TempObstacle {
    blocker: Blocker,
    until: SimTime,
}

/// Figures of the last control step, for tests and the benchmark.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepInfo {
    pub nearest_gap_m: f64,
    pub limited: bool,
    pub emergency: bool,
    pub replans: u64,
}

/// The navigation core of one robot.
pub struct NavCore {
    robot: String,
    keys: Keys,
    cfg: NavConfig,
    site: Arc<Site>,
    safety: SafetyLayer,
    filter: Option<ParticleFilter>,
    floor: i32,
    /// The latest odometry, and the odometry pose the filter was last moved to.
    odom: Option<Odometry>,
    filter_odom: Pose,
    memory: ObstacleMemory,
    last_cmd: Twist,
    last_scan: Option<SimTime>,
    /// When a laser scan last localized the robot (the depth camera's scans then do not).
    last_laser: Option<SimTime>,
    mode: Mode,
    /// A goal on another floor than the robot's, waiting (a while) for odometry to show the
    /// robot there: the end of an elevator ride reaches the planner, which sends the goal, on
    /// another stream than the odometry from the new floor.
    pending: Option<Pending>,
    temp: Vec<TempObstacle>,
    info: StepInfo,
    /// Remembered points nearer than this cannot be measured again (the camera's minimum
    /// range and a margin, from the last scan).
    blind_m: f64,
    others: std::collections::HashMap<String, OtherRobot>,
}

impl NavCore {
    /// A core for robot `robot` on `site`; `cfg` must have passed [`NavConfig::check`].
    pub fn new(robot: &str, site: Arc<Site>, cfg: NavConfig) -> Self {
        let sensor = match cfg.sensor {
            SensorChoice::Scan => keys::robot_scan(robot),
            SensorChoice::Laser => keys::robot_laser(robot),
        };
        NavCore {
            robot: robot.to_string(),
            keys: Keys {
                odom: keys::robot_odom(robot),
                sensor,
                laser: (cfg.sensor == SensorChoice::Scan && cfg.localization.use_laser)
                    .then(|| keys::robot_laser(robot)),
                goal: keys::robot_nav_goal(robot),
                teleop: keys::robot_nav_teleop(robot),
                cmd_vel: keys::robot_cmd_vel(robot),
                status: keys::robot_nav_status(robot),
                excuse: keys::robot_nav_excuse(robot),
                localization: keys::robot_localization(robot),
                fleet: keys::ALL_LOCALIZATIONS.to_string(),
            },
            safety: SafetyLayer::new(&cfg.base, &cfg.safety),
            cfg,
            site,
            filter: None,
            floor: 0,
            odom: None,
            filter_odom: Pose::default(),
            memory: ObstacleMemory::new(),
            last_cmd: Twist::default(),
            last_scan: None,
            last_laser: None,
            mode: Mode::Idle,
            pending: None,
            temp: Vec::new(),
            info: StepInfo::default(),
            blind_m: 0.6,
            others: std::collections::HashMap::new(),
        }
    }

    /// The pose estimate (map frame) and the floor, once odometry has arrived.
    pub fn estimate(&self) -> Option<(i32, Estimate)> {
        let f = self.filter.as_ref()?;
        let mut e = f.estimate();
        // The filter was moved to `filter_odom`; add the motion since.
        if let Some(o) = &self.odom {
            e.pose = compose(e.pose, between(self.filter_odom, o.pose));
        }
        Some((self.floor, e))
    }

    /// Whether a goal is being driven to.
    pub fn busy(&self) -> bool {
        !matches!(self.mode, Mode::Idle)
    }

    pub fn last_step(&self) -> StepInfo {
        self.info
    }

    /// The temporary obstacles the planner avoids now.
    pub fn temporary_obstacles(&self) -> Vec<Blocker> {
        self.temp.iter().map(|t| t.blocker.clone()).collect()
    }

    fn status(&self, out: &mut Outputs, goal_id: u64, now: SimTime, state: NavState) {
        out.publish(
            self.keys.status.clone(),
            &NavStatus {
                goal_id,
                stamp: now,
                state,
            },
        );
    }

    /// Ends goal `id` as blocked at `here`, with why; `too_near`: part of what blocks it is
    /// too near to measure (see [`NavState::Blocked`]).
    #[allow(clippy::too_many_arguments)]
    fn end_blocked(
        &mut self,
        out: &mut Outputs,
        id: u64,
        now: SimTime,
        floor: i32,
        here: Point,
        detail: String,
        too_near: bool,
    ) {
        let detail = if too_near {
            format!("{detail} (something too near to measure blocks the way)")
        } else {
            detail
        };
        out.log(tracing::Level::WARN, format!("goal {id}: {detail}"));
        self.mode = Mode::Idle;
        self.status(
            out,
            id,
            now,
            NavState::Blocked {
                floor,
                x: here.x,
                y: here.y,
                detail,
                too_near,
            },
        );
    }

    fn on_odom(&mut self, odom: Odometry) {
        match (&mut self.filter, &self.odom) {
            (None, _) => {
                self.filter = Some(ParticleFilter::new(&self.cfg.localization, odom.pose));
                self.filter_odom = odom.pose;
                self.floor = odom.floor;
            }
            (Some(f), Some(prev)) => {
                let delta = between(self.filter_odom, odom.pose);
                if odom.floor != prev.floor {
                    // An elevator ride: odometry restarts at the new floor's lobby.
                    f.reset(odom.pose);
                    self.memory.clear();
                } else if delta.x.hypot(delta.y) > 1.0 {
                    // A jump of the base's odometry: keep the believed pose moved by the jump
                    // and spread the particles again.
                    let believed = compose(f.estimate().pose, delta);
                    f.reset(believed);
                    self.memory.clear();
                } else {
                    f.predict(delta);
                }
                self.filter_odom = odom.pose;
                self.floor = odom.floor;
            }
            (Some(_), None) => {}
        }
        self.odom = Some(odom);
    }

    fn on_goal(&mut self, now: SimTime, cmd: NavCommand, out: &mut Outputs) {
        match cmd {
            NavCommand::Cancel { goal_id } => {
                if self.pending.as_ref().is_some_and(|p| p.goal_id == goal_id) {
                    self.pending = None;
                    self.status(out, goal_id, now, NavState::Cancelled);
                }
                if let Mode::Goal(run) = &self.mode {
                    if run.goal_id == goal_id {
                        self.mode = Mode::Idle;
                        self.status(out, goal_id, now, NavState::Cancelled);
                    }
                }
            }
            NavCommand::Go {
                goal_id,
                target,
                max_speed,
                cleared,
            } => {
                // A new goal replaces the one under way (or waiting).
                if let Some(p) = self.pending.take() {
                    if p.goal_id != goal_id {
                        self.status(out, p.goal_id, now, NavState::Cancelled);
                    }
                }
                if let Mode::Goal(run) = &self.mode {
                    if run.goal_id != goal_id {
                        let old = run.goal_id;
                        self.status(out, old, now, NavState::Cancelled);
                    }
                }
                self.mode = Mode::Idle;
                if cleared {
                    self.forget_cleared(goal_id, out);
                }
                self.begin(now, goal_id, target, max_speed, true, out);
            }
        }
    }

    /// Whether the goal under way, at `here`, has unmapped points too near to measure on its
    /// side toward the path that no look has seen still there (see [`unmeasured`]).
    fn too_near_unseen(&self, here: Point) -> bool {
        let (Mode::Goal(run), Some(odom), Some((_, est))) =
            (&self.mode, &self.odom, self.estimate())
        else {
            return false;
        };
        let map_from_odom = compose(est.pose, inverse(odom.pose));
        let next = next_on_path(run, here);
        unmeasured(
            &self.memory,
            self.blind_m,
            odom.pose,
            map_from_odom,
            here,
            next,
        )
        .any(|p| apart(&run.seen_still, p.at))
    }

    /// A person has cleared the way around the robot: what it remembers too near to measure
    /// (and could therefore neither confirm nor see gone) goes, with the temporary obstacles
    /// of the planner around it.
    fn forget_cleared(&mut self, goal_id: u64, out: &mut Outputs) {
        let Some(odom) = &self.odom else {
            return;
        };
        let points = self.memory.forget_unmapped_near(
            Point::new(odom.pose.x, odom.pose.y),
            self.blind_m + CLEARED_EXTRA_M,
        );
        let before = self.temp.len();
        if let Some((floor, est)) = self.estimate() {
            let here = point(est.pose);
            self.temp.retain(|t| {
                t.blocker.floor != floor || t.blocker.shape.distance(here) > CLEARED_TEMP_M
            });
        }
        out.log(
            tracing::Level::INFO,
            format!(
                "goal {goal_id}: a person cleared the way: forgot {points} point(s) too near to measure and {} temporary obstacle(s)",
                before - self.temp.len()
            ),
        );
    }

    /// Starts goal `goal_id`, or refuses it; a goal on another floor may wait for the robot
    /// to arrive there (`may_wait`).
    fn begin(
        &mut self,
        now: SimTime,
        goal_id: u64,
        target: NavTarget,
        max_speed: Option<f64>,
        may_wait: bool,
        out: &mut Outputs,
    ) {
        match self.start_goal(now, goal_id, &target, max_speed) {
            Ok(run) => {
                out.log(
                    tracing::Level::INFO,
                    format!("goal {goal_id}: {:.1} m to go", run.follower.length_m()),
                );
                self.status(
                    out,
                    goal_id,
                    now,
                    NavState::Progress {
                        distance_left_m: run.follower.length_m(),
                        eta_s: eta_s(run.follower.length_m(), self.cruise(run.max_speed)),
                    },
                );
                self.mode = Mode::Goal(Box::new(run));
            }
            Err(GoalError {
                other_floor: Some(floor),
                ..
            }) if may_wait => {
                out.log(
                    tracing::Level::INFO,
                    format!(
                        "goal {goal_id} is on floor {floor}: it waits up to {FLOOR_WAIT_S} s for the robot to be there"
                    ),
                );
                self.pending = Some(Pending {
                    goal_id,
                    target,
                    max_speed,
                    floor,
                    until: now.plus_secs(FLOOR_WAIT_S),
                });
            }
            Err(GoalError { reason, .. }) => {
                out.log(
                    tracing::Level::WARN,
                    format!("goal {goal_id} refused: {reason}"),
                );
                self.status(out, goal_id, now, NavState::Refused { reason });
            }
        }
    }

    /// Starts the waiting goal once the robot is on its floor, or refuses it when the wait is
    /// over.
    fn check_pending(&mut self, now: SimTime, out: &mut Outputs) {
        let here = self.odom.as_ref().map(|o| o.floor);
        let due = |p: &Pending| here == Some(p.floor) || now >= p.until;
        if let Some(p) = self.pending.take_if(|p| due(p)) {
            self.begin(now, p.goal_id, p.target, p.max_speed, false, out);
        }
    }

    fn cruise(&self, max_speed: f64) -> f64 {
        self.site.nav.config().speed_m_s.min(max_speed)
    }

    /// Checks and plans a goal; the error is the reason it is refused.
    fn start_goal(
        &mut self,
        now: SimTime,
        goal_id: u64,
        target: &NavTarget,
        max_speed: Option<f64>,
    ) -> Result<Run, GoalError> {
        let Some((floor, est)) = self.estimate() else {
            return Err(GoalError::from(
                "no odometry received yet: navigation does not know where the robot is".to_string(),
            ));
        };
        let (goal_floor, goal, face_goal) = match target {
            NavTarget::Location { name } => {
                let l = self
                    .site
                    .building
                    .location(name)
                    .ok_or_else(|| format!("unknown location {name:?}"))?;
                (
                    l.floor,
                    Pose {
                        x: l.pose.x,
                        y: l.pose.y,
                        theta: l.pose.theta,
                    },
                    true,
                )
            }
            NavTarget::Pose { floor, pose } => {
                if self.site.building.floor(*floor).is_none() {
                    return Err(format!("the building has no floor {floor}").into());
                }
                (*floor, *pose, true)
            }
        };
        // A pose inside an elevator car: the map's and the sim's cars are closed boxes the
        // robot is moved in by the ride from the lobby, so "into the car" is the lobby,
        // facing the car's door.
        let (goal, face_goal) = match self.site.elevator_at(goal_floor, point(goal)) {
            Some(e) => {
                let lobby = self.site.lobby(e, goal_floor).ok_or_else(|| {
                    format!("elevator {:?} has no lobby on floor {goal_floor}", e.name)
                })?;
                let c = e.shaft.center();
                let theta = (c.y - lobby.y).atan2(c.x - lobby.x);
                (
                    Pose {
                        x: lobby.x,
                        y: lobby.y,
                        theta,
                    },
                    true,
                )
            }
            None => (goal, face_goal),
        };
        if goal_floor != floor {
            return Err(GoalError {
                reason: format!(
                    "the goal is on floor {goal_floor} and the robot on floor {floor}: ride an elevator first"
                ),
                other_floor: Some(goal_floor),
            });
        }
        let pts = self.plan_points(floor, point(est.pose), point(goal), true)?;
        let max_speed = max_speed
            .unwrap_or(self.cfg.base.max_speed_m_s)
            .min(self.cfg.base.max_speed_m_s);
        let follower = PathFollower::new(pts);
        Ok(Run {
            goal_id,
            floor,
            goal,
            face_goal,
            max_speed,
            best_left_m: follower.length_m(),
            left_m: follower.length_m(),
            follower,
            progress_at: now,
            moved_at: now,
            look: None,
            looks: 0,
            confirmed: Vec::new(),
            seen_still: Vec::new(),
            no_way_since: None,
            no_way: None,
            last_report: Some(now),
            excused_at: None,
        })
    }

    /// The path from `from` to `to` on `floor`, avoiding the live temporary obstacles, with
    /// the straight drives into and out of elevator cars.
    /// A path from `from` to `to` around the temporary obstacles. For a new goal
    /// (`fresh_goal`), a failure is retried without the obstacles right around the robot.
    fn plan_points(
        &self,
        floor: i32,
        from: Point,
        to: Point,
        fresh_goal: bool,
    ) -> Result<Vec<Point>, String> {
        let site = &self.site;
        let mut pts = Vec::new();
        let mut start = from;
        if let Some(e) = site.elevator_at(floor, from) {
            let lobby = site
                .lobby(e, floor)
                .ok_or_else(|| format!("elevator {:?} has no lobby on floor {floor}", e.name))?;
            pts.push(from);
            start = lobby.point();
        }
        let end = to;
        let blockers = self.temporary_obstacles();
        let plan = |blockers: &[Blocker]| {
            site.nav.plan_avoiding(
                Place { floor, at: start },
                Place { floor, at: end },
                blockers,
            )
        };
        let path = match plan(&blockers) {
            Ok(p) => p,
            // What the robot saw before this goal can shut every way out: what it saw right
            // around itself (its own localization error makes a wall beside it look like an
            // obstacle, and a robot standing in a doorway then never leaves), and what blocked
            // an earlier goal (people in a doorway, who have long gone). For a new goal, try
            // once more without those near it, then without any: if they are real, the safety
            // layer stops the robot short of them, they are seen again, and the blocked
            // handling (which never drops them) decides. Only the map itself refuses a goal.
            Err(first) if fresh_goal => {
                let far: Vec<Blocker> = blockers
                    .iter()
                    .filter(|b| b.floor != floor || b.shape.distance(start) > NEAR_SELF_M)
                    .cloned()
                    .collect();
                match (far.len() < blockers.len())
                    .then(|| plan(&far).ok())
                    .flatten()
                {
                    Some(p) => p,
                    None => plan(&[]).map_err(|_| first.to_string())?,
                }
            }
            Err(e) => return Err(e.to_string()),
        };
        for leg in path.legs {
            if let Leg::Drive { waypoints, .. } = leg {
                pts.extend(waypoints);
            }
        }
        if pts.is_empty() {
            pts.push(start);
        }
        Ok(pts)
    }

    fn on_other(&mut self, robot: String, l: Localization) {
        let at = point(l.pose);
        let vel = match self.others.get(&robot) {
            Some(o) if o.floor == l.floor && l.stamp > o.stamp => {
                let dt = l.stamp.secs_since(o.stamp);
                if dt < 1.0 {
                    let v = ((at.x - o.at.x) / dt, (at.y - o.at.y) / dt);
                    // Smoothed: poses are estimates and come at the scan rate.
                    (0.5 * o.vel.0 + 0.5 * v.0, 0.5 * o.vel.1 + 0.5 * v.1)
                } else {
                    (0.0, 0.0)
                }
            }
            Some(o) if l.stamp <= o.stamp && o.floor == l.floor => return,
            _ => (0.0, 0.0),
        };
        self.others.insert(
            robot,
            OtherRobot {
                floor: l.floor,
                at,
                stamp: l.stamp,
                vel,
            },
        );
    }

    fn on_teleop(&mut self, now: SimTime, d: TeleopDrive, out: &mut Outputs) {
        if let Mode::Goal(run) = &self.mode {
            let id = run.goal_id;
            self.status(out, id, now, NavState::Cancelled);
        }
        self.mode = Mode::Teleop {
            twist: d.twist,
            until: now.plus_secs(d.hold_s),
        };
    }

    /// A planar laser scan, used to localize (the depth camera's scans feed the safety layer).
    fn on_laser(&mut self, now: SimTime, scan: Scan) {
        let Some(odom) = &self.odom else {
            return;
        };
        let (Some(f), Some(field)) = (&mut self.filter, self.site.laser_field(self.floor)) else {
            return;
        };
        self.last_laser = Some(now);
        if f.wants_scan() {
            f.update(&scan, field, taken_at(odom, &scan));
        }
    }

    /// One control step: localize, update what is seen, decide the velocity, report.
    fn on_scan(&mut self, now: SimTime, scan: Scan, out: &mut Outputs) {
        self.check_pending(now, out);
        let dt = self
            .last_scan
            .map(|t| now.secs_since(t))
            .unwrap_or(0.1)
            .clamp(0.02, 0.3);
        self.last_scan = Some(now);
        self.blind_m = scan.range_min_m + 0.1;
        let Some(odom) = self.odom.clone() else {
            return;
        };
        let site = self.site.clone();
        let Some(field) = site.field(self.floor) else {
            return;
        };
        let taken_at = taken_at(&odom, &scan);
        let scan_odom = compose(odom.pose, taken_at);
        let laser_fresh = self
            .last_laser
            .is_some_and(|t| now.secs_since(t) <= LASER_FRESH_S);
        if let Some(f) = &mut self.filter {
            if f.wants_scan() && !laser_fresh {
                f.update(&scan, field, taken_at);
            }
        }
        let Some((floor, est)) = self.estimate() else {
            return;
        };
        // Map pose of the odometry frame: turns odometry-frame points into map points.
        let map_from_odom = compose(est.pose, inverse(odom.pose));
        self.memory
            .insert(now, scan_odom, &scan, &self.cfg.safety, |p| {
                let m = to_parent(map_from_odom, p);
                field.distance(m.x, m.y) < 0.15
            });
        let mut local: Vec<LocalPoint> = self
            .memory
            .points()
            .iter()
            .map(|p| {
                let l = to_local(odom.pose, p.at);
                LocalPoint {
                    x: l.x,
                    y: l.y,
                    mapped: p.mapped,
                }
            })
            .collect();
        // The map's outline around the robot, placed by the pose estimate: the walls and
        // furniture beside and behind it, and those too near for the camera.
        if let Some(o) = site.outline(floor) {
            o.near(point(est.pose), OUTLINE_RANGE_M, |m| {
                let l = to_local(est.pose, m);
                local.push(LocalPoint {
                    x: l.x,
                    y: l.y,
                    mapped: true,
                });
            });
        }
        // The other robots of the fleet on this floor, where they are and where they will be
        // in a moment: their rims, as obstacles the map does not have.
        let here = point(est.pose);
        for o in self.others.values() {
            let age = now.secs_since(o.stamp);
            if o.floor != floor || !(0.0..=FLEET_FRESH_S).contains(&age) {
                continue;
            }
            let (vx, vy) = o.vel;
            for dt in [age, age + FLEET_AHEAD_S] {
                let c = Point::new(o.at.x + vx * dt, o.at.y + vy * dt);
                if c.dist(here) > OUTLINE_RANGE_M + 1.0 {
                    continue;
                }
                let r = self.cfg.base.radius_m + FLEET_MARGIN_M;
                for k in 0..16 {
                    let a = std::f64::consts::TAU * k as f64 / 16.0;
                    let l = to_local(est.pose, Point::new(c.x + r * a.cos(), c.y + r * a.sin()));
                    local.push(LocalPoint {
                        x: l.x,
                        y: l.y,
                        mapped: false,
                    });
                }
            }
        }
        // What the robot knows is as of the odometry; the base has gone on at the last
        // command since (the bus and a loaded machine delay it by tens or hundreds of
        // milliseconds of simulated time at a high real-time factor), and goes on at it until
        // the new command takes hold: steer and check from where it will be then, turned as
        // it will be. Sensing older than `MAX_LAG_S` is not driven on at all.
        let lag = now.secs_since(scan.stamp).clamp(0.0, 1.0);
        let ahead = now.secs_since(odom.stamp).clamp(0.0, 1.0);
        let moved = crate::pose::drift(self.last_cmd, ahead);
        if ahead > 0.0 {
            for p in &mut local {
                let l = to_local(moved, Point::new(p.x, p.y));
                p.x = l.x;
                p.y = l.y;
            }
        }
        let stale = lag > MAX_LAG_S;
        self.temp.retain(|t| t.until > now);

        let (wanted, max_speed) = match &mut self.mode {
            Mode::Idle => (Twist::default(), self.cfg.base.max_speed_m_s),
            Mode::Teleop { twist, until } => {
                if now >= *until {
                    self.mode = Mode::Idle;
                    (Twist::default(), self.cfg.base.max_speed_m_s)
                } else {
                    (*twist, self.cfg.base.max_speed_m_s)
                }
            }
            Mode::Goal(_) => match self.steer(now, floor, est, moved, out) {
                Some(w) => w,
                None => (Twist::default(), self.cfg.base.max_speed_m_s),
            },
        };
        let wanted = if stale { Twist::default() } else { wanted };
        self.safety.delay_s = lag;
        let safe: SafeCommand = self
            .safety
            .choose(&local, self.last_cmd, wanted, dt, max_speed);
        self.info.nearest_gap_m = safe.nearest_gap_m;
        self.info.limited = safe.limited;
        self.info.emergency = safe.emergency;
        let idle = matches!(self.mode, Mode::Idle);
        let moving = safe.twist != Twist::default() || self.last_cmd != Twist::default();
        if !idle || moving {
            out.publish_lossy(
                self.keys.cmd_vel.clone(),
                &CmdVel {
                    stamp: now,
                    twist: safe.twist,
                },
            );
        }
        self.last_cmd = safe.twist;
        let path = match &self.mode {
            Mode::Goal(run) => run
                .follower
                .remaining()
                .iter()
                .map(|p| [p.x, p.y])
                .collect(),
            _ => Vec::new(),
        };
        out.publish_lossy(
            self.keys.localization.clone(),
            &Localization {
                // The estimate is of the robot where the odometry last placed it.
                stamp: odom.stamp,
                floor,
                pose: est.pose,
                std_xy_m: est.std_xy_m,
                std_theta_rad: est.std_theta_rad,
                path,
            },
        );
    }

    /// The wanted velocity toward the goal (robot frame) and the leg's speed cap; handles
    /// arrival, stalls, replanning and giving up (the run ends: `None`).
    fn steer(
        &mut self,
        now: SimTime,
        floor: i32,
        est: Estimate,
        moved: Pose,
        out: &mut Outputs,
    ) -> Option<(Twist, f64)> {
        // Where the robot is by now: `moved` is how far the base went since the odometry the
        // estimate is as of (see `on_scan`).
        let pose = compose(est.pose, moved);
        let Mode::Goal(run) = &mut self.mode else {
            return None;
        };
        let here = point(pose);
        if floor != run.floor {
            let id = run.goal_id;
            let detail = format!("the robot left floor {} for floor {floor}", run.floor);
            self.end_blocked(out, id, now, floor, here, detail, false);
            return None;
        }
        let t = run.follower.track(here, self.cfg.lookahead_m);
        let to_goal = here.dist(point(run.goal));
        let heading_err = wrap(run.goal.theta - pose.theta);
        let speed_now = self.last_cmd.vx.hypot(self.last_cmd.vy);
        if to_goal < self.cfg.arrive_tolerance_m
            && (!run.face_goal || heading_err.abs() < self.cfg.arrive_tolerance_rad)
            && speed_now < 0.1
        {
            let id = run.goal_id;
            self.mode = Mode::Idle;
            out.log(tracing::Level::INFO, format!("goal {id}: arrived"));
            self.status(out, id, now, NavState::Arrived);
            return None;
        }
        // Progress and stalls.
        run.left_m = t.distance_left_m;
        if t.distance_left_m < run.best_left_m - PROGRESS_M {
            run.best_left_m = t.distance_left_m;
            run.progress_at = now;
            run.moved_at = now;
            run.no_way_since = None;
            run.no_way = None;
        }
        let cruise = self.site.nav.config().speed_m_s.min(run.max_speed);
        if run
            .last_report
            .is_none_or(|r| now.secs_since(r) >= self.cfg.progress_period_s)
        {
            run.last_report = Some(now);
            let (id, left) = (run.goal_id, t.distance_left_m);
            self.status(
                out,
                id,
                now,
                NavState::Progress {
                    distance_left_m: left,
                    eta_s: eta_s(left, cruise),
                },
            );
        }
        let Mode::Goal(run) = &mut self.mode else {
            return None;
        };
        if let Some(look) = &run.look {
            let odom = self.odom.as_ref()?.pose;
            let l = to_local(odom, look.at);
            let (d, bearing) = (l.x.hypot(l.y), l.y.atan2(l.x));
            let seen = d > self.blind_m + 0.05
                && bearing.abs() < self.cfg.safety.seen_half_angle_rad * 0.8;
            if seen || now >= look.until {
                // Seen again (or as far as it would go): back to the path. What is really
                // there is measured now and the stall handling deals with it.
                out.log(
                    tracing::Level::INFO,
                    format!(
                        "goal {}: looked again from {d:.2} m ({})",
                        run.goal_id,
                        if seen {
                            "in view"
                        } else {
                            "could not back off further"
                        }
                    ),
                );
                // Whatever is still seen around the spot is real: it is not looked at again.
                let at = look.at;
                let still: Vec<Point> = self
                    .memory
                    .points()
                    .iter()
                    .filter(|p| !p.mapped && p.at.dist(at) < CONFIRM_AROUND_M)
                    .map(|p| p.at)
                    .collect();
                // Temporary obstacles marked around the spot where nothing is seen any more
                // went (a person who made way): forgotten, so the way is planned again.
                if seen {
                    let map_from_odom = compose(est.pose, inverse(odom));
                    let spot = to_parent(map_from_odom, at);
                    let backed: Vec<Point> =
                        still.iter().map(|p| to_parent(map_from_odom, *p)).collect();
                    let floor = run.floor;
                    self.temp.retain(|t| {
                        t.blocker.floor != floor
                            || t.blocker.shape.distance(spot) > CONFIRM_AROUND_M
                            || backed
                                .iter()
                                .any(|b| t.blocker.shape.distance(*b) < BLOCKER_SPACING_M)
                    });
                }
                if seen {
                    run.seen_still.extend(still.iter().copied());
                }
                run.confirmed.extend(still);
                run.look = None;
                run.progress_at = now;
            } else {
                let away = if d > 1e-6 {
                    let (ux, uy) = self
                        .back_off_way(floor, est.pose, odom, (-l.x / d, -l.y / d))
                        .unwrap_or((-l.x / d, -l.y / d));
                    (ux * LOOK_SPEED_M_S, uy * LOOK_SPEED_M_S)
                } else {
                    (0.0, 0.0)
                };
                // Only back off once facing the points, so that the camera sees them go.
                let (vx, vy) = if bearing.abs() < self.cfg.safety.seen_half_angle_rad * 0.8 {
                    away
                } else {
                    (0.0, 0.0)
                };
                return Some((
                    Twist {
                        vx,
                        vy,
                        omega: 2.0 * bearing,
                    },
                    LOOK_SPEED_M_S,
                ));
            }
        }
        if to_goal > self.cfg.arrive_tolerance_m
            && now.secs_since(run.moved_at) > self.cfg.blocked.stuck_s
        {
            let id = run.goal_id;
            let detail = format!(
                "no progress for {:.0} s although a way was planned",
                now.secs_since(run.moved_at)
            );
            let too_near = self.too_near_unseen(here);
            self.end_blocked(out, id, now, floor, here, detail, too_near);
            return None;
        }
        if to_goal > self.cfg.arrive_tolerance_m
            && now.secs_since(run.progress_at) > self.cfg.blocked.stall_s
        {
            return self.on_stall(now, floor, est, out);
        }
        // Steer to the carrot, slowing to stop at the goal.
        let Mode::Goal(run) = &mut self.mode else {
            return None;
        };
        let (dx, dy) = (t.carrot.x - here.x, t.carrot.y - here.y);
        let d = dx.hypot(dy);
        let stop_speed = (2.0 * 0.5 * self.cfg.base.brake_decel_m_s2 * to_goal).sqrt();
        let speed = run.max_speed.min(stop_speed).min(d * 2.0);
        let (mx, my) = if d > 1e-6 {
            (dx / d * speed, dy / d * speed)
        } else {
            (0.0, 0.0)
        };
        // Face the way it drives (the camera looks ahead); near the goal, the goal's heading.
        let heading = if to_goal > 0.6 || !run.face_goal {
            if d > 0.05 {
                dy.atan2(dx)
            } else {
                pose.theta
            }
        } else {
            run.goal.theta
        };
        let omega = 2.0 * wrap(heading - pose.theta);
        let (s, c) = pose.theta.sin_cos();
        let wanted = Twist {
            vx: c * mx + s * my,
            vy: -s * mx + c * my,
            omega,
        };
        Some((wanted, run.max_speed))
    }

    /// The way to back off in to look again (a unit vector, robot frame): `away` (straight away
    /// from what is looked at) unless something known — the map's outline or what was seen —
    /// is within `LOOK_ROOM_M` that way; then the free way nearest to it, turned by up to 90°
    /// (a robot with a shelf behind it backs off sideways). `None` when none is free.
    fn back_off_way(
        &self,
        floor: i32,
        est: Pose,
        odom: Pose,
        away: (f64, f64),
    ) -> Option<(f64, f64)> {
        let mut known: Vec<Point> = self
            .memory
            .points()
            .iter()
            .map(|p| to_local(odom, p.at))
            .collect();
        if let Some(o) = self.site.outline(floor) {
            o.near(point(est), LOOK_ROOM_M + 1.0, |m| {
                known.push(to_local(est, m))
            });
        }
        let reach = self.cfg.base.radius_m + self.cfg.safety.stop_gap_m;
        free_way(&known, away, reach, LOOK_ROOM_M)
    }

    /// No progress for a while: mark what blocks the path ahead, replan, or give up.
    fn on_stall(
        &mut self,
        now: SimTime,
        floor: i32,
        est: Estimate,
        out: &mut Outputs,
    ) -> Option<(Twist, f64)> {
        let here = point(est.pose);
        let odom = self.odom.clone()?;
        let map_from_odom = compose(est.pose, inverse(odom.pose));
        let Mode::Goal(run) = &mut self.mode else {
            return None;
        };
        let ahead = run.follower.remaining();
        let k = &self.cfg.blocked;
        // Unmapped points near the path ahead.
        let mut pts: Vec<Point> = Vec::new();
        for p in self.memory.points().iter().filter(|p| !p.mapped) {
            let m = to_parent(map_from_odom, p.at);
            let mut along = 0.0;
            let mut near = false;
            for w in ahead.windows(2) {
                if along > k.path_ahead_m {
                    break;
                }
                if umr_map::geometry::segment_distance(m, w[0], w[1]) < k.path_corridor_m {
                    near = true;
                    break;
                }
                along += w[0].dist(w[1]);
            }
            if near {
                pts.push(m);
            }
        }
        // What blocks the way but is too near to be measured may be gone already (a person
        // who stood there and walked on): before giving up, look again. Only what lies ahead,
        // along the way the path leaves, and not what a look found still there.
        let next = next_on_path(run, here);
        let near: Vec<Point> = unmeasured(
            &self.memory,
            self.blind_m,
            odom.pose,
            map_from_odom,
            here,
            next,
        )
        .map(|p| p.at)
        .collect();
        let too_near = near.iter().any(|p| apart(&run.seen_still, *p));
        let blind: Vec<Point> = near
            .into_iter()
            .filter(|p| apart(&run.confirmed, *p))
            .collect();
        // A chain of small overlapping discs along what was seen: it follows the obstacle's
        // outline without closing gaps that are really there.
        let clusters = cluster(&pts, BLOCKER_SPACING_M);
        // Something unmapped stands on the path ahead: people, perhaps, who make way when
        // asked. A new blockage is asked about and given `excuse_wait_s` before the robot
        // marks it and replans round it; while it stays, the robot asks again every
        // `excuse_every_s`.
        if !clusters.is_empty() {
            let since = run.excused_at.map(|t| now.secs_since(t));
            if since.is_none_or(|s| s >= k.excuse_every_s) {
                let mut path = vec![[here.x, here.y]];
                let mut along = 0.0;
                for w in ahead.windows(2) {
                    if along > k.path_ahead_m + EXCUSE_PATH_EXTRA_M
                        || path.len() >= umr_msgs::MAX_EXCUSE_POINTS
                    {
                        break;
                    }
                    along += w[0].dist(w[1]);
                    path.push([w[1].x, w[1].y]);
                }
                out.publish(
                    self.keys.excuse.clone(),
                    &ExcuseMe {
                        stamp: now,
                        floor,
                        text: EXCUSE_TEXT.to_string(),
                        path,
                    },
                );
                run.excused_at = Some(now);
                if since.is_none_or(|s| s >= EXCUSE_EPISODE_S) {
                    out.log(
                        tracing::Level::INFO,
                        format!(
                            "goal {}: {} unmapped obstacle(s) on the path ahead, asking to be let by",
                            run.goal_id,
                            clusters.len()
                        ),
                    );
                    run.progress_at = now.plus_secs(k.excuse_wait_s - k.stall_s);
                    return Some((Twist::default(), run.max_speed));
                }
            }
        }
        let known = |c: Point, temp: &[TempObstacle]| {
            temp.iter()
                .any(|t| t.blocker.floor == floor && t.blocker.shape.distance(c) < 0.05)
        };
        let mut new_seen = 0;
        for (c, _) in &clusters {
            if known(*c, &self.temp) {
                continue;
            }
            new_seen += 1;
            self.temp.push(TempObstacle {
                blocker: Blocker {
                    floor,
                    shape: Shape::disc(c.x, c.y, BLOCKER_RADIUS_M),
                },
                until: now.plus_secs(k.obstacle_ttl_s),
            });
        }
        if clusters.is_empty() && run.no_way_since.is_some() {
            // What blocked the way is not seen any more (it went, or was taken away):
            // forget the temporary obstacles around here and try the way again.
            let r = k.path_ahead_m;
            self.temp
                .retain(|t| t.blocker.floor != floor || t.blocker.shape.distance(here) > r);
        }
        let goal = run.goal;
        let id = run.goal_id;
        let give_up_s = k.give_up_s;
        let retry_s = k.retry_s;
        let stall_s = k.stall_s;
        // Planning that finds no way searches the whole floor, which is slow: while the
        // same obstacles are seen and nothing new, the answer is the same.
        let planned = match &run.no_way {
            Some(why) if new_seen == 0 && !clusters.is_empty() => Err(why.clone()),
            _ => {
                self.info.replans += 1;
                self.plan_points(floor, here, point(goal), false)
            }
        };
        let Mode::Goal(run) = &mut self.mode else {
            return None;
        };
        match planned {
            Ok(pts) => {
                out.log(
                    tracing::Level::INFO,
                    format!(
                        "goal {id}: path blocked by {} obstacle(s), replanned ({:.1} m)",
                        clusters.len(),
                        crate::follow::PathFollower::new(pts.clone()).length_m()
                    ),
                );
                // What the robot gained on the old path since progress was last counted
                // carries over: a robot creeping past people, replanning at every stall, still
                // counts its way forward (else it ends "no progress" after `stuck_s`).
                let gained = (run.best_left_m - run.left_m).clamp(0.0, PROGRESS_M);
                run.follower = PathFollower::new(pts);
                run.left_m = run.follower.length_m();
                run.best_left_m = run.left_m + gained;
                run.progress_at = now;
                run.no_way_since = None;
                run.no_way = None;
                Some((Twist::default(), run.max_speed))
            }
            Err(why) => {
                run.no_way = Some(why.clone());
                let since = *run.no_way_since.get_or_insert(now);
                // Having just asked to be let by, the robot looks again at once: people who
                // stood right in front of it may have gone without its seeing them go.
                let asked = run
                    .excused_at
                    .is_some_and(|t| now.secs_since(t) < EXCUSE_EPISODE_S);
                let gave_up = now.secs_since(since) >= give_up_s;
                if (gave_up || asked) && !blind.is_empty() && run.looks < LOOKS_PER_GOAL {
                    let at = centre(&blind);
                    run.looks += 1;
                    run.look = Some(LookAgain {
                        at,
                        until: now.plus_secs(LOOK_S),
                    });
                    out.log(
                        tracing::Level::INFO,
                        format!(
                            "goal {id}: {} point(s) too near to measure block the way, backing off to look again",
                            blind.len()
                        ),
                    );
                    return Some((Twist::default(), LOOK_SPEED_M_S));
                }
                if gave_up {
                    let what = clusters
                        .first()
                        .map(|(c, _)| format!(" by an obstacle at ({:.2}, {:.2})", c.x, c.y))
                        .unwrap_or_default();
                    let detail = format!(
                        "path blocked{what}, no way through for {:.0} s: {why}",
                        now.secs_since(since)
                    );
                    self.end_blocked(out, id, now, floor, here, detail, too_near);
                    return None;
                }
                // Wait, and look again in `retry_s`.
                run.progress_at = now.plus_secs(retry_s - stall_s);
                Some((Twist::default(), run.max_speed))
            }
        }
    }
}

/// The first point of the rest of the path more than 0.3 m from `here`, or the goal.
fn next_on_path(run: &Run, here: Point) -> Point {
    run.follower
        .remaining()
        .iter()
        .find(|p| p.dist(here) > 0.3)
        .copied()
        .unwrap_or(point(run.goal))
}

/// The remembered points the map does not explain that are too near the robot (at odometry
/// pose `odom`) to be measured, `blind_m`, on its side toward `next` (map frame; the robot
/// is at `here`): it can neither confirm them nor see them gone.
fn unmeasured(
    memory: &ObstacleMemory,
    blind_m: f64,
    odom: Pose,
    map_from_odom: Pose,
    here: Point,
    next: Point,
) -> impl Iterator<Item = &crate::safety::SeenPoint> {
    let odom_here = Point::new(odom.x, odom.y);
    memory.points().iter().filter(move |p| {
        let m = to_parent(map_from_odom, p.at);
        !p.mapped
            && p.at.dist(odom_here) < blind_m
            && (m.x - here.x) * (next.x - here.x) + (m.y - here.y) * (next.y - here.y) > 0.0
    })
}

/// Whether `p` is farther than `CONFIRM_M` from every point of `points`.
fn apart(points: &[Point], p: Point) -> bool {
    points.iter().all(|c| c.dist(p) >= CONFIRM_M)
}

/// A way cleared by a person: unmapped points within `blind_m` and this much more of the
/// robot are forgotten, and temporary obstacles within `CLEARED_TEMP_M`, metres.
const CLEARED_EXTRA_M: f64 = 0.1;
const CLEARED_TEMP_M: f64 = 1.5;

/// Progress along the path is counted in steps of this much, metres.
const PROGRESS_M: f64 = 0.15;

/// What the robot says to what blocks its way.
pub const EXCUSE_TEXT: &str = "Excuse me, may I pass?";
/// An "excuse me" carries the path this much beyond `blocked.path_ahead_m`, metres.
const EXCUSE_PATH_EXTRA_M: f64 = 2.0;
/// Asked this long after the last time, a blockage is a new one (and waited for), seconds.
const EXCUSE_EPISODE_S: f64 = 30.0;

/// Another robot's localization is used this long, seconds; its rim is also placed where it
/// will be this much later; and kept this far, metres.
const FLEET_FRESH_S: f64 = 2.0;
const FLEET_AHEAD_S: f64 = 0.6;
const FLEET_MARGIN_M: f64 = 0.05;
/// Of the ways `away` turned by 0, ±30°, ±60° and ±90° (unit vectors, robot frame), the first
/// along which a disc of radius `reach` can move `room` metres without touching a point of
/// `known` (robot frame) it is not already touching from behind.
fn free_way(known: &[Point], away: (f64, f64), reach: f64, room: f64) -> Option<(f64, f64)> {
    let free = |(ux, uy): (f64, f64)| {
        known.iter().all(|q| {
            let s = q.x * ux + q.y * uy;
            if s <= 0.0 {
                return true;
            }
            let lat = (q.x * uy - q.y * ux).abs();
            (s - s.min(room)).hypot(lat) >= reach
        })
    };
    let deg = std::f64::consts::PI / 180.0;
    [0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0]
        .into_iter()
        .map(|a: f64| {
            let (s, c) = (a * deg).sin_cos();
            (c * away.0 - s * away.1, s * away.0 + c * away.1)
        })
        .find(|u| free(*u))
}

/// How long a goal on another floor waits for odometry to show the robot there, seconds.
const FLOOR_WAIT_S: f64 = 3.0;

/// A goal waiting for the robot to be on its floor.
struct Pending {
    goal_id: u64,
    target: NavTarget,
    max_speed: Option<f64>,
    floor: i32,
    until: SimTime,
}

/// Why a goal cannot start: the reason it is refused with, and the goal's floor when that is
/// all that is wrong.
struct GoalError {
    reason: String,
    other_floor: Option<i32>,
}

impl From<String> for GoalError {
    fn from(reason: String) -> Self {
        GoalError {
            reason,
            other_floor: None,
        }
    }
}

/// A scan older than this when it is handled is not driven on (the robot brakes), seconds.
const MAX_LAG_S: f64 = 0.5;
/// A scan is placed by the odometry's velocity at most this far from the odometry's instant,
/// seconds (sensors and odometry are sampled tens of milliseconds apart).
const MAX_SENSOR_SKEW_S: f64 = 0.2;
/// The map's outline within this distance of the robot goes to the safety layer, metres.
const OUTLINE_RANGE_M: f64 = 1.5;
/// Obstacle points seen on the path become discs this far apart, of this radius.
/// Temporary obstacles this near the robot may be its own misreading (see `plan_points`).
const NEAR_SELF_M: f64 = 0.8;
const BLOCKER_SPACING_M: f64 = 0.15;
const BLOCKER_RADIUS_M: f64 = 0.12;

/// Greedy clustering: each point joins the first cluster whose centre is within `join_m`.
/// Returns centres and radii.
fn cluster(pts: &[Point], join_m: f64) -> Vec<(Point, f64)> {
    let mut groups: Vec<Vec<Point>> = Vec::new();
    for &p in pts {
        match groups.iter_mut().find(|g| {
            let c = centre(g);
            c.dist(p) < join_m
        }) {
            Some(g) => g.push(p),
            None => groups.push(vec![p]),
        }
    }
    groups
        .iter()
        .map(|g| {
            let c = centre(g);
            let r = g.iter().map(|p| p.dist(c)).fold(0.0, f64::max);
            (c, r)
        })
        .collect()
}

/// Where the robot was when `scan` was taken, in the frame of the odometry sample `odom`:
/// sensors and odometry are sampled apart, and a turning robot has turned between them.
fn taken_at(odom: &Odometry, scan: &Scan) -> Pose {
    crate::pose::drift(
        odom.velocity,
        scan.stamp
            .secs_since(odom.stamp)
            .clamp(-MAX_SENSOR_SKEW_S, MAX_SENSOR_SKEW_S),
    )
}

/// Laser scans localize the robot while one came this recently, seconds.
const LASER_FRESH_S: f64 = 1.0;

fn centre(g: &[Point]) -> Point {
    let n = g.len() as f64;
    Point::new(
        g.iter().map(|p| p.x).sum::<f64>() / n,
        g.iter().map(|p| p.y).sum::<f64>() / n,
    )
}

impl Core for NavCore {
    fn name(&self) -> (&str, &str) {
        ("navigation", &self.robot)
    }

    fn declarations(&self) -> Declarations {
        Declarations {
            subscriptions: [
                self.keys.odom.clone(),
                self.keys.sensor.clone(),
                self.keys.goal.clone(),
                self.keys.teleop.clone(),
                self.keys.fleet.clone(),
            ]
            .into_iter()
            .chain(self.keys.laser.clone())
            .collect(),
            ..Declarations::default()
        }
    }

    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        let Input::Message { key, payload } = input else {
            return;
        };
        let k = &self.keys;
        let result = if key == k.odom {
            decode::<Odometry>(&key, &payload).map(|m| self.on_odom(m))
        } else if key == k.sensor {
            decode::<Scan>(&key, &payload).map(|m| self.on_scan(now, m, out))
        } else if k.laser.as_ref() == Some(&key) {
            decode::<Scan>(&key, &payload).map(|m| self.on_laser(now, m))
        } else if key == k.goal {
            decode::<NavCommand>(&key, &payload).map(|m| self.on_goal(now, m, out))
        } else if key == k.teleop {
            decode::<TeleopDrive>(&key, &payload).map(|m| self.on_teleop(now, m, out))
        } else if key != k.localization {
            match key
                .strip_prefix("umr/robot/")
                .and_then(|r| r.strip_suffix("/localization"))
            {
                Some(other) if !other.contains('/') => {
                    let other = other.to_string();
                    decode::<Localization>(&key, &payload).map(|m| self.on_other(other, m))
                }
                _ => Ok(()),
            }
        } else {
            Ok(())
        };
        if let Err(e) = result {
            out.log(tracing::Level::WARN, format!("ignored: {e}"));
            // A goal that cannot be read still gets an answer if its id can be found.
            if key == self.keys.goal {
                if let Some(id) = serde_json::from_slice::<serde_json::Value>(&payload)
                    .ok()
                    .and_then(|v| v.get("goal_id").and_then(|g| g.as_u64()))
                {
                    self.status(
                        out,
                        id,
                        now,
                        NavState::Refused {
                            reason: e.to_string(),
                        },
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: (f64, f64), b: (f64, f64)) -> bool {
        (a.0 - b.0).hypot(a.1 - b.1) < 1e-9
    }

    #[test]
    fn backing_off_goes_round_what_is_behind() {
        // Looking at something ahead (+x): backing off is -x.
        let away = (-1.0, 0.0);
        // Nothing known: straight away.
        assert!(close(free_way(&[], away, 0.33, 0.25).unwrap(), away));
        // What is looked at, 0.43 m ahead, does not stop it.
        let ahead = [Point::new(0.43, 0.0), Point::new(0.43, 0.1)];
        assert!(close(free_way(&ahead, away, 0.33, 0.25).unwrap(), away));
        // A shelf 0.4 m behind, across: straight back is shut, and so are ±30° and ±60°
        // (the shelf is wide); sideways is free.
        let shelf: Vec<Point> = (-20..=20)
            .map(|k| Point::new(-0.4, k as f64 * 0.05))
            .collect();
        let w = free_way(&shelf, away, 0.33, 0.25).unwrap();
        assert!(w.0.abs() < 1e-9 && (w.1.abs() - 1.0).abs() < 1e-9, "{w:?}");
        // A short shelf behind and to the right: it turns left, as little as it can.
        let short: Vec<Point> = (-10..=0)
            .map(|k| Point::new(-0.4, k as f64 * 0.05))
            .collect();
        let w = free_way(&short, away, 0.33, 0.25).unwrap();
        assert!(w.1 > 0.0 && w.0 < 0.0, "{w:?}");
        // Walled in behind and on both sides: none.
        let mut boxed = shelf.clone();
        boxed.extend((-20..=20).map(|k| Point::new(k as f64 * 0.05, 0.35)));
        boxed.extend((-20..=20).map(|k| Point::new(k as f64 * 0.05, -0.35)));
        assert_eq!(free_way(&boxed, away, 0.33, 0.25), None);
    }
}
