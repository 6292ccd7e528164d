//! A way round a robot for a person it holds up: pass beside a robot that stands still where
//! there is room (an office corridor has it beside a robot in the middle); else step aside,
//! else back, wait there to let the robot by and come back to where the way was left; with
//! none of those (a narrow dead end), none.

use umr_map::Point;
use umr_msgs::WalkPoint;

use super::{Surroundings, Walker};

/// A person on a way round a robot passes it this far from its rim...
pub(crate) const DETOUR_PASS_M: f64 = 0.25;
/// ... and is held up again only by a robot it would pass closer than this.
pub(crate) const DETOUR_LATERAL_M: f64 = 0.15;
/// How far from walls and furniture a way round keeps a person's rim.
pub(crate) const DETOUR_WALL_M: f64 = 0.04;
/// How long a person who stepped aside or back stands there at least, letting the robot by...
const DETOUR_WAIT_S: f64 = 3.0;
/// ... and at most, while a robot stays near where they stepped away from.
pub(crate) const DETOUR_YIELD_MAX_S: f64 = 10.0;

/// A way round: how many of the person's own next points to drop (the robot stands on
/// them), the points to walk first (instead of what is left of an earlier way round), and,
/// having stepped away to let the robot by, the spot left (see [`Walker::yield_spot`]).
#[derive(Debug, Default)]
pub(crate) struct WayRound {
    pub drop: usize,
    pub points: Vec<WalkPoint>,
    pub left_from: Option<(f64, f64)>,
}

/// What is free around the person for a way round the robot at `robot`.
struct Room<'a> {
    around: &'a Surroundings<'a>,
    robot: Point,
    /// The other robots on the floor, which a way round keeps clear of.
    others: Vec<Point>,
}

impl Room<'_> {
    fn spot_free(&self, a: Point) -> bool {
        let s = self.around;
        s.nav.exact_clearance_m(s.level, a) >= s.radius_m + DETOUR_WALL_M
            && self
                .others
                .iter()
                .all(|o| o.dist(a) >= s.touch_m + DETOUR_PASS_M)
    }

    fn walk_free(&self, a: Point, b: Point) -> bool {
        let s = self.around;
        self.spot_free(b)
            && s.nav
                .nearest_obstacle_to_segment(s.level, a, b)
                .is_none_or(|(d, _)| d >= s.radius_m + DETOUR_WALL_M)
    }

    /// Whether walking from `a` to `b` passes the robot without brushing it.
    fn passes(&self, a: Point, b: Point) -> bool {
        umr_map::geometry::segment_distance(self.robot, a, b)
            >= self.around.touch_m + DETOUR_LATERAL_M + 0.02
    }
}

fn at(q: Point, pause_s: f64) -> WalkPoint {
    WalkPoint {
        x: q.x,
        y: q.y,
        pause_s,
    }
}

/// A way round the robot at `robot` for the person walking `w` along the unit `h`; passes
/// beside it only when it stands `still` (not past a robot on the move, which could steer
/// into them).
pub(crate) fn way_round(
    w: &Walker,
    h: (f64, f64),
    robot: (f64, f64),
    still: bool,
    around: &Surroundings,
) -> WayRound {
    let r = Point::new(robot.0, robot.1);
    let room = Room {
        around,
        robot: r,
        others: around
            .robots
            .iter()
            .copied()
            .filter(|o| o.dist(r) > 1e-6)
            .collect(),
    };
    let p = Point::new(w.x, w.y);
    let Some((drop, target)) = own_way_on(w, r, around.touch_m) else {
        return WayRound::default();
    };
    let n = (-h.1, h.0);
    let (rx, ry) = (r.x - p.x, r.y - p.y);
    let along = rx * h.0 + ry * h.1;
    let lat = rx * n.0 + ry * n.1;
    // The side away from the robot first.
    let sides = if lat >= 0.0 { [-1.0, 1.0] } else { [1.0, -1.0] };
    if still {
        if let Some(points) = beside(&room, p, h, (along, lat), sides, target) {
            return WayRound {
                drop,
                points,
                left_from: None,
            };
        }
    }
    aside_or_back(&room, p, h, sides)
}

/// Of the person's own points (after an earlier way round, which this one replaces), how
/// many the robot at `r` stands on — given up, but not a route's last (where the person means
/// to end up) — and the first one after them.
fn own_way_on(w: &Walker, r: Point, touch: f64) -> Option<(usize, Point)> {
    let own: Vec<Point> = w
        .queue
        .iter()
        .skip(w.detour)
        .map(|q| Point::new(q.x, q.y))
        .collect();
    let drop = own
        .iter()
        .take(own.len().saturating_sub(1))
        .take_while(|q| q.dist(r) < touch + DETOUR_PASS_M)
        .count();
    own.get(drop).map(|&target| (drop, target))
}

/// Beside the robot: out to a line clear of it, along that line past it, on to the target.
/// `(along, lat)` is where the robot is, along the person's heading `h` and across it.
fn beside(
    room: &Room,
    p: Point,
    h: (f64, f64),
    (along, lat): (f64, f64),
    sides: [f64; 2],
    target: Point,
) -> Option<Vec<WalkPoint>> {
    let touch = room.around.touch_m;
    let n = (-h.1, h.0);
    for s in sides {
        let ns = (n.0 * s, n.1 * s);
        let offset = lat * s + touch + DETOUR_PASS_M;
        let a1 = Point::new(p.x + ns.0 * offset, p.y + ns.1 * offset);
        let a2 = Point::new(a1.x + h.0 * (along + touch), a1.y + h.1 * (along + touch));
        if room.walk_free(p, a1)
            && room.walk_free(a1, a2)
            && room.walk_free(a2, target)
            && room.passes(p, a1)
            && room.passes(a1, a2)
            && room.passes(a2, target)
        {
            return Some(vec![at(a1, 0.0), at(a2, 0.0)]);
        }
    }
    None
}

/// Aside, off the line to the robot, to let it by; else back the way the person came, off
/// that line too where there is room (out of a doorway the robot is coming through), else
/// straight back. The person waits there and comes back to `p`.
fn aside_or_back(room: &Room, p: Point, h: (f64, f64), sides: [f64; 2]) -> WayRound {
    let touch = room.around.touch_m;
    let n = (-h.1, h.0);
    let mut spots = Vec::new();
    for s in sides {
        for d in [1.0, touch + DETOUR_PASS_M] {
            spots.push((n.0 * s * d, n.1 * s * d));
        }
    }
    for s in sides {
        spots.push((n.0 * s * 0.9 - h.0 * 1.2, n.1 * s * 0.9 - h.1 * 1.2));
    }
    spots.extend([(-h.0 * 1.5, -h.1 * 1.5), (-h.0 * 1.0, -h.1 * 1.0)]);
    for (dx, dy) in spots {
        let c = Point::new(p.x + dx, p.y + dy);
        if room.walk_free(p, c) && room.passes(p, c) {
            return WayRound {
                drop: 0,
                points: vec![at(c, DETOUR_WAIT_S), at(p, 0.0)],
                left_from: Some((p.x, p.y)),
            };
        }
    }
    WayRound::default()
}
