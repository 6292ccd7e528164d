//! The exact combinatorial solver: label-setting dynamic programming over task subsets.
//!
//! A state is (tasks done, current robot, last task); robots are filled one after another, so a
//! path through the states is a complete multi-robot schedule (a "switch" moves from robot r,
//! finished, to robot r+1 at its location and time). Each state keeps the Pareto set of labels
//! (time the robot is free, cost so far, battery charge): a label that is no earlier, no cheaper
//! and no fuller than another is dropped, which is exact because every task starts as early as
//! its window and the drive allow (with windows on starts, a left-shifted schedule is never
//! worse for Σ starts, travel or feasibility). Layers are processed by subset size.
//!
//! Pruning, all exact: a label dies when some task not yet done can no longer start in its
//! window — neither by this robot from here nor by any later robot; and when its cost plus a
//! lower bound on the rest reaches the incumbent (from a quick heuristic run). The bound is, per
//! remaining task, its earliest possible start times its weight plus its cheapest incoming
//! drive; on the last robot with Σ starts it is the stronger preemptive SRPT bound (each task
//! with its cheapest incoming drive as one job with release dates on one machine).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::time::Instant;

use crate::problem::Problem;
use crate::solution::{Plan, Status, Step, ENERGY_EPS};
use crate::solve::{Outcome, Weights};

/// Largest task count the subset masks hold.
pub const MAX_TASKS: usize = 56;

const NONE: usize = 255;

#[derive(Clone, Copy, Debug)]
struct Label {
    /// When the robot is free after its last task (or its `available_s` with no task yet).
    time: i64,
    cost: i64,
    energy: f64,
    parent: u32,
    task: u8,
    robot: u8,
    /// Charged at the dock just before `task`.
    charged: bool,
}

/// FxHash-style hasher: the keys are already well-mixed integers.
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, _: &[u8]) {
        unreachable!("only u64 keys are hashed")
    }
    fn write_u64(&mut self, k: u64) {
        self.0 = (k ^ (k >> 29)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

type StateMap = HashMap<u64, Vec<u32>, BuildHasherDefault<KeyHasher>>;

fn key(mask: u64, last: usize) -> u64 {
    (mask << 8) | last as u64
}

/// Options of one DP run.
pub struct Config<'a> {
    pub weights: &'a Weights,
    /// A schedule already known and its cost under `weights`: only strictly better ones are sought.
    pub incumbent: Option<(Plan, i64)>,
    /// Partial mode: tasks may be left out (to choose what to abandon); only `required` must be
    /// served. The best result serves the most tasks, then costs least.
    pub partial: bool,
    pub required: u64,
}

/// What the DP found.
pub struct DpResult {
    pub status: Status,
    pub plan: Option<Plan>,
    pub cost: Option<i64>,
    pub served: u64,
    pub labels: u64,
}

struct Dp<'a> {
    p: &'a Problem,
    w: &'a Weights,
    full: u64,
    required: u64,
    partial: bool,
    /// later_first[r][k]: earliest start of k as first task of a robot after r (i64::MAX: none).
    later_first: Vec<Vec<i64>>,
    /// Cheapest drive into task k's start from anywhere it could come from.
    min_in: Vec<i64>,
    all_unit: bool,
    arena: Vec<Label>,
    ub: i64,
    best: Option<u32>,
    best_served: (u32, i64),
}

/// Solves with the instance's own objective.
pub fn solve(p: &Problem, deadline: Instant) -> Outcome {
    let w = Weights::of(p);
    let incumbent = crate::heuristic::quick(p, &w, deadline);
    let r = run(
        p,
        &Config {
            weights: &w,
            incumbent,
            partial: false,
            required: (1u64 << p.n.min(63)) - 1,
        },
        deadline,
    );
    Outcome {
        status: r.status,
        plan: r.plan,
        objective: r.cost,
        bound: None,
        nodes: r.labels,
    }
}

