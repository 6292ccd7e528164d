//! No progress for a while (`blocked.stall_s`): what the robot sees on the path ahead is
//! asked to let it by (people make way) and, if it stays, becomes temporary obstacles of the
//! planner, and the robot replans round them (the corridors form loops, so there is often
//! another way). With no way through, what is too near to measure is looked at again; with
//! none for `blocked.give_up_s`, the goal ends `Blocked` with where.

use umr_agent::Outputs;
use umr_map::{Blocker, Point, Shape};
use umr_msgs::{ExcuseMe, Pose, SimTime, Twist};

use super::steer::{CONFIRM_M, LOOKS_PER_GOAL, LOOK_S, LOOK_SPEED_M_S, PROGRESS_M};
use super::{LookAgain, Mode, NavCore, Run, TempObstacle, BLOCKER_SPACING_M};
use crate::follow::PathFollower;
use crate::localize::Estimate;
use crate::pose::{compose, inverse, point, to_parent};
use crate::safety::{ObstacleMemory, SeenPoint};

/// What the robot says to what blocks its way.
pub const EXCUSE_TEXT: &str = "Excuse me, may I pass?";
/// An "excuse me" carries the path this much beyond `blocked.path_ahead_m`, metres.
const EXCUSE_PATH_EXTRA_M: f64 = 2.0;
/// Asked this long after the last time, a blockage is a new one (and waited for), seconds.
const EXCUSE_EPISODE_S: f64 = 30.0;
/// Obstacle points seen on the path become discs of this radius (`BLOCKER_SPACING_M` apart).
const BLOCKER_RADIUS_M: f64 = 0.12;

/// What the robot's unmapped points too near to measure (on its side toward the path) say
/// about a blockage: whether some no look has seen still there (`too_near`), and those no
/// look has found still there at all (worth a look).
struct TooNear {
    too_near: bool,
    blind: Vec<Point>,
}

impl NavCore {
    /// No progress for a while: mark what blocks the path ahead, replan, or give up.
    pub(super) fn on_stall(
        &mut self,
        now: SimTime,
        floor: i32,
        est: Estimate,
        out: &mut Outputs,
    ) -> Option<(Twist, f64)> {
        let here = point(est.pose);
        let odom = self.odom.clone()?;
        let map_from_odom = compose(est.pose, inverse(odom.pose));
        let Mode::Goal(run) = &self.mode else {
            return None;
        };
        let ahead = run.follower.remaining();
        let pts = self.unmapped_on_path(&ahead, map_from_odom);
        let near = self.too_near_ahead(run, odom.pose, map_from_odom, here);
        // A chain of small overlapping discs along what was seen: it follows the obstacle's
        // outline without closing gaps that are really there.
        let clusters = cluster(&pts, BLOCKER_SPACING_M);
        if !clusters.is_empty() {
            if let Some(waiting) = self.ask_to_pass(now, floor, here, &ahead, clusters.len(), out) {
                return Some(waiting);
            }
        }
        let new_seen = self.mark_blockers(now, floor, &clusters);
        let Mode::Goal(run) = &self.mode else {
            return None;
        };
        if clusters.is_empty() && run.no_way_since.is_some() {
            // What blocked the way is not seen any more (it went, or was taken away):
            // forget the temporary obstacles around here and try the way again.
            let r = self.cfg.blocked.path_ahead_m;
            self.temp
                .retain(|t| t.blocker.floor != floor || t.blocker.shape.distance(here) > r);
        }
        let Mode::Goal(run) = &self.mode else {
            return None;
        };
        let goal = run.goal;
        // Planning that finds no way searches the whole floor, which is slow: while the
        // same obstacles are seen and nothing new, the answer is the same.
        let planned = match &run.no_way {
            Some(why) if new_seen == 0 && !clusters.is_empty() => Err(why.clone()),
            _ => {
                self.info.replans += 1;
                self.plan_points(floor, here, point(goal), false)
            }
        };
        match planned {
            Ok(pts) => self.take_new_path(now, pts, clusters.len(), out),
            Err(why) => {
                let first = clusters.first().map(|(c, _)| *c);
                self.no_way_through(now, (floor, here), why, first, near, out)
            }
        }
    }

    /// The unmapped points the robot remembers near the path `ahead` (its next
    /// `blocked.path_ahead_m`), map frame.
    fn unmapped_on_path(&self, ahead: &[Point], map_from_odom: Pose) -> Vec<Point> {
        let k = &self.cfg.blocked;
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
        pts
    }

    /// What blocks the way but is too near to be measured may be gone already (a person
    /// who stood there and walked on): before giving up, look again. Only what lies ahead,
    /// along the way the path leaves, and not what a look found still there.
    fn too_near_ahead(&self, run: &Run, odom: Pose, map_from_odom: Pose, here: Point) -> TooNear {
        let next = next_on_path(run, here);
        let near: Vec<Point> =
            unmeasured(&self.memory, self.blind_m, odom, map_from_odom, here, next)
                .map(|p| p.at)
                .collect();
        let too_near = near.iter().any(|p| apart(&run.seen_still, *p));
        let blind: Vec<Point> = near
            .into_iter()
            .filter(|p| apart(&run.confirmed, *p))
            .collect();
        TooNear { too_near, blind }
    }

