//! How the scheduling core solves an instance (the exact solver, then the heuristic if the
//! exact one ran out of time), times each robot's solved sequence with its own travel table,
//! and turns the result into the moves of active bookings.

use std::collections::{BTreeMap, BTreeSet};

use umr_msgs::{PlannedCharge, SimTime};
use umr_schedule::{ChargeStop, Limits, Robot, SolverKind, Status};

use super::instance::{abs, Built, Candidate, Key};
use super::SchedulingCore;

/// A new assignment of an active booking.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Move {
    pub(super) booking_id: u64,
    pub(super) robot: String,
    pub(super) start: SimTime,
    pub(super) duration_s: i64,
}

/// Where every task of an instance went, timed on each robot's own travel table.
#[derive(Debug, Clone, Default)]
pub(super) struct Placement {
    /// Task key → (robot, start, duration on that robot).
    pub(super) tasks: BTreeMap<Key, (String, SimTime, i64)>,
    /// Each robot's charge stops.
    pub(super) charges: BTreeMap<String, Vec<PlannedCharge>>,
}

/// The outcome of one solve.
pub(super) enum Fit {
    Placed(Placement),
    /// No schedule exists (or none was found in time).
    Impossible(String),
}

/// One item of a robot's solved sequence.
#[derive(Clone, Copy)]
enum Item {
    /// The instance's task of this index.
    Task(usize),
    /// A charge stop, solved from and to (instance seconds).
    Charge(i64, i64),
}

impl SchedulingCore {
    /// Solves an instance (exact, then the heuristic if the exact one ran out of time).
    pub(super) fn solve_built(&self, now: SimTime, b: &Built, time_limit_s: f64) -> Fit {
        if b.inst.tasks.is_empty() {
            return Fit::Placed(Placement::default());
        }
        let limits = Limits::seconds(time_limit_s);
        let mut sol = umr_schedule::solve(&b.inst, SolverKind::Exact, limits);
        if matches!(&sol, Ok(s) if s.status == Status::Unknown) {
            sol = umr_schedule::solve(&b.inst, SolverKind::Heuristic, limits);
        }
        match sol {
            Ok(s) if matches!(s.status, Status::Optimal | Status::Feasible) => {
                Fit::Placed(self.place(now, b, &s.schedule, &s.charges))
            }
            Ok(s) if s.status == Status::Infeasible => {
                Fit::Impossible("no schedule fits every booking".into())
            }
            Ok(_) => Fit::Impossible("no schedule was found in time".into()),
            Err(e) => Fit::Impossible(format!("the scheduling problem was refused: {e}")),
        }
    }

    /// Solves for every active booking not in `skip`, plus `extra`.
    pub(super) fn solve(
        &self,
        now: SimTime,
        extra: Option<&Candidate>,
        skip: &BTreeSet<u64>,
        time_limit_s: f64,
    ) -> Fit {
        match self.build(now, extra, skip) {
            Ok(b) => self.solve_built(now, &b, time_limit_s),
            Err(why) => Fit::Impossible(why),
        }
    }

    /// Times each robot's tasks and charge stops, in the solved order, with the robot's own
    /// travel table: each task as early as its window and the robot allow, each charge stop
    /// as long as solved. Since a robot's table is never slower than the instance's, nothing
    /// starts later than solved.
    pub(super) fn place(
        &self,
        now: SimTime,
        b: &Built,
        schedule: &[umr_schedule::Assignment],
        charges: &[ChargeStop],
    ) -> Placement {
        let robots = b.inst.robots.as_deref().unwrap_or(&[]);
        let mut out = Placement::default();
        for (robot_id, items) in sequences(b, robots, schedule, charges) {
            if let Some(r) = robots.iter().find(|r| r.id == robot_id) {
                self.time_sequence(now, b, r, items, &mut out);
            }
        }
        out
    }

    /// Times one robot's solved sequence on its own table into `out`.
    fn time_sequence(
        &self,
        now: SimTime,
        b: &Built,
        r: &Robot,
        mut items: Vec<(i64, Item)>,
        out: &mut Placement,
    ) {
        // A charge stop comes before a task solved at the same time.
        items.sort_by_key(|(t, item)| (*t, matches!(item, Item::Task(_))));
        let names = self.cal.nominal().names();
        let table = self.cal.robot(&r.id);
        let dock = self.robots.get(&r.id).map_or(r.location, |i| i.dock);
        let (mut at, mut free) = (r.location, r.available_s);
        for (solved, item) in items {
            match item {
                Item::Task(i) => {
                    let task = &b.inst.tasks[i];
                    let d = self
                        .duration_on(&b.specs[i], table, task.duration_s)
                        .min(task.duration_s);
                    let start = task.window_s[0]
                        .max(free + table.secs(at, task.start))
                        .min(solved);
                    out.tasks
                        .insert(b.keys[i], (r.id.clone(), abs(now, start), d));
                    free = start + d;
                    at = task.end;
                }
                Item::Charge(s, e) => {
                    let start = (free + table.secs(at, dock)).min(s);
                    let end = start + (e - s);
                    out.charges
                        .entry(r.id.clone())
                        .or_default()
                        .push(PlannedCharge {
                            start: abs(now, start),
                            end: abs(now, end),
                            dock: names[dock].clone(),
                        });
                    free = end;
                    at = dock;
                }
            }
        }
    }

    /// The moves of active bookings that a placement implies.
    pub(super) fn moves(&self, placed: &Placement) -> Vec<Move> {
        placed
            .tasks
            .iter()
            .filter_map(|(k, (robot, start, d))| match k {
                Key::Booking(id) => {
                    let a = self.active.get(id)?;
                    let same = a.robot.as_deref() == Some(robot.as_str())
                        && a.planned_start == Some(*start)
                        && a.duration_s == *d;
                    (!same).then(|| Move {
                        booking_id: *id,
                        robot: robot.clone(),
                        start: *start,
                        duration_s: *d,
                    })
                }
                Key::New => None,
            })
            .collect()
    }
}

/// Each robot's solved tasks and charge stops, with their solved start times, unsorted. A
/// task solved with no robot goes to the instance's first.
fn sequences(
    b: &Built,
    robots: &[Robot],
    schedule: &[umr_schedule::Assignment],
    charges: &[ChargeStop],
) -> BTreeMap<String, Vec<(i64, Item)>> {
    let mut per: BTreeMap<String, Vec<(i64, Item)>> = BTreeMap::new();
    for asg in schedule {
        let Some(i) = b.inst.tasks.iter().position(|t| t.id == asg.task) else {
            continue;
        };
        let Some(robot) = asg
            .robot
            .clone()
            .or_else(|| robots.first().map(|r| r.id.clone()))
        else {
            continue;
        };
        per.entry(robot)
            .or_default()
            .push((asg.start_s, Item::Task(i)));
    }
    for c in charges {
        per.entry(c.robot.clone())
            .or_default()
            .push((c.start_s, Item::Charge(c.start_s, c.end_s)));
    }
    per
}