/// Runs the DP. Returns Unknown (or Feasible with the incumbent) past the deadline.
pub fn run(p: &Problem, cfg: &Config, deadline: Instant) -> DpResult {
    if p.n > MAX_TASKS || p.robots.len() > 250 {
        let (plan, cost) = cfg
            .incumbent
            .clone()
            .map(|(a, b)| (Some(a), Some(b)))
            .unwrap_or((None, None));
        let status = if plan.is_some() {
            Status::Feasible
        } else {
            Status::Unknown
        };
        return DpResult {
            status,
            plan,
            cost,
            served: 0,
            labels: 0,
        };
    }
    let n = p.n;
    let nr = p.robots.len();
    let full = if n == 0 { 0 } else { u64::MAX >> (64 - n) };
    let mut later_first = vec![vec![i64::MAX; n]; nr];
    for r in (0..nr.saturating_sub(1)).rev() {
        let row: Vec<i64> = (0..n)
            .map(|k| {
                let f = p.first_start(r + 1, k);
                let here = if p.allowed(r + 1, k) && f <= p.e[k] {
                    f
                } else {
                    i64::MAX
                };
                later_first[r + 1][k].min(here)
            })
            .collect();
        later_first[r] = row;
    }
    let min_in = (0..n)
        .map(|k| {
            let from_tasks = (0..n)
                .filter(|&j| j != k)
                .map(|j| p.travel(p.le[j], p.ls[k]));
            let from_robots = p.robots.iter().map(|rb| p.travel(rb.location, p.ls[k]));
            from_tasks.chain(from_robots).min().unwrap_or(0)
        })
        .collect();
    let mut dp = Dp {
        p,
        w: cfg.weights,
        full,
        required: cfg.required & full,
        partial: cfg.partial,
        later_first,
        min_in,
        all_unit: cfg.weights.travel == 0 && cfg.weights.start.iter().all(|&x| x == 1),
        arena: Vec::new(),
        ub: cfg.incumbent.as_ref().map(|(_, c)| *c).unwrap_or(i64::MAX),
        best: None,
        best_served: (0, i64::MAX),
    };
    if cfg.partial {
        dp.ub = i64::MAX;
    }
    // A zero objective with a known schedule is already optimal.
    let zero = cfg.weights.is_zero();
    if zero && !cfg.partial {
        if let Some((plan, c)) = &cfg.incumbent {
            return DpResult {
                status: Status::Optimal,
                plan: Some(plan.clone()),
                cost: Some(*c),
                served: full,
                labels: 0,
            };
        }
    }
    let mut cur: Vec<StateMap> = (0..nr).map(|_| StateMap::default()).collect();
    let root = dp.start_label(0, 0, u32::MAX);
    if dp.lb_ok(0, 0, NONE, &root) {
        dp.arena.push(root);
        cur[0].insert(key(0, NONE), vec![0]);
        dp.note(0, 0);
    }
    let mut timed_out = false;
    let mut steps: u64 = 0;
    'layers: for _layer in 0..=n {
        let mut next: Vec<StateMap> = (0..nr).map(|_| StateMap::default()).collect();
        let mut any = false;
        for r in 0..nr {
            let states: Vec<(u64, Vec<u32>)> = cur[r].drain().collect();
            for (k, labels) in states {
                let mask = k >> 8;
                let last = (k & 0xff) as usize;
                for li in labels {
                    any = true;
                    steps += 1;
                    if steps.is_multiple_of(1024) && Instant::now() > deadline {
                        timed_out = true;
                        break 'layers;
                    }
                    let l = dp.arena[li as usize];
                    if l.cost >= dp.ub && !dp.partial {
                        continue;
                    }
                    dp.expand(mask, r, last, li, &l, &mut next[r]);
                    if r + 1 < nr {
                        let s = dp.start_label(r + 1, l.cost, li);
                        if dp.lb_ok(mask, r + 1, NONE, &s) {
                            let slot = cur[r + 1].entry(key(mask, NONE)).or_default();
                            dp.insert_min_cost(slot, s);
                        }
                    }
                }
            }
            if zero && dp.best.is_some() && !dp.partial {
                break 'layers;
            }
        }
        if !any {
            break;
        }
        cur = next;
    }
    let labels = dp.arena.len() as u64;
    let plan_of = |dp: &Dp, li: u32| dp.reconstruct(li);
    if dp.partial {
        let (status, plan) = match dp.best {
            Some(b) => (
                if timed_out {
                    Status::Feasible
                } else {
                    Status::Optimal
                },
                Some(plan_of(&dp, b)),
            ),
            None => (
                if timed_out {
                    Status::Unknown
                } else {
                    Status::Infeasible
                },
                None,
            ),
        };
        let served = plan.as_ref().map(served_mask).unwrap_or(0);
        let cost = plan.as_ref().map(|_| dp.best_served.1);
        return DpResult {
            status,
            plan,
            cost,
            served,
            labels,
        };
    }
    match (dp.best, &cfg.incumbent) {
        (Some(b), _) => {
            let cost = dp.arena[b as usize].cost;
            let status = if timed_out {
                Status::Feasible
            } else {
                Status::Optimal
            };
            DpResult {
                status,
                plan: Some(plan_of(&dp, b)),
                cost: Some(cost),
                served: full,
                labels,
            }
        }
        (None, Some((plan, c))) => {
            let status = if timed_out {
                Status::Feasible
            } else {
                Status::Optimal
            };
            DpResult {
                status,
                plan: Some(plan.clone()),
                cost: Some(*c),
                served: full,
                labels,
            }
        }
        (None, None) => {
            let status = if timed_out {
                Status::Unknown
            } else {
                Status::Infeasible
            };
            DpResult {
                status,
                plan: None,
                cost: None,
                served: 0,
                labels,
            }
        }
    }
}

