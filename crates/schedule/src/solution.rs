//! What a solver returns: the JSON solution, and the index-form plan solvers build it from.
//!
//! Also the one way to time a robot's task sequence (earliest starts, charging when the battery
//! needs it), used by the heuristic and by the answers to users; the verifier does not use it.

use serde::{Deserialize, Serialize};

use crate::problem::{Battery, Instance, Objective, Problem};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Proven optimal for the objective.
    Optimal,
    /// A verified schedule, optimality not proven.
    Feasible,
    /// Proven that no schedule exists.
    Infeasible,
    /// Neither a schedule nor a proof within the limits.
    Unknown,
}

impl Status {
    /// Optimal or proven infeasible.
    pub fn decided(self) -> bool {
        matches!(self, Status::Optimal | Status::Infeasible)
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Assignment {
    pub task: String,
    /// `null` in the batch form, which has no robot ids.
    pub robot: Option<String>,
    pub start_s: i64,
}

/// A stop at the robot's dock: it arrives at `start_s` and leaves, charged to capacity, at `end_s`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChargeStop {
    pub robot: String,
    pub start_s: i64,
    pub end_s: i64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    pub status: Status,
    /// Objective value of `schedule`; `null` without one.
    pub objective: Option<i64>,
    pub schedule: Vec<Assignment>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub charges: Vec<ChargeStop>,
    pub solver: String,
    pub seconds: f64,
    pub nodes: u64,
    /// Proven lower bound on the objective, when the solver has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bound: Option<i64>,
    /// (objective − bound) / objective, when both are known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap: Option<f64>,
}

impl Solution {
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("solution serialises")
    }
}

/// One step of a robot's route.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    Task { task: usize, start_s: i64 },
    Charge { start_s: i64, end_s: i64 },
}

/// Per robot, its steps in time order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Plan {
    pub routes: Vec<Vec<Step>>,
}

impl Plan {
    pub fn empty(robots: usize) -> Plan {
        Plan {
            routes: vec![Vec::new(); robots],
        }
    }

    /// The objective value of this plan under `objective`.
    pub fn cost(&self, p: &Problem, objective: Objective) -> i64 {
        match objective {
            Objective::Feasible => 0,
            Objective::SumStart => self
                .routes
                .iter()
                .flatten()
                .map(|s| match s {
                    Step::Task { start_s, .. } => *start_s,
                    Step::Charge { .. } => 0,
                })
                .sum(),
            Objective::Travel => {
                let mut total = 0;
                for (r, route) in self.routes.iter().enumerate() {
                    let mut at = p.robots[r].location;
                    for s in route {
                        let (from_loc, to_loc) = match *s {
                            Step::Task { task, .. } => (p.ls[task], p.le[task]),
                            Step::Charge { .. } => {
                                let dock = p.robots[r]
                                    .battery
                                    .as_ref()
                                    .expect("charge stop needs a battery")
                                    .dock;
                                (dock, dock)
                            }
                        };
                        total += p.travel(at, from_loc);
                        at = to_loc;
                    }
                }
                total
            }
        }
    }

    /// The task start times, by task index.
    pub fn starts(&self, n: usize) -> Vec<Option<(usize, i64)>> {
        let mut out = vec![None; n];
        for (r, route) in self.routes.iter().enumerate() {
            for s in route {
                if let Step::Task { task, start_s } = *s {
                    out[task] = Some((r, start_s));
                }
            }
        }
        out
    }

    /// The JSON schedule and charge stops, in task order.
    pub fn to_assignments(&self, inst: &Instance) -> (Vec<Assignment>, Vec<ChargeStop>) {
        let ids = inst.robot_ids();
        let mut sched = Vec::new();
        let mut charges = Vec::new();
        for (r, route) in self.routes.iter().enumerate() {
            for s in route {
                match *s {
                    Step::Task { task, start_s } => sched.push((
                        task,
                        Assignment {
                            task: inst.tasks[task].id.clone(),
                            robot: ids.get(r).cloned(),
                            start_s,
                        },
                    )),
                    Step::Charge { start_s, end_s } => charges.push(ChargeStop {
                        robot: ids[r].clone(),
                        start_s,
                        end_s,
                    }),
                }
            }
        }
        sched.sort_by_key(|(t, _)| *t);
        (sched.into_iter().map(|(_, a)| a).collect(), charges)
    }
}

/// Energy bookkeeping of one robot along its route.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Energy(pub f64);

/// Slack for float energy comparisons.
pub const ENERGY_EPS: f64 = 1e-9;

/// Times robot `r` doing `seq` in order, each task as early as possible. With a battery, the
/// robot stops at its dock and charges to capacity just before a task it could not otherwise
/// do without falling below its reserve. `None` if a window or the battery cannot be met.
pub fn time_route(p: &Problem, r: usize, seq: &[usize]) -> Option<(Vec<Step>, i64, i64)> {
    let rb = &p.robots[r];
    let mut route = Route {
        at: rb.location,
        free: rb.available_s,
        energy: rb.battery.as_ref().map(|b| b.charge),
        steps: Vec::with_capacity(seq.len() + 2),
        sum_start: 0,
        travel: 0,
    };
    for &i in seq {
        if !p.allowed(r, i) {
            return None;
        }
        let direct_start = p.s[i].max(route.free + p.travel(route.at, p.ls[i]));
        let start = match (&rb.battery, route.energy) {
            (Some(b), Some(en)) if energy_after(p, b, en, route.at, i) < b.reserve - ENERGY_EPS => {
                route.charge_before(p, b, en, i)?
            }
            (Some(b), Some(en)) => {
                route.energy = Some(energy_after(p, b, en, route.at, i));
                direct_start
            }
            _ => direct_start,
        };
        if start > p.e[i] {
            return None;
        }
        route.travel += p.travel(route.at, p.ls[i]);
        route.steps.push(Step::Task {
            task: i,
            start_s: start,
        });
        route.sum_start += start;
        route.free = start + p.d[i];
        route.at = p.le[i];
    }
    Some((route.steps, route.sum_start, route.travel))
}

/// A route being timed: where the robot is, when it is free, its charge, and the totals.
struct Route {
    at: usize,
    free: i64,
    energy: Option<f64>,
    steps: Vec<Step>,
    sum_start: i64,
    travel: i64,
}

impl Route {
    /// Drives to the dock and charges to capacity (charge `en` now) before task i; returns
    /// the task's earliest start from the dock. None if the reserve forbids either drive.
    fn charge_before(&mut self, p: &Problem, b: &Battery, en: f64, i: usize) -> Option<i64> {
        let to_dock = p.travel(self.at, b.dock);
        let at_dock = en - b.drive_per_s * to_dock as f64;
        if at_dock < b.reserve - ENERGY_EPS {
            return None;
        }
        let arrive = self.free + to_dock;
        let leave = arrive + ((b.capacity - at_dock) / b.charge_per_s).ceil() as i64;
        self.steps.push(Step::Charge {
            start_s: arrive,
            end_s: leave,
        });
        self.travel += to_dock;
        self.at = b.dock;
        self.free = leave;
        let after = energy_after(p, b, b.capacity, self.at, i);
        if after < b.reserve - ENERGY_EPS {
            return None;
        }
        self.energy = Some(after);
        Some(p.s[i].max(self.free + p.travel(self.at, p.ls[i])))
    }
}

/// The charge left after driving from `at` to task i's start and doing it, from `en`.
fn energy_after(p: &Problem, b: &Battery, en: f64, at: usize, i: usize) -> f64 {
    en - b.drive_per_s * p.travel(at, p.ls[i]) as f64 - b.task_per_s * p.d[i] as f64
}
