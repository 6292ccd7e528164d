//! The fleet as the monitor shows it: each robot's last state, its plan, and its trail (where
//! it has been on its current floor). Fed by robot states and plans as they arrive.

use std::collections::BTreeMap;

use umr_msgs::{RobotPlan, RobotState, Scan};

pub use crate::view::Obstacles;
use crate::view::RobotView;

/// A new trail point is added once the robot is this far from the last one, metres.
pub const TRAIL_SPACING_M: f64 = 0.25;
/// Trail points kept per robot (the oldest go first).
pub const TRAIL_POINTS: usize = 400;

/// Obstacle points kept per robot from its latest depth scan.
pub const OBSTACLE_POINTS: usize = 180;

#[derive(Debug, Default, Clone)]
pub struct Fleet {
    robots: BTreeMap<String, RobotView>,
    obstacles: BTreeMap<String, Obstacles>,
}

/// The scan's hits as map points, seen from `state`'s pose; at most [`OBSTACLE_POINTS`]
/// (every k-th ray).
pub fn scan_points(scan: &Scan, state: &RobotState) -> Vec<[f64; 2]> {
    let every = scan.ranges.len().div_ceil(OBSTACLE_POINTS).max(1);
    let p = state.pose;
    scan.ranges
        .iter()
        .enumerate()
        .step_by(every)
        .filter_map(|(i, r)| {
            let r = f64::from((*r)?);
            let a = p.theta + scan.angle_min + i as f64 * scan.angle_step;
            (r.is_finite() && r >= scan.range_min_m).then(|| [p.x + r * a.cos(), p.y + r * a.sin()])
        })
        .collect()
}

impl Fleet {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes a new state; returns the robot's updated view. A state older than the one held
    /// is ignored (returns `None`), so a reordered sample cannot move a robot backwards.
    pub fn apply_state(&mut self, state: RobotState) -> Option<&RobotView> {
        let view = self
            .robots
            .entry(state.robot.clone())
            .or_insert_with(|| RobotView {
                state: state.clone(),
                plan: None,
                trail: Vec::new(),
            });
        if state.stamp < view.state.stamp {
            return None;
        }
        if state.floor != view.state.floor {
            view.trail.clear();
        }
        let p = [state.pose.x, state.pose.y];
        let far = view.trail.last().is_none_or(|q| {
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            (dx * dx + dy * dy).sqrt() >= TRAIL_SPACING_M
        });
        if far {
            view.trail.push(p);
            if view.trail.len() > TRAIL_POINTS {
                let extra = view.trail.len() - TRAIL_POINTS;
                view.trail.drain(..extra);
            }
        }
        view.state = state;
        Some(view)
    }

    /// Takes a robot's new plan; `None` when the robot has not reported a state yet.
    pub fn apply_plan(&mut self, plan: RobotPlan) -> Option<&RobotView> {
        let view = self.robots.get_mut(&plan.robot)?;
        view.plan = Some(plan);
        Some(view)
    }

    /// The robot's process is gone (its liveliness token vanished): show it offline until it
    /// reports again.
    pub fn mark_offline(&mut self, id: &str) -> Option<&RobotView> {
        let view = self.robots.get_mut(id)?;
        view.state.status = umr_msgs::RobotStatus::Offline;
        view.state.path.clear();
        Some(view)
    }

    /// Takes a robot's depth scan (ignored until the robot has reported a state).
    pub fn apply_scan(&mut self, robot: &str, scan: &Scan) {
        let Some(view) = self.robots.get(robot) else {
            return;
        };
        let points = scan_points(scan, &view.state);
        self.obstacles.insert(
            robot.to_string(),
            Obstacles {
                robot: robot.to_string(),
                floor: view.state.floor,
                stamp: scan.stamp,
                points,
            },
        );
    }

    pub fn obstacles(&self, robot: &str) -> Option<&Obstacles> {
        self.obstacles.get(robot)
    }

    pub fn get(&self, id: &str) -> Option<&RobotView> {
        self.robots.get(id)
    }