fn served_mask(plan: &Plan) -> u64 {
    plan.routes.iter().flatten().fold(0, |m, s| match s {
        Step::Task { task, .. } => m | (1 << task),
        Step::Charge { .. } => m,
    })
}

impl Dp<'_> {
    fn start_label(&self, r: usize, cost: i64, parent: u32) -> Label {
        let rb = &self.p.robots[r];
        Label {
            time: rb.available_s,
            cost,
            energy: rb.battery.as_ref().map(|b| b.charge).unwrap_or(0.0),
            parent,
            task: NONE as u8,
            robot: r as u8,
            charged: false,
        }
    }

    fn loc(&self, r: usize, last: usize) -> usize {
        if last == NONE {
            self.p.robots[r].location
        } else {
            self.p.le[last]
        }
    }

    /// Records a label reaching a goal (full set, or a better partial set).
    fn note(&mut self, li: u32, mask: u64) {
        let l = self.arena[li as usize];
        if self.partial {
            if mask & self.required != self.required {
                return;
            }
            let served = mask.count_ones();
            let better = served > self.best_served.0
                || (served == self.best_served.0 && l.cost < self.best_served.1);
            if better || self.best.is_none() {
                self.best_served = (served, l.cost);
                self.best = Some(li);
            }
        } else if mask == self.full && l.cost < self.ub {
            self.ub = l.cost;
            self.best = Some(li);
        }
    }

    /// False if the label cannot lead to a (better) complete schedule.
    fn lb_ok(&self, mask: u64, r: usize, last: usize, l: &Label) -> bool {
        let p = self.p;
        let loc = self.loc(r, last);
        let need = if self.partial {
            self.required
        } else {
            self.full
        };
        let mut rest = need & !mask;
        let mut lb = l.cost;
        let mut unit_jobs = 0usize;
        while rest != 0 {
            let k = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let arrive = l.time.saturating_add(p.travel(loc, p.ls[k]));
            let here = if p.allowed(r, k) && arrive <= p.e[k] {
                arrive.max(p.s[k])
            } else {
                i64::MAX
            };
            let earliest = here.min(self.later_first[r][k]);
            if earliest == i64::MAX {
                return false;
            }
            if !self.partial {
                lb = lb.saturating_add(self.w.start[k].saturating_mul(earliest));
                lb = lb.saturating_add(self.w.travel * self.min_in[k]);
                unit_jobs += 1;
            }
        }
        if self.partial {
            return true;
        }
        if lb >= self.ub {
            return false;
        }
        if r + 1 == p.robots.len() && unit_jobs >= 2 {
            let mut jobs = self.jobs(mask, loc, l.time);
            if !edf_feasible(&mut jobs) {
                return false;
            }
            if self.all_unit {
                let mut jobs: Vec<(i64, i64)> = jobs.iter().map(|j| (j.0, j.1)).collect();
                let durations: i64 = (0..p.n)
                    .filter(|&k| mask & (1 << k) == 0)
                    .map(|k| p.d[k])
                    .sum();
                let srpt = l
                    .cost
                    .saturating_add(srpt_sum_completion(&mut jobs) - durations);
                if srpt >= self.ub {
                    return false;
                }
            }
        }
        true
    }

    /// The remaining tasks as one-machine jobs (release, processing, completion deadline): each
    /// covers its cheapest incoming drive and its duration.
    fn jobs(&self, mask: u64, loc: usize, time: i64) -> Vec<(i64, i64, i64)> {
        let p = self.p;
        let mut jobs = Vec::with_capacity(p.n);
        let mut rest = self.full & !mask;
        while rest != 0 {
            let k = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let m = self.min_in[k].min(p.travel(loc, p.ls[k]));
            let release = p.s[k].max(time + p.travel(loc, p.ls[k])) - m;
            jobs.push((release, m + p.d[k], p.e[k] + p.d[k]));
        }
        jobs
    }

    fn expand(
        &mut self,
        mask: u64,
        r: usize,
        last: usize,
        li: u32,
        l: &Label,
        next: &mut StateMap,
    ) {
        let p = self.p;
        let loc = self.loc(r, last);
        let battery = p.robots[r].battery.as_ref();
        let mut rest = self.full & !mask;
        while rest != 0 {
            let j = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if !p.allowed(r, j) {
                continue;
            }
            let drive = p.travel(loc, p.ls[j]);
            let start = p.s[j].max(l.time + drive);
            let mut options: [Option<(i64, i64, f64, bool)>; 2] = [None, None];
            if start <= p.e[j] {
                let energy = battery.map(|b| {
                    l.energy - b.drive_per_s * drive as f64 - b.task_per_s * p.d[j] as f64
                });
                if battery.is_none_or(|b| energy.unwrap_or(0.0) >= b.reserve - ENERGY_EPS) {
                    options[0] = Some((start, drive, energy.unwrap_or(0.0), false));
                }
            }
            if let Some(b) = battery {
                let to_dock = p.travel(loc, b.dock);
                let at_dock = l.energy - b.drive_per_s * to_dock as f64;
                if at_dock >= b.reserve - ENERGY_EPS && at_dock < b.capacity - ENERGY_EPS {
                    let leave =
                        l.time + to_dock + ((b.capacity - at_dock) / b.charge_per_s).ceil() as i64;
                    let drive2 = p.travel(b.dock, p.ls[j]);
                    let start2 = p.s[j].max(leave + drive2);
                    let energy2 =
                        b.capacity - b.drive_per_s * drive2 as f64 - b.task_per_s * p.d[j] as f64;
                    if start2 <= p.e[j] && energy2 >= b.reserve - ENERGY_EPS {
                        options[1] = Some((start2, to_dock + drive2, energy2, true));
                    }
                }
            }
            for (start, drive, energy, charged) in options.into_iter().flatten() {
                let child = Label {
                    time: start + p.d[j],
                    cost: l.cost + self.w.start[j] * start + self.w.travel * drive,
                    energy,
                    parent: li,
                    task: j as u8,
                    robot: r as u8,
                    charged,
                };
                let cmask = mask | (1 << j);
                if !self.lb_ok(cmask, r, j, &child) {
                    continue;
                }
                let slot = next.entry(key(cmask, j)).or_default();
                if let Some(id) = self.insert_pareto(slot, child) {
                    self.note(id, cmask);
                }
            }
        }
    }

    /// Inserts unless dominated; drops the labels it dominates. Returns the new label's id.
    fn insert_pareto(&mut self, slot: &mut Vec<u32>, c: Label) -> Option<u32> {
        let batt = self.p.robots[c.robot as usize].battery.is_some();
        for &o in slot.iter() {
            let o = &self.arena[o as usize];
            if o.time <= c.time && o.cost <= c.cost && (!batt || o.energy >= c.energy - ENERGY_EPS)
            {
                return None;
            }
        }
        let arena = &self.arena;
        slot.retain(|&o| {
            let o = &arena[o as usize];
            !(c.time <= o.time && c.cost <= o.cost && (!batt || c.energy >= o.energy - ENERGY_EPS))
        });
        let id = self.arena.len() as u32;
        self.arena.push(c);
        slot.push(id);
        Some(id)
    }

    /// Robot-switch states differ only in cost: keep the cheapest.
    fn insert_min_cost(&mut self, slot: &mut Vec<u32>, c: Label) {
        if let Some(&o) = slot.first() {
            if self.arena[o as usize].cost <= c.cost {
                return;
            }
            self.arena[o as usize] = c;
        } else {
            let id = self.arena.len() as u32;
            self.arena.push(c);
            slot.push(id);
        }
    }

    fn reconstruct(&self, mut li: u32) -> Plan {
        let p = self.p;
        let mut chain = Vec::new();
        while li != u32::MAX {
            chain.push(li);
            li = self.arena[li as usize].parent;
        }
        chain.reverse();
        let mut plan = Plan::empty(p.robots.len());
        for w in 1..chain.len() {
            let prev = self.arena[chain[w - 1] as usize];
            let l = self.arena[chain[w] as usize];
            if l.task as usize == NONE {
                continue;
            }
            let r = l.robot as usize;
            let j = l.task as usize;
            if l.charged {
                let b = p.robots[r]
                    .battery
                    .as_ref()
                    .expect("charged label has a battery");
                let from = if prev.task as usize == NONE {
                    p.robots[r].location
                } else {
                    p.le[prev.task as usize]
                };
                let to_dock = p.travel(from, b.dock);
                let at_dock = prev.energy - b.drive_per_s * to_dock as f64;
                let arrive = prev.time + to_dock;
                let leave = arrive + ((b.capacity - at_dock) / b.charge_per_s).ceil() as i64;
                plan.routes[r].push(Step::Charge {
                    start_s: arrive,
                    end_s: leave,
                });
            }
            plan.routes[r].push(Step::Task {
                task: j,
                start_s: l.time - p.d[j],
            });
        }
        plan
    }
}

