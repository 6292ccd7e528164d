//! What the planner answers in: a place on a floor, an obstacle not in the map, a path as
//! legs (drives and elevator rides) with its length and time, and why there is none.

use serde::Serialize;

use crate::geometry::{Point, Shape};

/// A point on a given floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Place {
    pub floor: i32,
    pub at: Point,
}

impl Place {
    pub fn new(floor: i32, x: f64, y: f64) -> Self {
        Self {
            floor,
            at: Point::new(x, y),
        }
    }
}

/// An obstacle that is not in the map, on one floor.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Blocker {
    pub floor: i32,
    pub shape: Shape,
}

/// One part of a path: driving on a floor, or riding an elevator.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Leg {
    /// Drive through `waypoints` (first = where the leg starts) on `floor`.
    Drive {
        floor: i32,
        waypoints: Vec<Point>,
        length_m: f64,
    },
    /// Wait for and ride elevator `elevator` from `from_floor` to `to_floor`.
    Ride {
        elevator: String,
        from_floor: i32,
        to_floor: i32,
        time_s: f64,
    },
}

/// A planned path.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Path {
    pub legs: Vec<Leg>,
    /// Total driving length, metres (elevator rides not included).
    pub length_m: f64,
    /// Driving time at the nominal speed plus elevator time, seconds.
    pub travel_time_s: f64,
}

/// Why no path was planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("unknown location {0:?}")]
    UnknownLocation(String),
    #[error("the building has no floor {0}")]
    UnknownFloor(i32),
    #[error("the start ({x:.2}, {y:.2}) on floor {floor} is not within reach of free space")]
    StartBlocked { floor: i32, x: f64, y: f64 },
    #[error("the goal ({x:.2}, {y:.2}) on floor {floor} is not free space the robot fits in")]
    GoalBlocked { floor: i32, x: f64, y: f64 },
    #[error("no driveable path from floor {from_floor} ({from_x:.2}, {from_y:.2}) to floor {to_floor} ({to_x:.2}, {to_y:.2})")]
    NoPath {
        from_floor: i32,
        from_x: f64,
        from_y: f64,
        to_floor: i32,
        to_x: f64,
        to_y: f64,
    },
}

/// Length of a polyline, metres.
pub fn polyline_length(pts: &[Point]) -> f64 {
    pts.windows(2).map(|w| w[0].dist(w[1])).sum()
}
