//! The lower bound of the time from anywhere to one goal: straight-line time on the goal's
//! floor, and through the elevator lobbies (a Bellman–Ford over them) from every other floor.

use crate::geometry::Point;

/// The lower bound of the time from anywhere to one goal (see the module docs).
pub(crate) struct Heuristic {
    goal_floor: usize,
    goal: Point,
    inv_speed: f64,
    /// Per floor: (lobby point, lower bound of its time to the goal).
    via: Vec<Vec<(Point, f64)>>,
    /// `false`: the reference search's bound (straight line on the goal's floor, 0 elsewhere).
    across_floors: bool,
}

/// An elevator lobby node for the heuristic: where, which floor, and its rides (other lobby's
/// index in the same list, seconds).
#[derive(Debug, Clone)]
pub(crate) struct LobbyLink {
    pub(crate) floor: usize,
    pub(crate) at: Point,
    pub(crate) rides: Vec<(usize, f64)>,
}

impl Heuristic {
    pub(crate) fn new(
        goal_floor: usize,
        goal: Point,
        speed: f64,
        floors: usize,
        lobbies: &[LobbyLink],
        across_floors: bool,
    ) -> Self {
        let inv_speed = 1.0 / speed;
        // Bellman–Ford on the handful of lobbies.
        let mut lb: Vec<f64> = lobbies
            .iter()
            .map(|l| {
                if l.floor == goal_floor {
                    l.at.dist(goal) * inv_speed
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        for _ in 0..=lobbies.len() {
            let mut changed = false;
            for a in 0..lobbies.len() {
                let mut best = lb[a];
                for (b, l) in lobbies.iter().enumerate() {
                    if b != a && l.floor == lobbies[a].floor {
                        best = best.min(lobbies[a].at.dist(l.at) * inv_speed + lb[b]);
                    }
                }
                for &(b, t) in &lobbies[a].rides {
                    best = best.min(t + lb[b]);
                }
                if best < lb[a] {
                    lb[a] = best;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let mut via = vec![Vec::new(); floors];
        for (l, b) in lobbies.iter().zip(lb) {
            if b.is_finite() {
                via[l.floor].push((l.at, b));
            }
        }
        Heuristic {
            goal_floor,
            goal,
            inv_speed,
            via,
            across_floors,
        }
    }

    /// Lower bound of the time from `p` on floor `floor` to the goal; infinite if the goal
    /// cannot be reached from that floor at all.
    pub(crate) fn at(&self, floor: usize, p: Point) -> f64 {
        let direct = if floor == self.goal_floor {
            p.dist(self.goal) * self.inv_speed
        } else {
            f64::INFINITY
        };
        if !self.across_floors {
            return if direct.is_finite() { direct } else { 0.0 };
        }
        self.via[floor]
            .iter()
            .map(|(l, b)| p.dist(*l) * self.inv_speed + b)
            .fold(direct, f64::min)
    }
}