/// Can preemptive jobs (release, processing, deadline) on one machine all meet their deadlines?
/// Earliest-deadline-first decides it exactly (Horn); a no means no schedule at all.
pub fn edf_feasible(jobs: &mut [(i64, i64, i64)]) -> bool {
    jobs.sort_unstable();
    let n = jobs.len();
    let mut remaining: Vec<i64> = jobs.iter().map(|j| j.1).collect();
    let mut left = remaining.iter().filter(|&&r| r > 0).count();
    if jobs.iter().any(|j| j.1 == 0 && j.0 > j.2) {
        return false;
    }
    let mut next = 0;
    let mut t = jobs.first().map(|j| j.0).unwrap_or(0);
    while left > 0 {
        while next < n && jobs[next].0 <= t {
            next += 1;
        }
        let Some(k) = (0..next)
            .filter(|&k| remaining[k] > 0)
            .min_by_key(|&k| jobs[k].2)
        else {
            t = jobs[next].0;
            continue;
        };
        let horizon = if next < n { jobs[next].0 } else { i64::MAX };
        let run = remaining[k].min(horizon - t);
        t += run;
        remaining[k] -= run;
        if remaining[k] == 0 {
            if t > jobs[k].2 {
                return false;
            }
            left -= 1;
        }
    }
    true
}