    pub fn all(&self) -> Vec<RobotView> {
        self.robots.values().cloned().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use umr_msgs::{Pose, RobotStatus, SimTime};

    fn state(x: f64, floor: i32, t: i64) -> RobotState {
        RobotState {
            robot: "cobot2".into(),
            stamp: SimTime(t),
            floor,
            pose: Pose {
                x,
                y: 0.0,
                theta: 0.0,
            },
            battery: 0.9,
            status: RobotStatus::Idle,
            booking_id: None,
            step: None,
            progress: None,
            path: vec![],
        }
    }

    #[test]
    fn trail_grows_by_spacing_and_resets_on_floor_change() {
        let mut f = Fleet::new();
        f.apply_state(state(0.0, 7, 0));
        f.apply_state(state(0.1, 7, 1));
        f.apply_state(state(0.3, 7, 2));
        assert_eq!(f.get("cobot2").unwrap().trail, vec![[0.0, 0.0], [0.3, 0.0]]);
        f.apply_state(state(0.3, 8, 3));
        assert_eq!(f.get("cobot2").unwrap().trail, vec![[0.3, 0.0]]);
    }

    #[test]
    fn old_states_do_not_move_the_robot_back() {
        let mut f = Fleet::new();
        f.apply_state(state(5.0, 7, 10));
        assert!(f.apply_state(state(1.0, 7, 5)).is_none());
        assert_eq!(f.get("cobot2").unwrap().state.pose.x, 5.0);
    }

    #[test]
    fn trail_is_bounded() {
        let mut f = Fleet::new();
        for i in 0..(TRAIL_POINTS + 50) {
            f.apply_state(state(i as f64, 7, i as i64));
        }
        let trail = &f.get("cobot2").unwrap().trail;
        assert_eq!(trail.len(), TRAIL_POINTS);
        assert_eq!(trail[0][0], 50.0);
    }

    #[test]
    fn a_vanished_robot_is_offline_until_it_reports() {
        let mut f = Fleet::new();
        assert!(f.mark_offline("cobot2").is_none());
        f.apply_state(state(1.0, 7, 0));
        assert_eq!(
            f.mark_offline("cobot2").unwrap().state.status,
            RobotStatus::Offline
        );
        f.apply_state(state(1.0, 7, 1));
        assert_eq!(f.get("cobot2").unwrap().state.status, RobotStatus::Idle);
    }

    #[test]
    fn scan_hits_become_map_points_around_the_robot() {
        let mut f = Fleet::new();
        let scan = Scan {
            stamp: SimTime(5),
            angle_min: -std::f64::consts::FRAC_PI_2,
            angle_step: std::f64::consts::FRAC_PI_2,
            range_min_m: 0.1,
            range_max_m: 5.0,
            ranges: vec![Some(1.0), None, Some(2.0), Some(0.05)],
        };
        f.apply_scan("cobot2", &scan);
        assert!(f.obstacles("cobot2").is_none(), "no state yet");
        let mut st = state(3.0, 7, 0);
        st.pose.theta = std::f64::consts::FRAC_PI_2; // facing north
        f.apply_state(st);
        f.apply_scan("cobot2", &scan);
        let o = f.obstacles("cobot2").unwrap();
        assert_eq!((o.floor, o.stamp), (7, SimTime(5)));
        // right of the robot (east) at 1 m, left (west) at 2 m; the miss and the too-near hit
        // are dropped
        assert_eq!(o.points.len(), 2);
        assert!((o.points[0][0] - 4.0).abs() < 1e-9 && o.points[0][1].abs() < 1e-9);
        assert!((o.points[1][0] - 1.0).abs() < 1e-9 && o.points[1][1].abs() < 1e-9);
        let dense = Scan {
            ranges: vec![Some(1.0); 1000],
            ..scan
        };
        assert!(
            scan_points(&dense, f.get("cobot2").map(|v| &v.state).unwrap()).len()
                <= OBSTACLE_POINTS
        );
    }

    #[test]
    fn plan_needs_a_known_robot() {
        let mut f = Fleet::new();
        let plan = RobotPlan {
            robot: "cobot2".into(),
            stamp: SimTime(0),
            tasks: vec![],
            charges: vec![],
        };
        assert!(f.apply_plan(plan.clone()).is_none());
        f.apply_state(state(0.0, 7, 0));
        assert!(f.apply_plan(plan).is_some());
    }
}
