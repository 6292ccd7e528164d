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
//!
//! Modules, one per idea: `goals` (a goal started, replaced, cancelled or waiting for its
//! floor; planning), `sensing` (odometry, scans and the fleet's positions in, localization
//! out; the control step), `steer` (toward the goal, arriving, looking again), `blocked`
//! (no progress: asking to be let by, marking what blocks the way, replanning, giving up).

use std::sync::Arc;

use umr_agent::{Core, Declarations, Input, Outputs};
use umr_map::{Blocker, Point};
use umr_msgs::{
    decode, keys, Localization, NavCommand, NavState, NavStatus, NavTarget, Odometry, Pose, Scan,
    SimTime, TeleopDrive, Twist,
};

use crate::config::{NavConfig, SensorChoice};
use crate::follow::PathFollower;
use crate::localize::{Estimate, ParticleFilter};
use crate::pose::{between, compose};
use crate::safety::{ObstacleMemory, SafetyLayer};
use crate::site::Site;

mod blocked;
mod goals;
mod sensing;
mod steer;

pub use blocked::EXCUSE_TEXT;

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

/// A goal waiting for the robot to be on its floor.
struct Pending {
    goal_id: u64,
    target: NavTarget,
    max_speed: Option<f64>,
    floor: i32,
    until: SimTime,
}

/// A temporary obstacle of the planner.
struct TempObstacle {
    blocker: Blocker,
    until: SimTime,
}

/// Obstacle points seen on the path become discs this far apart, metres.
const BLOCKER_SPACING_M: f64 = 0.15;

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
