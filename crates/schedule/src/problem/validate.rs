//! Checking an instance and building its index form: the travel matrix (square, in range,
//! shortest-path times), the robots, then each task; the first problem found is the error.

use std::collections::HashSet;

use super::index::{Problem, RobotP, NO_LOCATION, TIME_LIMIT_S};
use super::instance::{Battery, Instance, Robot, Task};
use super::invalid::InvalidInstance;

impl Instance {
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
        let mut ids = HashSet::new();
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
