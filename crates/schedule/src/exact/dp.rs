//! The DP's labels: how one is made at a robot's start, extended by a task (with or without a
//! charge first), pruned by the lower bounds, dominated by another of its state, and read back
//! into a plan. [`super`] drives the layers; this module knows one label and its state at a time.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use crate::bounds::{
    cheapest_drive_in, edf_jobs, floor_bound, mean_busy_sum, smith_jobs, srpt_jobs, Job,
};
use crate::outcome::Weights;
use crate::problem::{Problem, NO_LOCATION};
use crate::solution::{Plan, Step, ENERGY_EPS};

/// The last task of a label at a robot's start (none yet).
const NONE: usize = 255;

#[derive(Clone, Copy, Debug)]
pub(super) struct Label {
    /// When the robot is free after its last task (or its `available_s` with no task yet).
    time: i64,
    pub(super) cost: i64,
    energy: f64,
    parent: u32,
    /// The last task, or NONE at a robot's start.
    task: u8,
    robot: u8,
    /// Charged at the dock just before `task`.
    charged: bool,
}

/// FxHash-style hasher: the keys are already well-mixed integers.
#[derive(Default)]
pub(super) struct KeyHasher(u64);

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

/// Per robot: tasks-done mask → the labels of that state.
pub(super) type StateMap = HashMap<u64, Vec<u32>, BuildHasherDefault<KeyHasher>>;

/// One DP run: the tables it prunes with, every label made so far and the best found.
pub(super) struct Dp<'a> {
    pub(super) p: &'a Problem,
    w: &'a Weights,
    /// Every task done.
    pub(super) full: u64,
    required: u64,
    pub(super) partial: bool,
    /// later_first[r][k]: earliest start of k as first task of a robot after r (i64::MAX: none).
    later_first: Vec<Vec<i64>>,
    /// Cheapest drive into task k's start from anywhere it could come from.
    min_in: Vec<i64>,
    /// pred[k]: (drive, j) from the end of task j ≠ k to the start of k, cheapest first.
    pred: Vec<Vec<(i64, u8)>>,
    all_unit: bool,
    battery: Vec<bool>,
    pub(super) arena: Vec<Label>,
    ub: i64,
    pub(super) best: Option<u32>,
    pub(super) best_served: (u32, i64),
    jobs: Vec<Job>,
    rem: Vec<i64>,
    /// later_in[r][k]: cheapest drive into k from the location of a robot after r.
    later_in: Vec<Vec<i64>>,
    pjobs: Vec<(i64, i64)>,
    machines: Vec<i64>,
}

impl<'a> Dp<'a> {
    /// A run with no labels yet; `incumbent_cost` (ignored in partial mode) prunes from the start.
    pub(super) fn new(
        p: &'a Problem,
        w: &'a Weights,
        required: u64,
        partial: bool,
        incumbent_cost: Option<i64>,
    ) -> Dp<'a> {
        let n = p.n;
        let nr = p.robots.len();
        let full = if n == 0 { 0 } else { u64::MAX >> (64 - n) };
        let ub = if partial {
            i64::MAX
        } else {
            incumbent_cost.unwrap_or(i64::MAX)
        };
        Dp {
            p,
            w,
            full,
            required: required & full,
            partial,
            later_first: later_first_starts(p),
            min_in: cheapest_drive_in(p),
            pred: predecessors(p),
            all_unit: w.travel == 0 && w.start.iter().all(|&x| x == 1),
            battery: p.robots.iter().map(|r| r.battery.is_some()).collect(),
            arena: Vec::new(),
            ub,
            best: None,
            best_served: (0, i64::MAX),
            jobs: Vec::with_capacity(n),
            rem: Vec::with_capacity(n),
            later_in: later_drives_in(p),
            pjobs: Vec::with_capacity(n),
            machines: Vec::with_capacity(nr),
        }
    }

    /// The first layer: the first robot at its start with nothing done, if that can lead
    /// anywhere.
    pub(super) fn root_layer(&mut self) -> Vec<StateMap> {
        let mut cur: Vec<StateMap> = (0..self.p.robots.len())
            .map(|_| StateMap::default())
            .collect();
        let root = self.start_label(0, 0, u32::MAX);
        if self.cheap_ok(0, 0, NONE, &root) {
            self.arena.push(root);
            cur[0].insert(0, vec![0]);
            self.note(0, 0);
        }
        cur
    }

    /// Expands label `li` (of state `mask` on robot r) into `next`, and, when there is a later
    /// robot, closes robot r there and starts that robot in `later` (the same layer).
    pub(super) fn advance(
        &mut self,
        mask: u64,
        r: usize,
        li: u32,
        next: &mut StateMap,
        later: Option<&mut StateMap>,
    ) {
        let l = self.arena[li as usize];
        if mask == self.full || (!self.partial && l.cost >= self.ub) {
            return;
        }
        let last = l.task as usize;
        if !self.deep_ok(mask, r, last, &l) {
            return;
        }
        self.expand(mask, r, last, li, &l, next);
        if let Some(later) = later {
            let s = self.start_label(r + 1, l.cost, li);
            if self.cheap_ok(mask, r + 1, NONE, &s) {
                let slot = later.entry(mask).or_default();
                self.insert_pareto(slot, s);
            }
        }
    }
}