/// Minimum Σ completion times of preemptive jobs (release, processing) on one machine (SRPT).
pub fn srpt_sum_completion(jobs: &mut [(i64, i64)]) -> i64 {
    jobs.sort_unstable();
    let n = jobs.len();
    if n == 0 {
        return 0;
    }
    let mut remaining: Vec<i64> = jobs.iter().map(|j| j.1).collect();
    let (mut done, mut next, mut total) = (0, 0, 0);
    let mut t = jobs[0].0;
    for (k, j) in jobs.iter().enumerate() {
        if remaining[k] == 0 {
            total += j.0;
            done += 1;
        }
    }
    while done < n {
        while next < n && jobs[next].0 <= t {
            next += 1;
        }
        // Shortest remaining among released and unfinished; idle until the next release if none.
        let Some(k) = (0..next)
            .filter(|&k| remaining[k] > 0)
            .min_by_key(|&k| remaining[k])
        else {
            t = jobs[next].0;
            continue;
        };
        let horizon = if next < n { jobs[next].0 } else { i64::MAX };
        let run = remaining[k].min(horizon - t);
        t += run;
        remaining[k] -= run;
        if remaining[k] == 0 {
            total += t;
            done += 1;
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srpt_matches_hand_computation() {
        // Job A (0, 10), job B (2, 2): A runs 0..2, B 2..4, A 4..12 → 4 + 12.
        assert_eq!(srpt_sum_completion(&mut [(0, 10), (2, 2)]), 16);
        // Idle gap before the second job.
        assert_eq!(srpt_sum_completion(&mut [(0, 1), (5, 1)]), 1 + 6);
    }

    #[test]
    fn edf_finds_overload() {
        assert!(edf_feasible(&mut [(0, 10, 10), (0, 5, 20)]));
        assert!(!edf_feasible(&mut [(0, 10, 10), (0, 5, 14)]));
        // A late release that still fits after an idle gap.
        assert!(edf_feasible(&mut [(0, 2, 3), (10, 2, 12)]));
    }
}
