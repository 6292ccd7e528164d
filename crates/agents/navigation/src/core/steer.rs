//! Steering toward the goal: to a carrot on the path, slowing to stop at the goal, facing
//! the way it drives (the camera looks ahead) and near the goal the goal's heading; arriving;
//! counting progress and reporting it; and looking again — backing off from what is too near
//! to measure, facing it, until the camera sees it again.

use umr_agent::Outputs;
use umr_map::Point;
use umr_msgs::{NavState, Pose, SimTime, Twist};

use super::{Mode, NavCore, BLOCKER_SPACING_M};
use crate::follow::{eta_s, Tracking};
use crate::localize::Estimate;
use crate::pose::{compose, inverse, point, to_local, to_parent, wrap};

/// How long one look may take, and how many a goal may have.
pub(super) const LOOK_S: f64 = 8.0;
pub(super) const LOOKS_PER_GOAL: u32 = 3;
/// What is still seen within `CONFIRM_AROUND_M` of a look's spot after it is real: points
/// within `CONFIRM_M` of it are not looked at again.
const CONFIRM_AROUND_M: f64 = 1.5;
pub(super) const CONFIRM_M: f64 = 0.1;
/// Backing-off speed (the safety layer caps it further in directions the camera misses).
pub(super) const LOOK_SPEED_M_S: f64 = 0.1;
/// Room the robot wants free the way it backs off to look again, metres (from 0.43 m to 0.68,
/// where the camera sees again).
const LOOK_ROOM_M: f64 = 0.25;
/// Progress along the path is counted in steps of this much, metres.
pub(super) const PROGRESS_M: f64 = 0.15;

impl NavCore {
    /// What the robot wants to do (robot frame) and its speed cap: nothing while idle; the
    /// telepresence user's drive until it runs out; toward the goal.
    pub(super) fn wanted(
        &mut self,
        now: SimTime,
        floor: i32,
        est: Estimate,
        moved: Pose,
        out: &mut Outputs,
    ) -> (Twist, f64) {
        match &mut self.mode {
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
        }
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
        if let Some(id) = self.arrived(pose, to_goal) {
            self.mode = Mode::Idle;
            out.log(tracing::Level::INFO, format!("goal {id}: arrived"));
            self.status(out, id, now, NavState::Arrived);
            return None;
        }
        self.count_progress(now, t.distance_left_m, out);
        if matches!(&self.mode, Mode::Goal(run) if run.look.is_some()) {
            let odom = self.odom.as_ref()?.pose;
            if let Some(backing_off) = self.look_again(now, floor, est, odom, out) {
                return Some(backing_off);
            }
        }
        let Mode::Goal(run) = &self.mode else {
            return None;
        };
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
        self.toward_carrot(pose, &t, to_goal)
    }

    /// The goal under way, if the robot at `pose`, `to_goal` from it, has arrived: near
    /// enough, facing it where that matters, and (nearly) standing.
    fn arrived(&self, pose: Pose, to_goal: f64) -> Option<u64> {
        let Mode::Goal(run) = &self.mode else {
            return None;
        };
        let heading_err = wrap(run.goal.theta - pose.theta);
        let speed_now = self.last_cmd.vx.hypot(self.last_cmd.vy);
        (to_goal < self.cfg.arrive_tolerance_m
            && (!run.face_goal || heading_err.abs() < self.cfg.arrive_tolerance_rad)
            && speed_now < 0.1)
            .then_some(run.goal_id)
    }

    /// Progress along the path (`left_m` to go) resets the stall timers; every
    /// `progress_period_s` it is reported.
    fn count_progress(&mut self, now: SimTime, left_m: f64, out: &mut Outputs) {
        let Mode::Goal(run) = &mut self.mode else {
            return;
        };
        run.left_m = left_m;
        if left_m < run.best_left_m - PROGRESS_M {
            run.best_left_m = left_m;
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
            let id = run.goal_id;
            self.status(
                out,
                id,
                now,
                NavState::Progress {
                    distance_left_m: left_m,
                    eta_s: eta_s(left_m, cruise),
                },
            );
        }
    }

    /// Looking again, at odometry pose `odom`: backing off while what is looked at is not in
    /// view (the command), or, seen again or as far as it would go, back to the path (`None`).
    fn look_again(
        &mut self,
        now: SimTime,
        floor: i32,
        est: Estimate,
        odom: Pose,
        out: &mut Outputs,
    ) -> Option<(Twist, f64)> {
        let Mode::Goal(run) = &self.mode else {
            return None;
        };
        let look = run.look.as_ref()?;
        let l = to_local(odom, look.at);
        let (d, bearing) = (l.x.hypot(l.y), l.y.atan2(l.x));
        let in_view = bearing.abs() < self.cfg.safety.seen_half_angle_rad * 0.8;
        let seen = d > self.blind_m + 0.05 && in_view;
        if seen || now >= look.until {
            self.end_look(now, est, odom, seen, d, out);
            return None;
        }
        let away = if d > 1e-6 {
            let (ux, uy) = self
                .back_off_way(floor, est.pose, odom, (-l.x / d, -l.y / d))
                .unwrap_or((-l.x / d, -l.y / d));
            (ux * LOOK_SPEED_M_S, uy * LOOK_SPEED_M_S)
        } else {
            (0.0, 0.0)
        };
        // Only back off once facing the points, so that the camera sees them go.
        let (vx, vy) = if in_view { away } else { (0.0, 0.0) };
        Some((
            Twist {
                vx,
                vy,
                omega: 2.0 * bearing,
            },
            LOOK_SPEED_M_S,
        ))
    }

    /// A look ends, what it looked at `seen` again from `d` metres or not: back to the path.
    /// What is really there is measured now and the stall handling deals with it.
    fn end_look(
        &mut self,
        now: SimTime,
        est: Estimate,
        odom: Pose,
        seen: bool,
        d: f64,
        out: &mut Outputs,
    ) {
        let Mode::Goal(run) = &mut self.mode else {
            return;
        };
        let Some(look) = &run.look else {
            return;
        };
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
            let backed: Vec<Point> = still.iter().map(|p| to_parent(map_from_odom, *p)).collect();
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
    }

    /// Toward the carrot of tracking `t` from `pose`, slowing to stop at the goal `to_goal`
    /// away; facing the way it drives (the camera looks ahead), near the goal the goal's
    /// heading.
    fn toward_carrot(&self, pose: Pose, t: &Tracking, to_goal: f64) -> Option<(Twist, f64)> {
        let Mode::Goal(run) = &self.mode else {
            return None;
        };
        let here = point(pose);
        let (dx, dy) = (t.carrot.x - here.x, t.carrot.y - here.y);
        let d = dx.hypot(dy);
        let stop_speed = (2.0 * 0.5 * self.cfg.base.brake_decel_m_s2 * to_goal).sqrt();
        let speed = run.max_speed.min(stop_speed).min(d * 2.0);
        let (mx, my) = if d > 1e-6 {
            (dx / d * speed, dy / d * speed)
        } else {
            (0.0, 0.0)
        };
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
}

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
