//! How the scheduling core turns its state into a scheduling instance: instance time (whole
//! seconds from "now"), one robot entry per schedulable robot (where and when it is free, its
//! battery), and one task per active booking not executing, plus the request being evaluated.
//! The instance's travel matrix and durations are the slowest of its robots'.

use std::collections::BTreeSet;

use umr_msgs::{SimTime, TaskSpec};
use umr_schedule::{Battery, Instance, Objective, Robot, Task};

use super::{RobotInfo, SchedulingCore};
use crate::tasks;
use crate::travel::TravelTable;

/// What a task of an instance stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Key {
    Booking(u64),
    /// The request being evaluated.
    New,
}

impl Key {
    /// The task id in the instance.
    fn id(self) -> String {
        match self {
            Key::Booking(b) => format!("b{b}"),
            Key::New => "new".to_string(),
        }
    }
}

/// The booking a task id of an instance stands for.
pub(super) fn booking_of(task_id: &str) -> Option<u64> {
    task_id.strip_prefix('b')?.parse().ok()
}

/// A request being evaluated, as the task it would be.
#[derive(Debug, Clone)]
pub(super) struct Candidate {
    pub(super) spec: TaskSpec,
    pub(super) window: (SimTime, SimTime),
    /// With the slowest robot's travel times, seconds.
    pub(super) duration_s: i64,
    pub(super) start_loc: usize,
    pub(super) end_loc: usize,
}

/// A scheduling instance built from the agent's state, and what its tasks stand for.
pub(super) struct Built {
    /// The travel table the instance uses: the slowest of its robots'.
    pub(super) table: TravelTable,
    pub(super) inst: Instance,
    pub(super) keys: Vec<Key>,
    pub(super) specs: Vec<TaskSpec>,
}

impl Built {
    fn push(
        &mut self,
        key: Key,
        window_s: [i64; 2],
        duration_s: i64,
        start: usize,
        end: usize,
        spec: &TaskSpec,
    ) {
        self.inst.tasks.push(Task {
            id: key.id(),
            window_s,
            duration_s,
            start,
            end,
            fixed: None,
        });
        self.keys.push(key);
        self.specs.push(spec.clone());
    }

    pub(super) fn push_request(&mut self, task: Task, spec: &TaskSpec) {
        self.inst.tasks.push(task);
        self.keys.push(Key::New);
        self.specs.push(spec.clone());
    }
}

/// Instance time 0: `now` rounded down to the whole second (ms). Instance times are whole
/// seconds from it.
fn base_ms(now: SimTime) -> i64 {
    now.0.div_euclid(1000) * 1000
}

/// A time in instance seconds, rounded down.
pub(super) fn rel(now: SimTime, t: SimTime) -> i64 {
    (t.0 - base_ms(now)).div_euclid(1000)
}

/// An instance time back as a time (exactly, for whole seconds).
pub(super) fn abs(now: SimTime, s: i64) -> SimTime {
    SimTime(base_ms(now) + s * 1000)
}

/// A window in instance seconds (its start rounded up, its end down); empty (end < start)
/// once it has passed. An exact time on a whole second stays a window of one instant
/// whatever the fraction of a second `now` is at.
pub(super) fn rel_window(now: SimTime, w: (SimTime, SimTime)) -> (i64, i64) {
    let lo = ((w.0 .0 - base_ms(now)).max(0) + 999).div_euclid(1000);
    (lo, rel(now, w.1))
}

impl SchedulingCore {
    /// A task's duration with the travel times of `table` (`fallback` if its places are gone).
    pub(super) fn duration_on(&self, spec: &TaskSpec, table: &TravelTable, fallback: i64) -> i64 {
        tasks::shape(spec, table, &self.settings.durations)
            .map(|s| s.2)
            .unwrap_or(fallback)
    }

