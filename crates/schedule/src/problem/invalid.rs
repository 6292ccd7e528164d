//! Why an instance is refused.

use thiserror::Error;

/// Why an instance is refused. Every variant names the offending item.
#[derive(Debug, Error, PartialEq)]
pub enum InvalidInstance {
    #[error("instance JSON: {0}")]
    Json(String),
    #[error("travel_s has {rows} rows but there are {locations} locations")]
    MatrixRows { rows: usize, locations: usize },
    #[error("travel_s row {row} has {len} entries but there are {locations} locations")]
    MatrixRow {
        row: usize,
        len: usize,
        locations: usize,
    },
    #[error("travel_s[{from}][{to}] = {value}: travel times must be >= 0")]
    NegativeTravel { from: usize, to: usize, value: i64 },
    #[error("travel_s breaks the triangle inequality: {a}->{c} = {direct} s but {a}->{b}->{c} = {via} s (give shortest-path times)")]
    Triangle {
        a: usize,
        b: usize,
        c: usize,
        direct: i64,
        via: i64,
    },
    #[error("task {task:?}: duration_s = {value} is shorter than the drive from its start to its end ({drive} s); a duration includes that drive")]
    DurationBelowDrive {
        task: String,
        value: i64,
        drive: i64,
    },
    #[error("task {task:?}: duration_s = {value} is negative")]
    NegativeDuration { task: String, value: i64 },
    #[error("task {task:?}: window_s [{s}, {e}] is empty (start after end)")]
    EmptyWindow { task: String, s: i64, e: i64 },
    #[error("task {task:?}: {field} = {index} is not a location index (there are {locations} locations)")]
    UnknownTaskLocation {
        task: String,
        field: &'static str,
        index: usize,
        locations: usize,
    },
    #[error("robot {robot:?}: {field} = {index} is not a location index (there are {locations} locations)")]
    UnknownRobotLocation {
        robot: String,
        field: &'static str,
        index: usize,
        locations: usize,
    },
    #[error("duplicate task id {0:?}")]
    DuplicateTask(String),
    #[error("duplicate robot id {0:?}")]
    DuplicateRobot(String),
    #[error("robots is present but empty: give at least one robot, or omit it for the batch form")]
    NoRobots,
    #[error("task {task:?} is fixed to robot {robot:?}, which does not exist")]
    UnknownFixedRobot { task: String, robot: String },
    #[error("task {task:?} is fixed, but the batch form has no robots to fix it to")]
    FixedInBatch { task: String },
    #[error("task {task:?} is fixed at {start_s} s, outside its window [{s}, {e}]")]
    FixedOutsideWindow {
        task: String,
        start_s: i64,
        s: i64,
        e: i64,
    },
    #[error("robot {robot:?}: battery {field} = {value} is invalid ({why})")]
    BadBattery {
        robot: String,
        field: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("time values must stay within ±{limit} s (task {task:?})")]
    TimeOutOfRange { task: String, limit: i64 },
}
