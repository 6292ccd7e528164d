//! Following the global path: where along the polyline the robot is, the carrot it steers
//! to, and the progress it reports (distance left, estimated time to arrive).

use umr_map::Point;

/// How far past a vertex the carrot may lie while the robot is still before it, metres.
const CORNER_PASS_M: f64 = 0.2;

/// A polyline being followed, with the robot's progress along it.
#[derive(Debug, Clone)]
pub struct PathFollower {
    pts: Vec<Point>,
    /// Length from the start to each vertex.
    cum: Vec<f64>,
    /// The segment the robot was last projected on (never goes back).
    seg: usize,
    /// Arc length of the robot's projection.
    s: f64,
}

/// Where the robot is relative to the path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracking {
    /// The point to steer to.
    pub carrot: Point,
    /// Distance left along the path from the robot's projection, plus its offset from the path.
    pub distance_left_m: f64,
    /// How far the robot is from the path.
    pub off_path_m: f64,
}

impl PathFollower {
    /// A follower of `pts` (at least one point).
    pub fn new(mut pts: Vec<Point>) -> Self {
        pts.dedup_by(|a, b| a.dist(*b) < 1e-6);
        assert!(!pts.is_empty(), "a path has at least one point");
        let mut cum = vec![0.0];
        for w in pts.windows(2) {
            cum.push(cum.last().unwrap() + w[0].dist(w[1]));
        }
        PathFollower {
            pts,
            cum,
            seg: 0,
            s: 0.0,
        }
    }

    pub fn points(&self) -> &[Point] {
        &self.pts
    }

    pub fn length_m(&self) -> f64 {
        *self.cum.last().unwrap()
    }

    pub fn goal(&self) -> Point {
        *self.pts.last().unwrap()
    }

    /// The part of the path still ahead, from the robot's projection.
    pub fn remaining(&self) -> Vec<Point> {
        let mut out = vec![self.point_at(self.s)];
        out.extend(
            self.pts[(self.seg + 1).min(self.pts.len())..]
                .iter()
                .copied(),
        );
        out
    }

    /// The point at arc length `s` (clamped).
    pub fn point_at(&self, s: f64) -> Point {
        let s = s.clamp(0.0, self.length_m());
        let mut k = self.cum.partition_point(|&c| c <= s).saturating_sub(1);
        k = k.min(self.pts.len().saturating_sub(2));
        if self.pts.len() == 1 {
            return self.pts[0];
        }
        let l = self.cum[k + 1] - self.cum[k];
        let t = if l > 0.0 { (s - self.cum[k]) / l } else { 0.0 };
        self.pts[k].lerp(self.pts[k + 1], t.clamp(0.0, 1.0))
    }

    /// Projects `p` onto the path (looking a few segments ahead of the last projection) and
    /// returns the carrot `lookahead_m` further along.
    pub fn track(&mut self, p: Point, lookahead_m: f64) -> Tracking {
        let n = self.pts.len();
        if n == 1 {
            let d = p.dist(self.pts[0]);
            return Tracking {
                carrot: self.pts[0],
                distance_left_m: d,
                off_path_m: d,
            };
        }
        let mut best = (f64::INFINITY, self.seg, self.s);
        for k in self.seg..(self.seg + 4).min(n - 1) {
            let (a, b) = (self.pts[k], self.pts[k + 1]);
            let l = a.dist(b);
            let t = if l > 0.0 {
                (((p.x - a.x) * (b.x - a.x) + (p.y - a.y) * (b.y - a.y)) / (l * l)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = a.lerp(b, t);
            let d = p.dist(q);
            let s = self.cum[k] + t * l;
            // Prefer later segments on near-ties so corners are passed.
            if d < best.0 - 1e-6 || (d < best.0 + 0.05 && s > best.2) {
                best = (d, k, s);
            }
        }
        let (off, seg, s) = best;
        if s >= self.s {
            self.seg = seg;
            self.s = s;
        }
        let left = self.length_m() - self.s;
        // Aim no further than just past the next vertex, so corners are not cut (the planner
        // kept its clearance along the polyline, not along a chord).
        let next_vertex = self.cum[(self.seg + 1).min(n - 1)];
        let aim = (self.s + lookahead_m).min(next_vertex + CORNER_PASS_M);
        Tracking {
            carrot: self.point_at(aim),
            distance_left_m: left + off,
            off_path_m: off,
        }
    }
}

/// Estimated time to cover `distance_m` at cruise speed `speed_m_s`, seconds.
pub fn eta_s(distance_m: f64, speed_m_s: f64) -> f64 {
    if speed_m_s <= 0.0 {
        return f64::INFINITY;
    }
    distance_m / speed_m_s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l_path() -> PathFollower {
        PathFollower::new(vec![
            Point::new(0.0, 0.0),
            Point::new(4.0, 0.0),
            Point::new(4.0, 3.0),
        ])
    }

    #[test]
    fn progress_along_an_l() {
        let mut f = l_path();
        assert_eq!(f.length_m(), 7.0);
        let t = f.track(Point::new(1.0, 0.1), 1.0);
        assert!((t.distance_left_m - 6.1).abs() < 1e-9, "{t:?}");
        assert!((t.carrot.x - 2.0).abs() < 1e-9);
        // The carrot turns the corner, but only just (no cutting it).
        let t = f.track(Point::new(3.5, 0.0), 1.0);
        assert!(
            (t.carrot.x - 4.0).abs() < 1e-9 && (t.carrot.y - 0.2).abs() < 1e-9,
            "{t:?}"
        );
        let t = f.track(Point::new(4.0, 2.0), 1.0);
        assert!((t.distance_left_m - 1.0).abs() < 1e-9);
        assert_eq!(t.carrot, Point::new(4.0, 3.0));
    }

    #[test]
    fn progress_never_goes_back() {
        let mut f = l_path();
        f.track(Point::new(4.0, 1.0), 0.5);
        let t = f.track(Point::new(0.5, 0.0), 0.5);
        // Stuck on the later segment: reports the distance from there plus the offset.
        assert!(t.distance_left_m >= 2.0);
        assert_eq!(f.remaining()[0], Point::new(4.0, 1.0));
        assert!((eta_s(3.0, 0.6) - 5.0).abs() < 1e-12);
    }
}
