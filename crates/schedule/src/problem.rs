//! The scheduling problem: the JSON instance a user or the scheduling agent writes, and its
//! validated, index-based form that every solver works on.
//!
//! Times are whole seconds (`i64`). A task's `window_s` bounds its *start*; it occupies its robot
//! for `duration_s` (which, for a transport, includes the drive from pickup to drop-off); between
//! two tasks of one robot the robot drives from the first one's `end` location to the second's
//! `start` location. A robot is free from `available_s` at `location`, so its first task starts
//! no earlier than `available_s + travel(location, start)`. Without `robots` the instance is the
//! paper's batch form: one robot with no start location, whose first task only obeys its window.

use serde::{Deserialize, Serialize};
use thiserror::Error;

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

/// Largest absolute time accepted; keeps every sum of times far from i64 overflow.
pub const TIME_LIMIT_S: i64 = 1 << 40;

/// Marks the batch robot's missing start location.
pub const NO_LOCATION: usize = usize::MAX;

/// A robot in index form.
#[derive(Clone, Debug)]
pub struct RobotP {
    pub location: usize,
    pub available_s: i64,
    pub battery: Option<Battery>,
}

/// A validated instance in index form: what the solvers work on.
#[derive(Clone, Debug)]
pub struct Problem {
    pub n: usize,
    pub s: Vec<i64>,
    pub e: Vec<i64>,
    pub d: Vec<i64>,
    pub ls: Vec<usize>,
    pub le: Vec<usize>,
    /// The only robot a task may use (fixed tasks).
    pub only_robot: Vec<Option<usize>>,
    pub robots: Vec<RobotP>,
    /// True for the paper's batch form (one robot without start location).
    pub batch: bool,
    pub locations: usize,
    travel: Vec<i64>,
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

    /// Checks everything a solver relies on and returns the index form.
    pub fn validate(&self) -> Result<Problem, InvalidInstance> {
        let nl = self.locations.len();
        let travel = self.travel_matrix()?;
        check_triangle(&travel, nl)?;
        let (robots, batch) = self.robots_in_index_form()?;
        let n = self.tasks.len();
        let mut p = Problem {
            n,
            s: Vec::with_capacity(n),
            e: Vec::with_capacity(n),
            d: Vec::with_capacity(n),
            ls: Vec::with_capacity(n),
            le: Vec::with_capacity(n),
            only_robot: Vec::with_capacity(n),
            robots,
            batch,
            locations: nl,
            travel,
            objective: self.objective,
        };
        let mut ids = std::collections::HashSet::new();
        for t in &self.tasks {
            if !ids.insert(t.id.as_str()) {
                return Err(InvalidInstance::DuplicateTask(t.id.clone()));
            }
            self.check_task(t)?;
            let (s, e, only) = self.start_window(t, batch)?;
            p.s.push(s);
            p.e.push(e);
            p.d.push(t.duration_s);
            p.ls.push(t.start);
            p.le.push(t.end);
            p.only_robot.push(only);
        }
        Ok(p)
    }

    /// The travel matrix, row by row in one vector: square, every entry in [0, TIME_LIMIT_S].
    fn travel_matrix(&self) -> Result<Vec<i64>, InvalidInstance> {
        let nl = self.locations.len();
        if self.travel_s.len() != nl {
            return Err(InvalidInstance::MatrixRows {
                rows: self.travel_s.len(),
                locations: nl,
            });
        }
        let mut travel = Vec::with_capacity(nl * nl);
        for (row, r) in self.travel_s.iter().enumerate() {
            if r.len() != nl {
                return Err(InvalidInstance::MatrixRow {
                    row,
                    len: r.len(),
                    locations: nl,
                });
            }
            for (to, &v) in r.iter().enumerate() {
                if v < 0 {
                    return Err(InvalidInstance::NegativeTravel {
                        from: row,
                        to,
                        value: v,
                    });
                }
                if v > TIME_LIMIT_S {
                    return Err(InvalidInstance::TimeOutOfRange {
                        task: format!("travel_s[{row}][{to}]"),
                        limit: TIME_LIMIT_S,
                    });
                }
                travel.push(v);
            }
        }
        Ok(travel)
    }