    /// Something unmapped stands on the path ahead: people, perhaps, who make way when
    /// asked. A new blockage is asked about and given `excuse_wait_s` before the robot marks
    /// it and replans round it (the command to wait); while it stays, the robot asks again
    /// every `excuse_every_s`.
    fn ask_to_pass(
        &mut self,
        now: SimTime,
        floor: i32,
        here: Point,
        ahead: &[Point],
        blockers: usize,
        out: &mut Outputs,
    ) -> Option<(Twist, f64)> {
        let k = &self.cfg.blocked;
        let Mode::Goal(run) = &mut self.mode else {
            return None;
        };
        let since = run.excused_at.map(|t| now.secs_since(t));
        if !since.is_none_or(|s| s >= k.excuse_every_s) {
            return None;
        }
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
        if !since.is_none_or(|s| s >= EXCUSE_EPISODE_S) {
            return None;
        }
        out.log(
            tracing::Level::INFO,
            format!(
                "goal {}: {blockers} unmapped obstacle(s) on the path ahead, asking to be let by",
                run.goal_id,
            ),
        );
        run.progress_at = now.plus_secs(k.excuse_wait_s - k.stall_s);
        Some((Twist::default(), run.max_speed))
    }

    /// Marks the clusters not marked yet as temporary obstacles; how many were new.
    fn mark_blockers(&mut self, now: SimTime, floor: i32, clusters: &[(Point, f64)]) -> usize {
        let known = |c: Point, temp: &[TempObstacle]| {
            temp.iter()
                .any(|t| t.blocker.floor == floor && t.blocker.shape.distance(c) < 0.05)
        };
        let mut new_seen = 0;
        for (c, _) in clusters {
            if known(*c, &self.temp) {
                continue;
            }
            new_seen += 1;
            self.temp.push(TempObstacle {
                blocker: Blocker {
                    floor,
                    shape: Shape::disc(c.x, c.y, BLOCKER_RADIUS_M),
                },
                until: now.plus_secs(self.cfg.blocked.obstacle_ttl_s),
            });
        }
        new_seen
    }

    /// A replan round `blockers` obstacle(s) found a way: the run follows it.
    fn take_new_path(
        &mut self,
        now: SimTime,
        pts: Vec<Point>,
        blockers: usize,
        out: &mut Outputs,
    ) -> Option<(Twist, f64)> {
        let Mode::Goal(run) = &mut self.mode else {
            return None;
        };
        out.log(
            tracing::Level::INFO,
            format!(
                "goal {}: path blocked by {blockers} obstacle(s), replanned ({:.1} m)",
                run.goal_id,
                PathFollower::new(pts.clone()).length_m()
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

    /// No way through (`why`), the robot at `here`: look again at what is too near to
    /// measure, give up after `blocked.give_up_s` (naming the `first` obstacle), or wait and
    /// try again in `blocked.retry_s`.
    fn no_way_through(
        &mut self,
        now: SimTime,
        (floor, here): (i32, Point),
        why: String,
        first: Option<Point>,
        near: TooNear,
        out: &mut Outputs,
    ) -> Option<(Twist, f64)> {
        let k = &self.cfg.blocked;
        let (give_up_s, retry_s, stall_s) = (k.give_up_s, k.retry_s, k.stall_s);
        let Mode::Goal(run) = &mut self.mode else {
            return None;
        };
        let id = run.goal_id;
        run.no_way = Some(why.clone());
        let since = *run.no_way_since.get_or_insert(now);
        // Having just asked to be let by, the robot looks again at once: people who
        // stood right in front of it may have gone without its seeing them go.
        let asked = run
            .excused_at
            .is_some_and(|t| now.secs_since(t) < EXCUSE_EPISODE_S);
        let gave_up = now.secs_since(since) >= give_up_s;
        if (gave_up || asked) && !near.blind.is_empty() && run.looks < LOOKS_PER_GOAL {
            let at = centre(&near.blind);
            run.looks += 1;
            run.look = Some(LookAgain {
                at,
                until: now.plus_secs(LOOK_S),
            });
            out.log(
                tracing::Level::INFO,
                format!(
                    "goal {id}: {} point(s) too near to measure block the way, backing off to look again",
                    near.blind.len()
                ),
            );
            return Some((Twist::default(), LOOK_SPEED_M_S));
        }
        if gave_up {
            let what = first
                .map(|c| format!(" by an obstacle at ({:.2}, {:.2})", c.x, c.y))
                .unwrap_or_default();
            let detail = format!(
                "path blocked{what}, no way through for {:.0} s: {why}",
                now.secs_since(since)
            );
            self.end_blocked(out, id, now, floor, here, detail, near.too_near);
            return None;
        }
        // Wait, and look again in `retry_s`.
        run.progress_at = now.plus_secs(retry_s - stall_s);
        Some((Twist::default(), run.max_speed))
    }

    /// Whether the goal under way, at `here`, has unmapped points too near to measure on its
    /// side toward the path that no look has seen still there (see [`unmeasured`]).
    pub(super) fn too_near_unseen(&self, here: Point) -> bool {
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
) -> impl Iterator<Item = &SeenPoint> {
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

fn centre(g: &[Point]) -> Point {
    let n = g.len() as f64;
    Point::new(
        g.iter().map(|p| p.x).sum::<f64>() / n,
        g.iter().map(|p| p.y).sum::<f64>() / n,
    )
}