/// later_first[r][k]: earliest start of task k as the first task of a robot after r.
fn later_first_starts(p: &Problem) -> Vec<Vec<i64>> {
    let (n, nr) = (p.n, p.robots.len());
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
    later_first
}

/// pred[k]: (drive, j) from the end of every other task j to the start of k, cheapest first.
fn predecessors(p: &Problem) -> Vec<Vec<(i64, u8)>> {
    let n = p.n;
    (0..n)
        .map(|k| {
            let mut v: Vec<(i64, u8)> = (0..n)
                .filter(|&j| j != k)
                .map(|j| (p.travel(p.le[j], p.ls[k]), j as u8))
                .collect();
            v.sort_unstable();
            v
        })
        .collect()
}

/// later_in[r][k]: cheapest drive into task k from the location of a robot after r.
fn later_drives_in(p: &Problem) -> Vec<Vec<i64>> {
    let nr = p.robots.len();
    (0..nr)
        .map(|r| {
            (0..p.n)
                .map(|k| {
                    p.robots[r + 1..]
                        .iter()
                        .map(|rb| p.travel(rb.location, p.ls[k]))
                        .min()
                        .unwrap_or(i64::MAX)
                })
                .collect()
        })
        .collect()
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

    /// The checks made when a label is created (O(remaining tasks)). Returns the lower bound on
    /// the cost of any complete schedule through it, or None if there is none (or none better
    /// than the incumbent).
    fn cheap_bound(&self, mask: u64, r: usize, last: usize, l: &Label) -> Option<i64> {
        let p = self.p;
        let loc = self.loc(r, last);
        let need = if self.partial {
            self.required
        } else {
            self.full
        };
        let mut rest = need & !mask;
        let mut lb = l.cost;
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
                return None;
            }
            if !self.partial {
                lb = lb.saturating_add(self.w.start[k].saturating_mul(earliest));
                lb = lb.saturating_add(self.w.travel * self.min_in[k]);
            }
        }
        if !self.partial && lb >= self.ub {
            return None;
        }
        Some(lb)
    }

    fn cheap_ok(&self, mask: u64, r: usize, last: usize, l: &Label) -> bool {
        self.cheap_bound(mask, r, last, l).is_some()
    }

    /// The checks made when a label is expanded (it survived its layer): the cheap ones again
    /// (the incumbent may have improved) and, on the last robot, the one-machine bounds.
    fn deep_ok(&mut self, mask: u64, r: usize, last: usize, l: &Label) -> bool {
        self.partial || self.deep_bound(mask, r, last, l).is_some()
    }

    /// The strongest lower bound through this label; None if it cannot lead to a (better)
    /// complete schedule. Not for partial mode.
    fn deep_bound(&mut self, mask: u64, r: usize, last: usize, l: &Label) -> Option<i64> {
        let cheap = self.cheap_bound(mask, r, last, l)?;
        let remaining = (self.full & !mask).count_ones();
        if remaining < 2 {
            return Some(cheap);
        }
        if r + 1 < self.p.robots.len() {
            if !self.all_unit {
                return Some(cheap);
            }
            let lb = l
                .cost
                .saturating_add(self.parallel_bound(mask, r, last, l))
                .max(cheap);
            return (lb < self.ub).then_some(lb);
        }
        let loc = self.loc(r, last);
        let durations = self.fill_jobs(mask, loc, l.time);
        if !edf_jobs(&mut self.jobs, &mut self.rem) {
            return None;
        }
        if !self.all_unit {
            return Some(cheap);
        }
        let srpt = srpt_jobs(&mut self.jobs, &mut self.rem);
        let t0 = self.jobs.iter().map(|j| j.release).min().unwrap_or(l.time);
        let smith = smith_jobs(&mut self.jobs, t0)?;
        let lb = l
            .cost
            .saturating_add(srpt.max(smith) - durations)
            .max(cheap);
        (lb < self.ub).then_some(lb)
    }

    /// Σ starts of the remaining tasks when robot r (free at l.time) and the later robots share
    /// them: the mean-busy-time bound ([`mean_busy_sum`]) with robot r and every later robot
    /// as machines from the times they are free.
    fn parallel_bound(&mut self, mask: u64, r: usize, last: usize, l: &Label) -> i64 {
        let p = self.p;
        let loc = self.loc(r, last);
        let rest_all = self.full & !mask;
        let mut rest = rest_all;
        self.pjobs.clear();
        let mut extra = 0;
        while rest != 0 {
            let k = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let here = p.travel(loc, p.ls[k]);
            let arrive = l.time.saturating_add(here);
            let own = if p.allowed(r, k) && arrive <= p.e[k] {
                arrive.max(p.s[k])
            } else {
                i64::MAX
            };
            let earliest = own.min(self.later_first[r][k]);
            let m = self.cheapest_in(k, here.min(self.later_in[r][k]), rest_all);
            if m + p.d[k] == 0 {
                extra += earliest;
            } else {
                self.pjobs.push((earliest - m, m + p.d[k]));
                // Σ starts = Σ (mean busy time − proc/2 + drive).
                extra += m;
            }
        }
        self.machines.clear();
        self.machines.push(l.time);
        self.machines
            .extend(p.robots[r + 1..].iter().map(|rb| rb.available_s));
        let procs: i64 = self.pjobs.iter().map(|j| j.1).sum();
        let m = mean_busy_sum(&mut self.pjobs, &mut self.machines);
        floor_bound(m - procs as f64 / 2.0) + extra
    }

    /// The cheapest drive into task k: `bound` (from where the robot is, or a later robot),
    /// or less from the end of a task in `rest` (the tasks still to do).
    fn cheapest_in(&self, k: usize, bound: i64, rest: u64) -> i64 {
        for &(t, j) in &self.pred[k] {
            if t >= bound {
                break;
            }
            if rest & (1 << j) != 0 {
                return t;
            }
        }
        bound
    }

    /// The remaining tasks as one-machine jobs for the last robot, free at `time` at `loc`:
    /// each covers its cheapest incoming drive (from `loc` or a remaining task) and its
    /// duration. Returns Σ durations.
    fn fill_jobs(&mut self, mask: u64, loc: usize, time: i64) -> i64 {
        let p = self.p;
        self.jobs.clear();
        let rest_all = self.full & !mask;
        let mut rest = rest_all;
        let mut durations = 0;
        while rest != 0 {
            let k = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let here = p.travel(loc, p.ls[k]);
            let m = self.cheapest_in(k, here, rest_all);
            let release = p.s[k].max(time + here) - m;
            self.jobs.push(Job {
                release,
                proc: m + p.d[k],
                due: p.e[k] + p.d[k],
            });
            durations += p.d[k];
        }
        durations
    }

    fn dominates(&self, a: &Label, b: &Label) -> bool {
        let batt = self.battery[b.robot as usize];
        if a.task == b.task {
            return a.time <= b.time
                && a.cost <= b.cost
                && (!batt || a.energy >= b.energy - ENERGY_EPS);
        }
        if batt {
            return false;
        }
        let r = b.robot as usize;
        let (la, lb) = (self.loc(r, a.task as usize), self.loc(r, b.task as usize));
        if la == NO_LOCATION || lb == NO_LOCATION {
            return false;
        }
        let t = self.p.travel(la, lb);
        a.time.saturating_add(t) <= b.time && a.cost.saturating_add(self.w.travel * t) <= b.cost
    }

    /// Inserts unless dominated; drops the labels it dominates. Returns the new label's id.
    fn insert_pareto(&mut self, slot: &mut Vec<u32>, c: Label) -> Option<u32> {
        if slot
            .iter()
            .any(|&o| self.dominates(&self.arena[o as usize], &c))
        {
            return None;
        }
        slot.retain(|&o| !self.dominates(&c, &self.arena[o as usize]));
        let id = self.arena.len() as u32;
        self.arena.push(c);
        slot.push(id);
        Some(id)
    }

    /// Beam search: keeps only the `width` labels of the layer with the least cost + bound.
    /// Ranked by the cheap bound first, then the best 4 × width by the deep one.
    pub(super) fn keep_best(&mut self, cur: &mut [StateMap], width: usize) {
        let mut all: Vec<(i64, usize, u64, u32)> = Vec::new();
        for (r, states) in cur.iter().enumerate() {
            for (&mask, labels) in states {
                for &li in labels {
                    let l = &self.arena[li as usize];
                    if let Some(lb) = self.cheap_bound(mask, r, l.task as usize, l) {
                        all.push((lb, r, mask, li));
                    }
                }
            }
        }
        if all.len() <= width {
            return;
        }
        if all.len() > 4 * width {
            all.select_nth_unstable(4 * width - 1);
            all.truncate(4 * width);
        }
        all.retain_mut(|(lb, r, mask, li)| {
            let l = self.arena[*li as usize];
            match self.deep_bound(*mask, *r, l.task as usize, &l) {
                Some(b) => {
                    *lb = b;
                    true
                }
                None => false,
            }
        });
        if all.len() > width {
            all.select_nth_unstable(width - 1);
            all.truncate(width);
        }
        for states in cur.iter_mut() {
            states.clear();
        }
        for (_, r, mask, li) in all {
            cur[r].entry(mask).or_default().push(li);
        }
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
        let mut rest = self.full & !mask;
        while rest != 0 {
            let j = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if !p.allowed(r, j) {
                continue;
            }
            for (start, drive, energy, charged) in self.ways_to(r, j, loc, l).into_iter().flatten()
            {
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
                if !self.cheap_ok(cmask, r, j, &child) {
                    continue;
                }
                let slot = next.entry(cmask).or_default();
                if let Some(id) = self.insert_pareto(slot, child) {
                    self.note(id, cmask);
                }
            }
        }
    }

    /// The ways robot r, free at `l` at `loc`, can do task j next: straight there, and (with a
    /// battery) via a full charge at its dock; each as (start, empty driving, energy after,
    /// charged), None where the window or the reserve forbids it.
    fn ways_to(
        &self,
        r: usize,
        j: usize,
        loc: usize,
        l: &Label,
    ) -> [Option<(i64, i64, f64, bool)>; 2] {
        let p = self.p;
        let battery = p.robots[r].battery.as_ref();
        let drive = p.travel(loc, p.ls[j]);
        let start = p.s[j].max(l.time + drive);
        let mut options: [Option<(i64, i64, f64, bool)>; 2] = [None, None];
        if start <= p.e[j] {
            let energy = battery
                .map(|b| l.energy - b.drive_per_s * drive as f64 - b.task_per_s * p.d[j] as f64);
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
        options
    }

    pub(super) fn reconstruct(&self, mut li: u32) -> Plan {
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
