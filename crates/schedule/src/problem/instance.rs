//! The JSON instance a user or the scheduling agent writes: tasks with windows, robots with
//! their batteries, the travel matrix and the objective.

use serde::{Deserialize, Serialize};

use super::invalid::InvalidInstance;

/// What a schedule minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Σ start times: every task as soon as possible (the paper's objective).
    #[default]
    SumStart,
    /// Total empty driving: from each robot's location to its first task, from each task's end
    /// to the next one's start, and to and from the dock for charging.
    Travel,
    /// Any schedule that satisfies every constraint.
    Feasible,
}

impl Objective {
    pub fn name(self) -> &'static str {
        match self {
            Objective::SumStart => "sum_start",
            Objective::Travel => "travel",
            Objective::Feasible => "feasible",
        }
    }
}

/// A task already committed to one robot at one time (e.g. the one it is executing).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Fixed {
    pub robot: String,
    pub start_s: i64,
}

/// One task request, as converted from the user's "as soon as possible", exact time or window.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Task {
    pub id: String,
    /// Earliest and latest start, seconds.
    pub window_s: [i64; 2],
    pub duration_s: i64,
    /// Location index where the task starts.
    pub start: usize,
    /// Location index where the task ends (differs from `start` for a transport or escort).
    pub end: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed: Option<Fixed>,
}

/// A robot's battery. Energy is in any unit (e.g. watt-hours or percent) as long as all fields
/// use the same one. The charge must never fall below `reserve`; the robot may stop at its dock
/// before a task and charge to `capacity` there.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Battery {
    /// Charge at `available_s`.
    pub charge: f64,
    pub capacity: f64,
    pub reserve: f64,
    /// Energy used per second of driving between tasks (and to and from the dock).
    pub drive_per_s: f64,
    /// Energy used per second of task execution.
    #[serde(default)]
    pub task_per_s: f64,
    /// Energy gained per second at the dock.
    pub charge_per_s: f64,
    /// Location index of the robot's dock.
    pub dock: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Robot {
    pub id: String,
    /// Location index where the robot is when it becomes free.
    pub location: usize,
    pub available_s: i64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub battery: Option<Battery>,
}

/// The JSON instance (see docs/schedule.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Instance {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    pub locations: Vec<String>,
    /// Travel seconds, row = from, column = to.
    pub travel_s: Vec<Vec<i64>>,
    /// Absent: the paper's batch form (one robot, no start location).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robots: Option<Vec<Robot>>,
    pub tasks: Vec<Task>,
    #[serde(default)]
    pub objective: Objective,
}

impl Instance {
    pub fn from_json(text: &str) -> Result<Instance, InvalidInstance> {
        serde_json::from_str(text).map_err(|e| InvalidInstance::Json(e.to_string()))
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("instance serialises")
    }

    /// Robot ids in index order (the batch form has none).
    pub fn robot_ids(&self) -> Vec<String> {
        self.robots.iter().flatten().map(|r| r.id.clone()).collect()
    }
}