    /// The robots in index form, and whether this is the batch form (one robot, no location).
    fn robots_in_index_form(&self) -> Result<(Vec<RobotP>, bool), InvalidInstance> {
        let nl = self.locations.len();
        let rs = match &self.robots {
            None => {
                let batch_robot = RobotP {
                    location: NO_LOCATION,
                    available_s: -TIME_LIMIT_S,
                    battery: None,
                };
                return Ok((vec![batch_robot], true));
            }
            Some(rs) if rs.is_empty() => return Err(InvalidInstance::NoRobots),
            Some(rs) => rs,
        };
        let mut out = Vec::new();
        for (k, r) in rs.iter().enumerate() {
            if rs[..k].iter().any(|o| o.id == r.id) {
                return Err(InvalidInstance::DuplicateRobot(r.id.clone()));
            }
            check_robot(r, nl)?;
            out.push(RobotP {
                location: r.location,
                available_s: r.available_s,
                battery: r.battery.clone(),
            });
        }
        Ok((out, false))
    }

    /// A task's own fields: duration, time range, window, locations, and a duration that
    /// covers the drive from its start to its end.
    fn check_task(&self, t: &Task) -> Result<(), InvalidInstance> {
        let nl = self.locations.len();
        let [s, e] = t.window_s;
        if t.duration_s < 0 {
            return Err(InvalidInstance::NegativeDuration {
                task: t.id.clone(),
                value: t.duration_s,
            });
        }
        if s.abs() > TIME_LIMIT_S || e.abs() > TIME_LIMIT_S || t.duration_s > TIME_LIMIT_S {
            return Err(InvalidInstance::TimeOutOfRange {
                task: t.id.clone(),
                limit: TIME_LIMIT_S,
            });
        }
        if s > e {
            return Err(InvalidInstance::EmptyWindow {
                task: t.id.clone(),
                s,
                e,
            });
        }
        for (field, index) in [("start", t.start), ("end", t.end)] {
            if index >= nl {
                return Err(InvalidInstance::UnknownTaskLocation {
                    task: t.id.clone(),
                    field,
                    index,
                    locations: nl,
                });
            }
        }
        // Needed for the all-pairs disjunctions to mean the same as consecutive drives.
        let drive = self.travel_s[t.start][t.end];
        if t.duration_s < drive {
            return Err(InvalidInstance::DurationBelowDrive {
                task: t.id.clone(),
                value: t.duration_s,
                drive,
            });
        }
        Ok(())
    }

    /// The task's start window and the only robot it may use: its own window, or, for a fixed
    /// task, its fixed start on its robot (checked to exist and to lie in the window).
    fn start_window(
        &self,
        t: &Task,
        batch: bool,
    ) -> Result<(i64, i64, Option<usize>), InvalidInstance> {
        let [s, e] = t.window_s;
        let Some(f) = &t.fixed else {
            return Ok((s, e, None));
        };
        if batch {
            return Err(InvalidInstance::FixedInBatch { task: t.id.clone() });
        }
        let r = self
            .robots
            .iter()
            .flatten()
            .position(|r| r.id == f.robot)
            .ok_or_else(|| InvalidInstance::UnknownFixedRobot {
                task: t.id.clone(),
                robot: f.robot.clone(),
            })?;
        if f.start_s < s || f.start_s > e {
            return Err(InvalidInstance::FixedOutsideWindow {
                task: t.id.clone(),
                start_s: f.start_s,
                s,
                e,
            });
        }
        Ok((f.start_s, f.start_s, Some(r)))
    }
}

/// The solvers' pruning (and the MIP's all-pairs disjunctions) rely on the direct drive never
/// being longer than a detour, which shortest-path times guarantee.
fn check_triangle(travel: &[i64], nl: usize) -> Result<(), InvalidInstance> {
    for a in 0..nl {
        for b in 0..nl {
            let ab = travel[a * nl + b];
            for c in 0..nl {
                let (direct, via) = (travel[a * nl + c], ab + travel[b * nl + c]);
                if direct > via {
                    return Err(InvalidInstance::Triangle {
                        a,
                        b,
                        c,
                        direct,
                        via,
                    });
                }
            }
        }
    }
    Ok(())
}

/// One robot's location, free time and battery.
fn check_robot(r: &Robot, nl: usize) -> Result<(), InvalidInstance> {
    if r.location >= nl {
        return Err(InvalidInstance::UnknownRobotLocation {
            robot: r.id.clone(),
            field: "location",
            index: r.location,
            locations: nl,
        });
    }
    if r.available_s.abs() > TIME_LIMIT_S {
        return Err(InvalidInstance::TimeOutOfRange {
            task: format!("robot {}", r.id),
            limit: TIME_LIMIT_S,
        });
    }
    if let Some(b) = &r.battery {
        validate_battery(&r.id, b, nl)?;
    }
    Ok(())
}

