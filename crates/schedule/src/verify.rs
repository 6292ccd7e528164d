//! The one verifier: checks a solution against its instance, independently of any solver.
//!
//! It reads only the JSON-level `Instance` and `Solution` (ids, not indices) and re-derives every
//! constraint from the definitions in docs/schedule.md: each task scheduled exactly once on an
//! existing robot (and on its fixed robot at its fixed time), starts within windows, each robot
//! reaching its first task from its location after `available_s`, consecutive steps of a robot
//! separated by the drive from one's end to the next's start, the battery never below reserve,
//! and the claimed objective equal to the recomputed one.

use std::collections::HashMap;

use crate::problem::{Instance, Objective};
use crate::solution::{Solution, Status};

/// Recomputed facts of a valid schedule.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Verified {
    pub sum_start: i64,
    pub travel: i64,
}

impl Verified {
    pub fn objective(&self, o: Objective) -> i64 {
        match o {
            Objective::SumStart => self.sum_start,
            Objective::Travel => self.travel,
            Objective::Feasible => 0,
        }
    }
}

enum Event<'a> {
    Task {
        id: &'a str,
        start: i64,
        dur: i64,
        from: usize,
        to: usize,
    },
    Charge {
        start: i64,
        end: i64,
    },
}

/// Checks the schedule of `sol` (if its status claims one). Returns what it recomputed, or every
/// violation found, each naming the task or robot.
pub fn verify(inst: &Instance, sol: &Solution) -> Result<Option<Verified>, Vec<String>> {
    let mut errs = Vec::new();
    if let Err(e) = inst.validate() {
        return Err(vec![format!("invalid instance: {e}")]);
    }
    let has_schedule = matches!(sol.status, Status::Optimal | Status::Feasible);
    if !has_schedule {
        if !sol.schedule.is_empty() {
            errs.push(format!("status {:?} but a schedule is given", sol.status));
        }
        return if errs.is_empty() { Ok(None) } else { Err(errs) };
    }
    let tr = |a: usize, b: usize| inst.travel_s[a][b];
    let batch = inst.robots.is_none();
    let robots = inst.robots.clone().unwrap_or_default();
    let robot_index: HashMap<&str, usize> = robots
        .iter()
        .enumerate()
        .map(|(k, r)| (r.id.as_str(), k))
        .collect();
    let tasks: HashMap<&str, usize> = inst
        .tasks
        .iter()
        .enumerate()
        .map(|(k, t)| (t.id.as_str(), k))
        .collect();
    let mut seen = vec![false; inst.tasks.len()];
    let nr = if batch { 1 } else { robots.len() };
    let mut per_robot: Vec<Vec<Event>> = (0..nr).map(|_| Vec::new()).collect();
    let mut sum_start = 0i64;
    for a in &sol.schedule {
        let Some(&k) = tasks.get(a.task.as_str()) else {
            errs.push(format!("task {:?} is not in the instance", a.task));
            continue;
        };
        if seen[k] {
            errs.push(format!("task {:?} is scheduled more than once", a.task));
            continue;
        }
        seen[k] = true;
        let t = &inst.tasks[k];
        let r = match (&a.robot, batch) {
            (None, true) => 0,
            (Some(id), false) => match robot_index.get(id.as_str()) {
                Some(&r) => r,
                None => {
                    errs.push(format!("task {:?}: robot {id:?} does not exist", a.task));
                    continue;
                }
            },
            (Some(id), true) => {
                errs.push(format!(
                    "task {:?}: robot {id:?} given in the batch form, which has none",
                    a.task
                ));
                continue;
            }
            (None, false) => {
                errs.push(format!("task {:?} has no robot", a.task));
                continue;
            }
        };
        if a.start_s < t.window_s[0] || a.start_s > t.window_s[1] {
            errs.push(format!(
                "task {:?} starts at {} s, outside its window [{}, {}]",
                a.task, a.start_s, t.window_s[0], t.window_s[1]
            ));
        }
        if let Some(f) = &t.fixed {
            if a.robot.as_deref() != Some(f.robot.as_str()) || a.start_s != f.start_s {
                errs.push(format!(
                    "task {:?} is fixed to {} at {} s but scheduled on {:?} at {} s",
                    a.task, f.robot, f.start_s, a.robot, a.start_s
                ));
            }
        }
        sum_start += a.start_s;
        per_robot[r].push(Event::Task {
            id: &t.id,
            start: a.start_s,
            dur: t.duration_s,
            from: t.start,
            to: t.end,
        });
    }
    for (k, s) in seen.iter().enumerate() {
        if !s {
            errs.push(format!("task {:?} is not scheduled", inst.tasks[k].id));
        }
    }
    for c in &sol.charges {
        match robot_index.get(c.robot.as_str()) {
            None => errs.push(format!("charge stop for unknown robot {:?}", c.robot)),
            Some(&r) if robots[r].battery.is_none() => errs.push(format!(
                "charge stop for robot {:?}, which has no battery",
                c.robot
            )),
            Some(_) if c.end_s < c.start_s => errs.push(format!(
                "charge stop of {:?} ends at {} s before it starts at {} s",
                c.robot, c.end_s, c.start_s
            )),
            Some(&r) => per_robot[r].push(Event::Charge {
                start: c.start_s,
                end: c.end_s,
            }),
        }
    }
    let mut travel = 0i64;
    for (r, events) in per_robot.iter_mut().enumerate() {
        events.sort_by_key(|e| match e {
            Event::Task { start, .. } => *start,
            Event::Charge { start, .. } => *start,
        });
        let robot = robots.get(r);
        let name = robot.map(|r| r.id.as_str()).unwrap_or("the batch robot");
        let battery = robot.and_then(|r| r.battery.as_ref());
        let mut energy = battery.map(|b| b.charge);
        // Where and when the robot is free; the batch robot has no start location.
        let mut at: Option<usize> = robot.map(|r| r.location);
        let mut free = robot.map(|r| r.available_s).unwrap_or(i64::MIN);
        let mut what = String::from("its start");
        for ev in events.iter() {
            let (loc, start) = match ev {
                Event::Task { from, start, .. } => (*from, *start),
                Event::Charge { start, .. } => (battery.map(|b| b.dock).unwrap_or(0), *start),
            };
            let drive = at.map(|a| tr(a, loc)).unwrap_or(0);
            let label = match ev {
                Event::Task { id, .. } => format!("task {id:?}"),
                Event::Charge { start, .. } => format!("its charge stop at {start} s"),
            };
            if free != i64::MIN && free + drive > start {
                errs.push(format!(
                    "robot {name}: {label} starts at {start} s but it cannot be there before {} s (free after {what} at {free} s, {drive} s drive)",
                    free + drive
                ));
            }
            travel += drive;
            if let (Some(b), Some(en)) = (battery, energy.as_mut()) {
                *en -= b.drive_per_s * drive as f64;
                if *en < b.reserve - 1e-6 {
                    errs.push(format!(
                        "robot {name}: charge {en:.3} below reserve {} on the way to {label}",
                        b.reserve
                    ));
                }
            }
            match ev {
                Event::Task { dur, to, id, .. } => {
                    if let (Some(b), Some(en)) = (battery, energy.as_mut()) {
                        *en -= b.task_per_s * *dur as f64;
                        if *en < b.reserve - 1e-6 {
                            errs.push(format!(
                                "robot {name}: charge {en:.3} below reserve {} during task {id:?}",
                                b.reserve
                            ));
                        }
                    }
                    free = start + dur;
                    at = Some(*to);
                    what = format!("task {id:?}");
                }
                Event::Charge { start, end } => {
                    if let (Some(b), Some(en)) = (battery, energy.as_mut()) {
                        *en = (*en + b.charge_per_s * (end - start) as f64).min(b.capacity);
                    }
                    free = *end;
                    at = battery.map(|b| b.dock);
                    what = "charging".into();
                }
            }
        }
    }
    let v = Verified { sum_start, travel };
    if let Some(obj) = sol.objective {
        let real = v.objective(inst.objective);
        if obj != real {
            errs.push(format!(
                "claimed objective {obj} but the schedule's {} is {real}",
                inst.objective.name()
            ));
        }
    } else {
        errs.push("status claims a schedule but objective is null".into());
    }
    if errs.is_empty() {
        Ok(Some(v))
    } else {
        Err(errs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solution::Assignment;

    fn inst() -> Instance {
        Instance::from_json(
            r#"{"locations":["a","b","c"],"travel_s":[[0,10,20],[10,0,10],[20,10,0]],
                "robots":[{"id":"r0","location":0,"available_s":100}],
                "tasks":[{"id":"t0","window_s":[0,500],"duration_s":50,"start":1,"end":2},
                         {"id":"t1","window_s":[150,300],"duration_s":30,"start":0,"end":0}],
                "objective":"sum_start"}"#,
        )
        .unwrap()
    }

    fn sol(starts: &[(&str, i64)], objective: i64) -> Solution {
        Solution {
            status: Status::Feasible,
            objective: Some(objective),
            schedule: starts
                .iter()
                .map(|(t, s)| Assignment {
                    task: t.to_string(),
                    robot: Some("r0".into()),
                    start_s: *s,
                })
                .collect(),
            charges: vec![],
            solver: "hand".into(),
            seconds: 0.0,
            nodes: 0,
            bound: None,
            gap: None,
        }
    }

    #[test]
    fn accepts_a_hand_made_feasible_schedule() {
        // r0 drives a->b (10 s), t0 110..160 ends at c, drives c->a (20 s), t1 at 180.
        let v = verify(&inst(), &sol(&[("t0", 110), ("t1", 180)], 290))
            .unwrap()
            .unwrap();
        assert_eq!(
            v,
            Verified {
                sum_start: 290,
                travel: 30
            }
        );
    }

    #[test]
    fn rejects_hand_made_infeasible_schedules() {
        let i = inst();
        // First task before the robot can reach it.
        let e = verify(&i, &sol(&[("t0", 105), ("t1", 180)], 285)).unwrap_err();
        assert!(
            e[0].contains("task \"t0\" starts at 105 s but it cannot be there before 110 s"),
            "{e:?}"
        );
        // Overlap counting the drive from t0's end (c) to t1's start (a).
        let e = verify(&i, &sol(&[("t0", 110), ("t1", 179)], 289)).unwrap_err();
        assert!(
            e[0].contains("task \"t1\" starts at 179 s but it cannot be there before 180 s"),
            "{e:?}"
        );
        // Window.
        let e = verify(&i, &sol(&[("t0", 110), ("t1", 301)], 411)).unwrap_err();
        assert!(
            e.iter()
                .any(|m| m.contains("outside its window [150, 300]")),
            "{e:?}"
        );
        // Missing and duplicate tasks, wrong objective.
        let e = verify(&i, &sol(&[("t0", 110), ("t0", 110)], 220)).unwrap_err();
        assert!(
            e.iter().any(|m| m.contains("more than once"))
                && e.iter().any(|m| m.contains("\"t1\" is not scheduled"))
        );
        let e = verify(&i, &sol(&[("t0", 110), ("t1", 180)], 1)).unwrap_err();
        assert!(e[0].contains("claimed objective 1"), "{e:?}");
        let mut s = sol(&[("t0", 110), ("t1", 180)], 290);
        s.schedule[1].robot = Some("r7".into());
        assert!(verify(&i, &s).unwrap_err()[0].contains("robot \"r7\" does not exist"));
    }

    #[test]
    fn checks_the_battery() {
        let mut i = inst();
        i.robots.as_mut().unwrap()[0].battery = Some(crate::problem::Battery {
            charge: 50.0,
            capacity: 100.0,
            reserve: 20.0,
            drive_per_s: 1.0,
            task_per_s: 0.1,
            charge_per_s: 1.0,
            dock: 0,
        });
        // 10 s drive (-10), t0 (-5), 20 s drive (-20) → 15 < 20 reserve on the way to t1.
        let e = verify(&i, &sol(&[("t0", 110), ("t1", 180)], 290)).unwrap_err();
        assert!(
            e[0].contains("below reserve 20 on the way to task \"t1\""),
            "{e:?}"
        );
    }
}