    /// The instance over every schedulable robot and every active booking not executing and
    /// not in `skip` (bookings whose window passed are left out: [`Self::replan`] abandons
    /// them), plus `extra`. Its travel matrix and durations are the slowest of its robots'.
    pub(super) fn build(
        &self,
        now: SimTime,
        extra: Option<&Candidate>,
        skip: &BTreeSet<u64>,
    ) -> Result<Built, String> {
        let slow = self.cal.slowest_of(
            self.robots
                .iter()
                .filter(|(_, info)| self.schedulable(info, now))
                .map(|(id, _)| id.as_str()),
        );
        let robots: Vec<Robot> = self
            .robots
            .iter()
            .filter(|(_, info)| self.schedulable(info, now))
            .map(|(id, info)| self.instance_robot(id, info, &slow, now))
            .collect();
        if robots.is_empty() {
            return Err("no robot is online".into());
        }
        let mut b = Built {
            inst: Instance {
                name: None,
                locations: slow.names().to_vec(),
                travel_s: slow.matrix().to_vec(),
                robots: Some(robots),
                tasks: Vec::new(),
                objective: Objective::SumStart,
            },
            table: slow,
            keys: Vec::new(),
            specs: Vec::new(),
        };
        self.push_bookings(&mut b, now, skip);
        if let Some(c) = extra {
            let task = self.request_task(c, now, &b)?;
            b.push_request(task, &c.spec);
        }
        Ok(b)
    }

    /// A robot as the instance sees it: free where and when its executing task ends (the
    /// plan, or a minute from now if it overran), with the charge it will have then.
    fn instance_robot(
        &self,
        id: &str,
        info: &RobotInfo,
        slow: &TravelTable,
        now: SimTime,
    ) -> Robot {
        let executing = self
            .active
            .values()
            .find(|a| a.executing_since.is_some() && a.robot.as_deref() == Some(id));
        let (location, available) = match executing {
            Some(a) => {
                let end = a.planned_end().unwrap_or(now).max(now.plus_secs(60.0));
                (a.end_loc, rel(now, end).max(0))
            }
            None => (info.location, 0),
        };
        Robot {
            id: id.to_string(),
            location,
            available_s: available,
            battery: self.instance_battery(info, location, available, slow),
        }
    }

    /// A robot's battery in the instance (none when the battery model is off or the robot
    /// never reported a charge): its charge once free at `location` after `available` s.
    fn instance_battery(
        &self,
        info: &RobotInfo,
        location: usize,
        available: i64,
        slow: &TravelTable,
    ) -> Option<Battery> {
        let bm = &self.settings.battery;
        let charge = info.battery.filter(|_| bm.enabled)?;
        let charge = (charge - bm.task_per_s * available as f64).clamp(0.0, bm.capacity);
        // A robot already near its reserve may still drive to its dock to charge.
        let to_dock = bm.drive_per_s * slow.secs(location, info.dock) as f64;
        Some(Battery {
            charge,
            capacity: bm.capacity,
            reserve: bm.reserve.min((charge - to_dock).max(0.0)),
            drive_per_s: bm.drive_per_s,
            task_per_s: bm.task_per_s,
            charge_per_s: bm.charge_per_s,
            dock: info.dock,
        })
    }

    /// One task per active booking not executing, not in `skip`, whose window has not passed.
    fn push_bookings(&self, b: &mut Built, now: SimTime, skip: &BTreeSet<u64>) {
        for a in self.active.values() {
            if a.executing_since.is_some() || skip.contains(&a.id) {
                continue;
            }
            let (lo, hi) = rel_window(now, a.window);
            if hi < lo {
                continue;
            }
            let d = self.duration_on(&a.spec, &b.table, a.duration_s);
            b.push(
                Key::Booking(a.id),
                [lo, hi],
                d,
                a.start_loc,
                a.end_loc,
                &a.spec,
            );
        }
    }

    /// The request as a task of instance `b`.
    pub(super) fn request_task(
        &self,
        c: &Candidate,
        now: SimTime,
        b: &Built,
    ) -> Result<Task, String> {
        let (lo, hi) = rel_window(now, c.window);
        if hi < lo {
            return Err("the requested time has passed".into());
        }
        Ok(Task {
            id: Key::New.id(),
            window_s: [lo, hi],
            duration_s: self.duration_on(&c.spec, &b.table, c.duration_s),
            start: c.start_loc,
            end: c.end_loc,
            fixed: None,
        })
    }
}
