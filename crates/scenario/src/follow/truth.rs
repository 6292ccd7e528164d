//! The robots' true trajectories with times (from the sim's ground truth), and where a robot
//! truly was at a given time.

use std::collections::BTreeMap;

use umr_msgs::SimTime;

/// A point of a robot's true trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthPoint {
    pub t: SimTime,
    pub floor: i32,
    pub x: f64,
    pub y: f64,
}

/// The robots' true trajectories with times (from the sim's ground truth).
#[derive(Debug, Clone, Default)]
pub struct Truth {
    pub robots: BTreeMap<String, Vec<TruthPoint>>,
}

/// Ground truth is kept at most this often, seconds.
const TRUTH_EVERY_S: f64 = 0.1;
/// A seen position is compared with the truth only when the truth has a point this close in
/// time, seconds.
const TRUTH_NEAR_S: f64 = 1.0;

impl Truth {
    pub fn add(&mut self, robot: &str, p: TruthPoint) {
        let v = self.robots.entry(robot.to_string()).or_default();
        if v.last()
            .is_none_or(|l| p.t.secs_since(l.t) >= TRUTH_EVERY_S || l.floor != p.floor)
        {
            v.push(p);
        }
    }

    /// Where the robot truly was at `t`: interpolated between the points around it on the same
    /// floor; `None` when the truth has no point within a second of `t`.
    pub fn at(&self, robot: &str, t: SimTime) -> Option<(i32, f64, f64)> {
        let v = self.robots.get(robot)?;
        let i = v.partition_point(|p| p.t <= t);
        let before = i.checked_sub(1).map(|j| v[j]);
        let after = v.get(i).copied();
        match (before, after) {
            (Some(a), Some(b)) if a.floor == b.floor && b.t > a.t => {
                if t.secs_since(a.t) > TRUTH_NEAR_S && b.t.secs_since(t) > TRUTH_NEAR_S {
                    return None;
                }
                let f = t.secs_since(a.t) / b.t.secs_since(a.t);
                Some((a.floor, a.x + f * (b.x - a.x), a.y + f * (b.y - a.y)))
            }
            (a, b) => [a, b]
                .into_iter()
                .flatten()
                .filter(|p| t.secs_since(p.t).abs() <= TRUTH_NEAR_S)
                .min_by(|p, q| t.secs_since(p.t).abs().total_cmp(&t.secs_since(q.t).abs()))
                .map(|p| (p.floor, p.x, p.y)),
        }
    }
}