fn validate_battery(robot: &str, b: &Battery, nl: usize) -> Result<(), InvalidInstance> {
    let bad = |field, value, why| {
        Err(InvalidInstance::BadBattery {
            robot: robot.to_string(),
            field,
            value,
            why,
        })
    };
    for (field, v) in [
        ("charge", b.charge),
        ("capacity", b.capacity),
        ("reserve", b.reserve),
        ("drive_per_s", b.drive_per_s),
        ("task_per_s", b.task_per_s),
        ("charge_per_s", b.charge_per_s),
    ] {
        if !v.is_finite() || v < 0.0 {
            return bad(field, v, "must be finite and >= 0");
        }
    }
    if b.reserve > b.capacity {
        return bad("reserve", b.reserve, "above capacity");
    }
    if b.charge > b.capacity {
        return bad("charge", b.charge, "above capacity");
    }
    if b.charge_per_s <= 0.0 {
        return bad("charge_per_s", b.charge_per_s, "must be > 0");
    }
    if b.dock >= nl {
        return Err(InvalidInstance::UnknownRobotLocation {
            robot: robot.to_string(),
            field: "battery.dock",
            index: b.dock,
            locations: nl,
        });
    }
    Ok(())
}

impl Problem {
    /// Travel seconds between two locations; from the batch robot's missing location it is 0.
    #[inline]
    pub fn travel(&self, from: usize, to: usize) -> i64 {
        if from == NO_LOCATION {
            0
        } else {
            self.travel[from * self.locations + to]
        }
    }

    /// Seconds from the start of task i to the earliest start of task j right after it.
    #[inline]
    pub fn gap(&self, i: usize, j: usize) -> i64 {
        self.d[i] + self.travel(self.le[i], self.ls[j])
    }

    /// May robot r do task i at all?
    #[inline]
    pub fn allowed(&self, r: usize, i: usize) -> bool {
        self.only_robot[i].is_none_or(|o| o == r)
    }

    /// Earliest start of task i as robot r's first task.
    #[inline]
    pub fn first_start(&self, r: usize, i: usize) -> i64 {
        let rb = &self.robots[r];
        self.s[i].max(rb.available_s + self.travel(rb.location, self.ls[i]))
    }

    pub fn has_battery(&self) -> bool {
        self.robots.iter().any(|r| r.battery.is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Instance {
        Instance::from_json(
            r#"{"locations":["a","b"],"travel_s":[[0,10],[10,0]],
                "robots":[{"id":"r0","location":0,"available_s":0}],
                "tasks":[{"id":"t0","window_s":[0,100],"duration_s":15,"start":0,"end":1}],
                "objective":"sum_start"}"#,
        )
        .unwrap()
    }

    #[test]
    fn round_trips_json() {
        let i = tiny();
        assert_eq!(Instance::from_json(&i.to_json()).unwrap(), i);
        assert!(i.validate().is_ok());
    }

    #[test]
    fn refuses_bad_input_with_clear_errors() {
        let mut i = tiny();
        i.tasks[0].duration_s = -1;
        assert_eq!(
            i.validate().unwrap_err().to_string(),
            "task \"t0\": duration_s = -1 is negative"
        );
        let mut i = tiny();
        i.tasks[0].window_s = [50, 10];
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("window_s [50, 10] is empty"));
        let mut i = tiny();
        i.travel_s.pop();
        assert_eq!(
            i.validate().unwrap_err(),
            InvalidInstance::MatrixRows {
                rows: 1,
                locations: 2
            }
        );
        let mut i = tiny();
        i.travel_s[1].push(3);
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("row 1 has 3 entries"));
        let mut i = tiny();
        i.tasks[0].end = 7;
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("task \"t0\": end = 7 is not a location index"));
        let mut i = tiny();
        i.robots.as_mut().unwrap()[0].location = 2;
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("robot \"r0\": location = 2 is not a location index"));
        let mut i = tiny();
        i.tasks.push(i.tasks[0].clone());
        assert_eq!(
            i.validate().unwrap_err(),
            InvalidInstance::DuplicateTask("t0".into())
        );
        let mut i = tiny();
        i.tasks[0].fixed = Some(Fixed {
            robot: "r9".into(),
            start_s: 3,
        });
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("robot \"r9\", which does not exist"));
        let mut i = tiny();
        i.travel_s[0][1] = -4;
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("must be >= 0"));
        let mut i = tiny();
        i.travel_s[0][1] = 30;
        i.locations.push("c".into());
        i.travel_s = vec![vec![0, 30, 10], vec![30, 0, 10], vec![10, 10, 0]];
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("0->1 = 30 s but 0->2->1 = 20 s"));
        let e = Instance::from_json(r#"{"locations":[],"travel_s":[],"tasks":[{"id":"x"}]}"#)
            .unwrap_err();
        assert!(e.to_string().contains("missing field `window_s`"), "{e}");
    }
}
