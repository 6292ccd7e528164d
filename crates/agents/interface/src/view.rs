//! The web's view of the system: a signed-in person, a booking with its scheduled and actual
//! times, a robot with its plan, trail and what its depth camera sees, a place, a floor's map,
//! and the live events the pages follow. Both the [`crate::backend::Backend`] that answers with
//! them and the [`crate::fleet`] that keeps the robots' views build on these types.

use serde::Serialize;
use umr_msgs::{BookingStatus, RobotPlan, RobotState, SimTime, TaskSpec, TimeRequest};

/// A signed-in person.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct User {
    pub name: String,
    pub admin: bool,
}

/// One booking as the pages and the API show it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BookingRecord {
    pub id: u64,
    pub user: String,
    pub spec: TaskSpec,
    pub when: TimeRequest,
    pub status: BookingStatus,
    pub robot: Option<String>,
    pub scheduled_start: Option<SimTime>,
    pub scheduled_end: Option<SimTime>,
    pub actual_start: Option<SimTime>,
    pub actual_end: Option<SimTime>,
    /// What stopped it, when it did not succeed ("low battery", "blocked path", …).
    pub outcome: Option<String>,
}

/// A named place a task can name.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LocationInfo {
    pub name: String,
    /// "office", "kitchen", …
    pub kind: String,
    pub floor: i32,
    pub x: f64,
    pub y: f64,
}

/// One floor's map, for the monitor and telepresence pages.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FloorMap {
    pub level: i32,
    pub name: String,
    /// The map frame's extent shown: min x, min y, width, height (metres, y north).
    pub bounds: [f64; 4],
    /// SVG elements (no `<svg>` wrapper) in the *page* frame: x east, y down, i.e. a map
    /// point (x, y) is drawn at (x, flip_y - y) with `flip_y` = 2·min y + height.
    pub svg_body: String,
}

impl FloorMap {
    /// The constant that turns a map y into a page y (`page_y = flip_y - y`).
    pub fn flip_y(&self) -> f64 {
        2.0 * self.bounds[1] + self.bounds[3]
    }
}

/// A robot as the monitor shows it: its last state, its plan and where it has been.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotView {
    pub state: RobotState,
    pub plan: Option<RobotPlan>,
    /// Recent positions on the current floor, oldest first.
    pub trail: Vec<[f64; 2]>,
}

/// What a robot's depth camera sees, in the map frame of its floor.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Obstacles {
    pub robot: String,
    pub floor: i32,
    pub stamp: SimTime,
    pub points: Vec<[f64; 2]>,
}

/// Something the live pages should show at once.
#[derive(Debug, Clone, PartialEq)]
pub enum LiveEvent {
    Robot(Box<RobotView>),
    Booking(Box<BookingRecord>),
}
