//! The robot and the planner's resolution.

use serde::Serialize;

/// The robot and the planner's resolution. The defaults describe a CoBot-like robot: 0.25 m
/// radius, 1 m tall, driving 0.6 m/s on average.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// Robot's footprint radius, metres.
    pub robot_radius_m: f64,
    /// Extra distance kept from obstacles beyond the radius, metres. It also absorbs the
    /// grid's resolution (see [`FloorGrid`]): keep it ≥ `cell_m`.
    pub margin_m: f64,
    /// Robot height, metres: furniture parts whose band overlaps [0, height] block it.
    pub robot_height_m: f64,
    /// Average driving speed used for travel times, m/s. The paper's robots drove 4.9 km in
    /// 138 minutes of task execution, 0.59 m/s overall; their top speed was 0.75 m/s.
    pub speed_m_s: f64,
    /// Grid cell side, metres.
    pub cell_m: f64,
    /// Longest roadmap edge, metres.
    pub edge_range_m: f64,
    /// Side of the blocks that each get a roadmap node per piece of free space, metres.
    pub lattice_m: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            robot_radius_m: 0.25,
            margin_m: 0.10,
            robot_height_m: 1.0,
            speed_m_s: 0.6,
            cell_m: 0.1,
            edge_range_m: 7.0,
            lattice_m: 2.0,
        }
    }
}

impl PlannerConfig {
    /// Clearance the planner keeps between the robot's centre and any obstacle.
    pub fn required_clearance_m(&self) -> f64 {
        self.robot_radius_m + self.margin_m
    }
}
