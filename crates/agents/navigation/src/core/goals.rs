//! Goals: a new goal replaces the one under way (or waiting), a cancel ends it, a
//! telepresence drive takes over; a goal is checked (a location or a pose on a floor of the
//! building; a pose inside an elevator car means its lobby), planned round the temporary
//! obstacles and started, or refused with why; a goal on another floor waits a while for
//! odometry to show the robot there.

use umr_agent::Outputs;
use umr_map::{Blocker, Leg, Path, Place, Point};
use umr_msgs::{NavCommand, NavState, NavTarget, Pose, SimTime, TeleopDrive};

use super::{Mode, NavCore, Pending, Run};
use crate::follow::{eta_s, PathFollower};
use crate::pose::point;

/// A way cleared by a person: unmapped points within `blind_m` and this much more of the
/// robot are forgotten, and temporary obstacles within `CLEARED_TEMP_M`, metres.
const CLEARED_EXTRA_M: f64 = 0.1;
const CLEARED_TEMP_M: f64 = 1.5;
/// Temporary obstacles this near the robot may be its own misreading (see `plan_points`).
const NEAR_SELF_M: f64 = 0.8;
/// How long a goal on another floor (a [`Pending`] one) waits for odometry to show the robot there, seconds.
const FLOOR_WAIT_S: f64 = 3.0;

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

impl NavCore {
    pub(super) fn on_goal(&mut self, now: SimTime, cmd: NavCommand, out: &mut Outputs) {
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
    pub(super) fn check_pending(&mut self, now: SimTime, out: &mut Outputs) {
        let here = self.odom.as_ref().map(|o| o.floor);
        let due = |p: &Pending| here == Some(p.floor) || now >= p.until;
        if let Some(p) = self.pending.take_if(|p| due(p)) {
            self.begin(now, p.goal_id, p.target, p.max_speed, false, out);
        }
    }

    pub(super) fn cruise(&self, max_speed: f64) -> f64 {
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
        let (goal_floor, goal) = self.goal_pose(target)?;
        let (goal, face_goal) = self.out_of_car(goal_floor, goal, true)?;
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
        Ok(Run::new(
            goal_id,
            (floor, goal, face_goal),
            max_speed,
            PathFollower::new(pts),
            now,
        ))
    }

    /// The floor and pose of a goal: a location's stop pose, or a pose on a floor the
    /// building has.
    fn goal_pose(&self, target: &NavTarget) -> Result<(i32, Pose), String> {
        match target {
            NavTarget::Location { name } => {
                let l = self
                    .site
                    .building
                    .location(name)
                    .ok_or_else(|| format!("unknown location {name:?}"))?;
                Ok((
                    l.floor,
                    Pose {
                        x: l.pose.x,
                        y: l.pose.y,
                        theta: l.pose.theta,
                    },
                ))
            }
            NavTarget::Pose { floor, pose } => {
                if self.site.building.floor(*floor).is_none() {
                    return Err(format!("the building has no floor {floor}"));
                }
                Ok((*floor, *pose))
            }
        }
    }

    /// A pose inside an elevator car: the map's and the sim's cars are closed boxes the
    /// robot is moved in by the ride from the lobby, so "into the car" is the lobby, facing
    /// the car's door. Any other goal stays as it is.
    fn out_of_car(
        &self,
        goal_floor: i32,
        goal: Pose,
        face_goal: bool,
    ) -> Result<(Pose, bool), String> {
        let Some(e) = self.site.elevator_at(goal_floor, point(goal)) else {
            return Ok((goal, face_goal));
        };
        let lobby = self
            .site
            .lobby(e, goal_floor)
            .ok_or_else(|| format!("elevator {:?} has no lobby on floor {goal_floor}", e.name))?;
        let c = e.shaft.center();
        let theta = (c.y - lobby.y).atan2(c.x - lobby.x);
        Ok((
            Pose {
                x: lobby.x,
                y: lobby.y,
                theta,
            },
            true,
        ))
    }

    /// The path from `from` to `to` on `floor` around the live temporary obstacles, with the
    /// straight drive out of an elevator car it starts in. For a new goal (`fresh_goal`), a
    /// failure is retried without the obstacles right around the robot.
    pub(super) fn plan_points(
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
        let path = self.plan_round_blockers(floor, start, to, fresh_goal)?;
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

    /// A path from `start` to `end` on `floor` round the temporary obstacles.
    fn plan_round_blockers(
        &self,
        floor: i32,
        start: Point,
        end: Point,
        fresh_goal: bool,
    ) -> Result<Path, String> {
        let blockers = self.temporary_obstacles();
        let plan = |blockers: &[Blocker]| {
            self.site.nav.plan_avoiding(
                Place { floor, at: start },
                Place { floor, at: end },
                blockers,
            )
        };
        match plan(&blockers) {
            Ok(p) => Ok(p),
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
                    Some(p) => Ok(p),
                    None => plan(&[]).map_err(|_| first.to_string()),
                }
            }
            Err(e) => Err(e.to_string()),
        }
    }

    pub(super) fn on_teleop(&mut self, now: SimTime, d: TeleopDrive, out: &mut Outputs) {
        if let Mode::Goal(run) = &self.mode {
            let id = run.goal_id;
            self.status(out, id, now, NavState::Cancelled);
        }
        self.mode = Mode::Teleop {
            twist: d.twist,
            until: now.plus_secs(d.hold_s),
        };
    }
}

impl Run {
    /// A run of goal `goal_id` at `goal` (floor, pose, whether its heading matters) along
    /// `follower`, started `now`.
    fn new(
        goal_id: u64,
        (floor, goal, face_goal): (i32, Pose, bool),
        max_speed: f64,
        follower: PathFollower,
        now: SimTime,
    ) -> Run {
        Run {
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
        }
    }
}
