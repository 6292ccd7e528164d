//! Making way for a robot that asks to be let by ([`umr_msgs::ExcuseMe`]): who stands on or
//! beside the first metres of its path, near it, steps off it where the floor lets them — to
//! the nearest spot clear of the way, of walls and of robots, walked to in a straight line
//! (across the corridor, into a doorway) — waits there while a robot is near the spot they
//! left, and comes back to go on with what they were doing.

use umr_map::geometry::segment_distance;
use umr_map::Point;

use super::way_round::DETOUR_WALL_M;
use super::{Surroundings, Walker};

/// Asked to let a robot by, people this near its next metres of path step off them...
const MAKE_WAY_AHEAD_M: f64 = 5.0;
/// ... to a spot this far from it, rim to rim (and from the robot)...
const MAKE_WAY_CLEAR_M: f64 = 0.35;
/// ... at most this far from where they stand (searched on a grid this fine), metres...
const MAKE_WAY_REACH_M: f64 = 2.5;
const MAKE_WAY_GRID_M: f64 = 0.1;
/// ... and wait there at least this long, and while a robot is within `MAKE_WAY_NEAR_M` of
/// the spot left, up to `MAKE_WAY_MAX_S` (the robot may first have to back off and look again
/// to see that they went: what stood right in front of it was too near to measure), seconds.
/// Not longer: a robot that stays near without coming by (it went another way, or waits for
/// something else) would hold them, and they could be in its way where they stand aside.
const MAKE_WAY_WAIT_S: f64 = 6.0;
const MAKE_WAY_MAX_S: f64 = 20.0;
const MAKE_WAY_NEAR_M: f64 = 3.0;

/// The asking robot and the first metres of its path (map frame).
pub(crate) struct RobotWay {
    me: Point,
    way: Vec<Point>,
    /// People nearer than this to the way (centre to centre) are in it.
    clear_m: f64,
    touch_m: f64,
}

impl RobotWay {
    /// The way of a robot at `me` along `path`, for people whose rim and a robot's are
    /// `touch_m` from centre to centre.
    pub fn new(me: Point, path: &[[f64; 2]], touch_m: f64) -> RobotWay {
        let mut way: Vec<Point> = vec![me];
        let mut along = 0.0;
        for q in path.iter().map(|q| Point::new(q[0], q[1])) {
            if along > MAKE_WAY_AHEAD_M {
                break;
            }
            along += way[way.len() - 1].dist(q);
            way.push(q);
        }
        RobotWay {
            me,
            way,
            clear_m: touch_m + MAKE_WAY_CLEAR_M,
            touch_m,
        }
    }

    /// How far `c` is from the robot and its way.
    fn off_way(&self, c: Point) -> f64 {
        self.way
            .windows(2)
            .map(|w| segment_distance(c, w[0], w[1]))
            .fold(c.dist(self.me), f64::min)
    }

    /// Whether the person walking `w` is asked: standing (pausing, at the end of their walk,
    /// or held up), not squeezing past, near the robot and in its way. People on the move get
    /// round robots by themselves.
    pub fn asks(&self, w: &Walker, now_s: f64) -> bool {
        let standing = now_s < w.pause_until_s || w.queue.is_empty() || w.waited_s > 0.0;
        let at = Point::new(w.x, w.y);
        standing
            && now_s >= w.squeeze_until_s
            && at.dist(self.me) < MAKE_WAY_AHEAD_M + self.touch_m
            && self.off_way(at) < self.clear_m
    }

    /// The nearest spot on the grid around `p` within reach that is clear of the way, of
    /// walls and furniture, of the robots (walking there too) and of the spots already
    /// `taken` by others making way.
    pub fn aside(&self, p: Point, around: &Surroundings, taken: &[Point]) -> Option<Point> {
        let (nav, level, rp) = (around.nav, around.level, around.radius_m);
        let free = |c: Point| {
            self.off_way(c) >= self.clear_m
                && nav.exact_clearance_m(level, c) >= rp + DETOUR_WALL_M
                && around
                    .robots
                    .iter()
                    .all(|o| segment_distance(*o, p, c) >= self.touch_m + 0.05)
                && taken.iter().all(|t| t.dist(c) >= 2.0 * rp + 0.1)
                && nav
                    .nearest_obstacle_to_segment(level, p, c)
                    .is_none_or(|(d, _)| d >= rp + DETOUR_WALL_M)
        };
        let n = (MAKE_WAY_REACH_M / MAKE_WAY_GRID_M).ceil() as i32;
        let mut best: Option<(f64, Point)> = None;
        for i in -n..=n {
            for j in -n..=n {
                let c = Point::new(
                    p.x + f64::from(i) * MAKE_WAY_GRID_M,
                    p.y + f64::from(j) * MAKE_WAY_GRID_M,
                );
                let d = c.dist(p);
                if d <= MAKE_WAY_REACH_M && best.is_none_or(|(b, _)| d < b) && free(c) {
                    best = Some((d, c));
                }
            }
        }
        best.map(|(_, c)| c)
    }
}

/// The person walking `w` steps to `aside` now and waits there (see the constants above).
pub(crate) fn step_aside(w: &mut Walker, now_s: f64, aside: Point) {
    w.make_way(
        now_s,
        (aside.x, aside.y),
        MAKE_WAY_WAIT_S,
        now_s + MAKE_WAY_MAX_S,
        MAKE_WAY_NEAR_M,
    );
}
