//! The exact combinatorial solver: label-setting dynamic programming over task subsets.
//!
//! A state is (tasks done, current robot); each of its labels records the last task, the time
//! the robot is free, the cost so far and the battery charge. Robots are filled one after
//! another, so a path through the states is a complete multi-robot schedule (a "switch" closes
//! robot r and starts robot r+1 at its location and time). Every task starts as early as its
//! window and the drive allow (with windows on starts, a left-shifted schedule is never worse
//! for Σ starts, travel or feasibility), so dropping dominated labels is exact. A label is
//! dominated by another of the same state that ends at the same task no later, no dearer and no
//! emptier, or — without a battery — by one that ends at another task a and could drive from
//! there to this label's end location b and still be no later (free time + travel(a, b)) and
//! no dearer (cost + travel weight × travel(a, b)): by the triangle inequality it can copy
//! every continuation. Layers are processed by subset size.
//!
//! Pruning, all exact. When a label is made: it dies when some task not yet done can no longer
//! start in its window — neither by this robot from here nor by any later robot — or when its
//! cost plus Σ over the remaining tasks of (weight × earliest possible start + travel weight ×
//! cheapest incoming drive) reaches the incumbent. When it survives its layer and is expanded,
//! on the last robot: the remaining tasks as one-machine jobs (each its cheapest incoming drive
//! from the remaining tasks or here, plus its duration; released at its earliest start minus
//! that drive; due by e + d) must pass Horn's preemptive earliest-deadline-first test, and for
//! Σ starts the cost plus the larger of two one-machine bounds must stay below the incumbent:
//! the preemptive SRPT bound (release dates, no deadlines) and Smith's backward rule (deadlines,
//! every job released at the earliest release — 1|d̄|ΣC is solved exactly by it). The
//! incumbent comes from the heuristic's construction and descent and from a beam search over the
//! same states (a few best labels per layer), both run first.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::time::Instant;

use crate::problem::{Problem, NO_LOCATION};
use crate::solution::{Plan, Status, Step, ENERGY_EPS};
use crate::solve::{Outcome, Weights};

/// Largest task count the subset masks hold.
pub const MAX_TASKS: usize = 56;

/// Labels kept at most (about 32 bytes each) before the search stops undecided: memory control.
pub const MAX_LABELS: usize = 24_000_000;

/// Labels the first, small DP run of [`solve`] may keep.
pub const FIRST_LABELS: usize = 4096;

/// Longest local search [`solve`] runs for an incumbent with several robots (at most a tenth
/// of the time limit).
pub const MULTI_ROBOT_SEARCH: std::time::Duration = std::time::Duration::from_millis(100);

/// Labels kept per layer by the beam search that seeds the incumbent, and by the second, wider
/// one run when the first finds nothing.
pub const BEAM_WIDTH: usize = 64;
pub const BEAM_WIDTH_WIDE: usize = 512;

const NONE: usize = 255;

#[derive(Clone, Copy, Debug)]
struct Label {
    /// When the robot is free after its last task (or its `available_s` with no task yet).
    time: i64,
    cost: i64,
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

/// Per robot: tasks-done mask → the labels of that state.
type StateMap = HashMap<u64, Vec<u32>, BuildHasherDefault<KeyHasher>>;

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

/// A remaining task as a one-machine job.
#[derive(Clone, Copy, Debug)]
struct Job {
    release: i64,
    proc: i64,
    due: i64,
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
    /// pred[k]: (drive, j) from the end of task j ≠ k to the start of k, cheapest first.
    pred: Vec<Vec<(i64, u8)>>,
    all_unit: bool,
    battery: Vec<bool>,
    arena: Vec<Label>,
    ub: i64,
    best: Option<u32>,
    best_served: (u32, i64),
    jobs: Vec<Job>,
    rem: Vec<i64>,
    /// later_in[r][k]: cheapest drive into k from the location of a robot after r.
    later_in: Vec<Vec<i64>>,
    pjobs: Vec<(i64, i64)>,
    machines: Vec<i64>,
}

/// Why a run stopped before finishing.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Stop {
    Finished,
    Deadline,
    Memory,
}

/// Solves with the instance's own objective.
///
/// First the DP with the heuristic's quick incumbent and a small label budget: most infeasible
/// and easy instances finish within it. Otherwise beam searches (and, with several robots, a
/// short local search) improve the incumbent and the DP runs again in full.
pub fn solve(p: &Problem, deadline: Instant) -> Outcome {
    let w = Weights::of(p);
    let all = (1u64 << p.n.min(63)) - 1;
    let config = |incumbent| Config {
        weights: &w,
        incumbent,
        partial: false,
        required: all,
    };
    let mut incumbent = crate::heuristic::quick(p, &w, deadline);
    let (first, stop) = search(p, &config(incumbent.clone()), deadline, None, FIRST_LABELS);
    let (r, mut labels) = if stop == Stop::Memory {
        // With several robots the beam (robots filled one after another) is a poor guide; a
        // short run of the heuristic's local search finds far better schedules there.
        if p.robots.len() > 1 {
            let budget = deadline
                .saturating_duration_since(Instant::now())
                .div_f64(10.0)
                .min(MULTI_ROBOT_SEARCH);
            let (out, _) = crate::heuristic::search(p, &w, Instant::now() + budget, None);
            if let (Some(plan), Some(c)) = (out.plan, out.objective) {
                if incumbent.as_ref().is_none_or(|(_, b)| c < *b) {
                    incumbent = Some((plan, c));
                }
            }
        }
        // A narrow beam first; a wide one if it found nothing (tight instances, where a good
        // incumbent matters most).
        for width in [BEAM_WIDTH, BEAM_WIDTH_WIDE] {
            if let Some((plan, c)) = beam(p, &w, width, deadline) {
                if incumbent.as_ref().is_none_or(|(_, b)| c < *b) {
                    incumbent = Some((plan, c));
                }
                break;
            }
        }
        let labels = first.labels;
        (run(p, &config(incumbent), deadline), labels)
    } else {
        (first, 0)
    };
    labels += r.labels;
    Outcome {
        status: r.status,
        plan: r.plan,
        objective: r.cost,
        bound: None,
        nodes: labels,
    }
}

/// A schedule from a beam search over the DP's states: per layer only the `width` labels with
/// the smallest cost plus lower bound survive. A heuristic (no proof); None if it found nothing.
pub fn beam(p: &Problem, w: &Weights, width: usize, deadline: Instant) -> Option<(Plan, i64)> {
    let cfg = Config {
        weights: w,
        incumbent: None,
        partial: false,
        required: u64::MAX,
    };
    let (r, _) = search(p, &cfg, deadline, Some(width.max(1)), MAX_LABELS);
    r.plan.zip(r.cost)
}

/// Runs the DP. Returns Unknown (or Feasible with the incumbent) past the deadline.
pub fn run(p: &Problem, cfg: &Config, deadline: Instant) -> DpResult {
    search(p, cfg, deadline, None, MAX_LABELS).0
}

/// The DP (or, with `beam`, a beam search over its states), keeping at most `max_labels`.
fn search(
    p: &Problem,
    cfg: &Config,
    deadline: Instant,
    beam: Option<usize>,
    max_labels: usize,
) -> (DpResult, Stop) {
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
        let r = DpResult {
            status,
            plan,
            cost,
            served: 0,
            labels: 0,
        };
        return (r, Stop::Finished);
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
    let pred = (0..n)
        .map(|k| {
            let mut v: Vec<(i64, u8)> = (0..n)
                .filter(|&j| j != k)
                .map(|j| (p.travel(p.le[j], p.ls[k]), j as u8))
                .collect();
            v.sort_unstable();
            v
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
        pred,
        all_unit: cfg.weights.travel == 0 && cfg.weights.start.iter().all(|&x| x == 1),
        battery: p.robots.iter().map(|r| r.battery.is_some()).collect(),
        arena: Vec::new(),
        ub: cfg.incumbent.as_ref().map(|(_, c)| *c).unwrap_or(i64::MAX),
        best: None,
        best_served: (0, i64::MAX),
        jobs: Vec::with_capacity(n),
        rem: Vec::with_capacity(n),
        later_in: (0..nr)
            .map(|r| {
                (0..n)
                    .map(|k| {
                        p.robots[r + 1..]
                            .iter()
                            .map(|rb| p.travel(rb.location, p.ls[k]))
                            .min()
                            .unwrap_or(i64::MAX)
                    })
                    .collect()
            })
            .collect(),
        pjobs: Vec::with_capacity(n),
        machines: Vec::with_capacity(nr),
    };
    if cfg.partial {
        dp.ub = i64::MAX;
    }
    // A zero objective with a known schedule is already optimal.
    let zero = cfg.weights.is_zero();
    if zero && !cfg.partial {
        if let Some((plan, c)) = &cfg.incumbent {
            let r = DpResult {
                status: Status::Optimal,
                plan: Some(plan.clone()),
                cost: Some(*c),
                served: full,
                labels: 0,
            };
            return (r, Stop::Finished);
        }
    }
    let mut cur: Vec<StateMap> = (0..nr).map(|_| StateMap::default()).collect();
    let root = dp.start_label(0, 0, u32::MAX);
    if dp.cheap_ok(0, 0, NONE, &root) {
        dp.arena.push(root);
        cur[0].insert(0, vec![0]);
        dp.note(0, 0);
    }
    let mut stop = Stop::Finished;
    let mut steps: u64 = 0;
    'layers: for _layer in 0..=n {
        let mut next: Vec<StateMap> = (0..nr).map(|_| StateMap::default()).collect();
        let mut any = false;
        if let Some(width) = beam {
            dp.keep_best(&mut cur, width);
        }
        for r in 0..nr {
            let states: Vec<(u64, Vec<u32>)> = cur[r].drain().collect();
            for (mask, labels) in states {
                for li in labels {
                    any = true;
                    steps += 1;
                    if steps.is_multiple_of(1024) && Instant::now() > deadline {
                        stop = Stop::Deadline;
                        break 'layers;
                    }
                    if dp.arena.len() > max_labels {
                        stop = Stop::Memory;
                        break 'layers;
                    }
                    let l = dp.arena[li as usize];
                    if mask == full || (!dp.partial && l.cost >= dp.ub) {
                        continue;
                    }
                    let last = l.task as usize;
                    if !dp.deep_ok(mask, r, last, &l) {
                        continue;
                    }
                    dp.expand(mask, r, last, li, &l, &mut next[r]);
                    if r + 1 < nr {
                        let s = dp.start_label(r + 1, l.cost, li);
                        if dp.cheap_ok(mask, r + 1, NONE, &s) {
                            let slot = cur[r + 1].entry(mask).or_default();
                            dp.insert_pareto(slot, s);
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
    // A beam search proves nothing: what it did not find may still exist.
    let unproven = stop != Stop::Finished || beam.is_some();
    if dp.partial {
        let (status, plan) = match dp.best {
            Some(b) => (
                if unproven {
                    Status::Feasible
                } else {
                    Status::Optimal
                },
                Some(dp.reconstruct(b)),
            ),
            None => (
                if unproven {
                    Status::Unknown
                } else {
                    Status::Infeasible
                },
                None,
            ),
        };
        let served = plan.as_ref().map(served_mask).unwrap_or(0);
        let cost = plan.as_ref().map(|_| dp.best_served.1);
        let r = DpResult {
            status,
            plan,
            cost,
            served,
            labels,
        };
        return (r, stop);
    }
    let status_found = if unproven {
        Status::Feasible
    } else {
        Status::Optimal
    };
    let r = match (dp.best, &cfg.incumbent) {
        (Some(b), _) => DpResult {
            status: status_found,
            plan: Some(dp.reconstruct(b)),
            cost: Some(dp.arena[b as usize].cost),
            served: full,
            labels,
        },
        (None, Some((plan, c))) => DpResult {
            status: status_found,
            plan: Some(plan.clone()),
            cost: Some(*c),
            served: full,
            labels,
        },
        (None, None) => DpResult {
            status: if unproven {
                Status::Unknown
            } else {
                Status::Infeasible
            },
            plan: None,
            cost: None,
            served: 0,
            labels,
        },
    };
    (r, stop)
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
            let mut m = here.min(self.later_in[r][k]);
            for &(t, j) in &self.pred[k] {
                if t >= m {
                    break;
                }
                if rest_all & (1 << j) != 0 {
                    m = t;
                    break;
                }
            }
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
            let mut m = here;
            for &(t, j) in &self.pred[k] {
                if t >= m {
                    break;
                }
                if rest_all & (1 << j) != 0 {
                    m = t;
                    break;
                }
            }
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
    fn keep_best(&mut self, cur: &mut [StateMap], width: usize) {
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

/// Rounds a float lower bound down, with a margin for rounding errors.
pub(crate) fn floor_bound(x: f64) -> i64 {
    (x - 1e-9 * x.abs() - 1e-6).floor() as i64
}

/// A lower bound on Σ mean busy times of non-preemptive jobs (release, processing > 0) on
/// parallel machines free from the given times: relax to one machine that works at rate (number
/// of machines free by then) and may split that rate among jobs; a job's mean busy time is the
/// processing-weighted mean time at which its work is done, so Σ_j (1/p_j) ∫ t ρ_j(t) dt is
/// minimised by always working on the released job with the shortest total processing (an
/// exchange argument). For any real schedule, M_j = start + p_j / 2. Sorts both slices.
pub(crate) fn mean_busy_sum(jobs: &mut [(i64, i64)], machines: &mut [i64]) -> f64 {
    if jobs.is_empty() || machines.is_empty() {
        return 0.0;
    }
    jobs.sort_unstable();
    machines.sort_unstable();
    // Times relative to the first release keep the squares small.
    let base = jobs[0].0;
    let rel = |t: i64| (t.max(base) - base) as f64;
    let n = jobs.len();
    let mut rem: Vec<f64> = jobs.iter().map(|j| j.1 as f64).collect();
    let mut moment = vec![0.0f64; n];
    let (mut next_job, mut next_machine) = (0usize, 0usize);
    let mut done = 0;
    let mut t = 0.0f64;
    let mut cap = 0usize;
    while done < n {
        while next_job < n && rel(jobs[next_job].0) <= t {
            next_job += 1;
        }
        while next_machine < machines.len() && rel(machines[next_machine]) <= t {
            next_machine += 1;
            cap += 1;
        }
        let event = [
            (next_job < n).then(|| rel(jobs[next_job].0)),
            (next_machine < machines.len()).then(|| rel(machines[next_machine])),
        ]
        .into_iter()
        .flatten()
        .fold(f64::INFINITY, f64::min);
        let mut k = usize::MAX;
        for q in 0..next_job {
            if rem[q] > 0.0 && (k == usize::MAX || jobs[q].1 < jobs[k].1) {
                k = q;
            }
        }
        if k == usize::MAX || cap == 0 {
            t = event;
            continue;
        }
        let c = cap as f64;
        let finish = t + rem[k] / c;
        let t2 = finish.min(event);
        moment[k] += c * (t2 * t2 - t * t) / 2.0;
        if finish <= event {
            rem[k] = 0.0;
            done += 1;
        } else {
            rem[k] -= c * (t2 - t);
        }
        t = t2;
    }
    (0..n)
        .map(|k| moment[k] / jobs[k].1 as f64 + base as f64)
        .sum()
}

/// One machine that always runs the released, unfinished job of least `priority(job,
/// remaining)`, preempting at releases. `done(job, t)` is told each completion (zero-length
/// jobs complete at their release); false from it stops the run, which then returns false.
fn preemptive_run(
    jobs: &mut [Job],
    rem: &mut Vec<i64>,
    priority: impl Fn(&Job, i64) -> i64,
    mut done: impl FnMut(&Job, i64) -> bool,
) -> bool {
    jobs.sort_unstable_by_key(|j| j.release);
    let n = jobs.len();
    rem.clear();
    rem.extend(jobs.iter().map(|j| j.proc));
    let mut left = 0;
    for (k, j) in jobs.iter().enumerate() {
        if rem[k] == 0 {
            if !done(j, j.release) {
                return false;
            }
        } else {
            left += 1;
        }
    }
    let mut next = 0;
    let mut t = jobs.first().map(|j| j.release).unwrap_or(0);
    while left > 0 {
        while next < n && jobs[next].release <= t {
            next += 1;
        }
        let mut k = usize::MAX;
        for q in 0..next {
            if rem[q] > 0
                && (k == usize::MAX || priority(&jobs[q], rem[q]) < priority(&jobs[k], rem[k]))
            {
                k = q;
            }
        }
        if k == usize::MAX {
            t = jobs[next].release;
            continue;
        }
        let horizon = if next < n {
            jobs[next].release
        } else {
            i64::MAX
        };
        let run = rem[k].min(horizon - t);
        t += run;
        rem[k] -= run;
        if rem[k] == 0 {
            if !done(&jobs[k], t) {
                return false;
            }
            left -= 1;
        }
    }
    true
}

/// Horn's test: can the preemptive jobs all meet their due times? Earliest-deadline-first
/// decides it exactly; a no means no schedule at all.
fn edf_jobs(jobs: &mut [Job], rem: &mut Vec<i64>) -> bool {
    preemptive_run(jobs, rem, |j, _| j.due, |j, t| t <= j.due)
}

/// Minimum Σ completions of the preemptive jobs (releases, no deadlines), by SRPT.
fn srpt_jobs(jobs: &mut [Job], rem: &mut Vec<i64>) -> i64 {
    let mut total = 0;
    preemptive_run(
        jobs,
        rem,
        |_, remaining| remaining,
        |_, t| {
            total += t;
            true
        },
    );
    total
}

/// Minimum Σ completions of non-preemptive jobs all released at `t0` with deadlines
/// (1|d̄|ΣC), by Smith's backward rule: the last job is, among those due no earlier than the
/// total, one with the longest processing. None if the deadlines cannot all be met.
fn smith_jobs(jobs: &mut [Job], t0: i64) -> Option<i64> {
    let mut end = t0 + jobs.iter().map(|j| j.proc).sum::<i64>();
    let mut total = 0;
    let mut m = jobs.len();
    while m > 0 {
        let mut best = usize::MAX;
        for q in 0..m {
            if jobs[q].due >= end && (best == usize::MAX || jobs[q].proc > jobs[best].proc) {
                best = q;
            }
        }
        if best == usize::MAX {
            return None;
        }
        total += end;
        end -= jobs[best].proc;
        jobs.swap(best, m - 1);
        m -= 1;
    }
    Some(total)
}

/// Can preemptive jobs (release, processing, deadline) on one machine all meet their deadlines?
/// Earliest-deadline-first decides it exactly (Horn); a no means no schedule at all.
pub fn edf_feasible(jobs: &mut [(i64, i64, i64)]) -> bool {
    let mut js: Vec<Job> = jobs
        .iter()
        .map(|&(release, proc, due)| Job { release, proc, due })
        .collect();
    edf_jobs(&mut js, &mut Vec::new())
}

/// Minimum Σ completion times of preemptive jobs (release, processing) on one machine (SRPT).
pub fn srpt_sum_completion(jobs: &mut [(i64, i64)]) -> i64 {
    let mut js: Vec<Job> = jobs
        .iter()
        .map(|&(release, proc)| Job {
            release,
            proc,
            due: i64::MAX,
        })
        .collect();
    srpt_jobs(&mut js, &mut Vec::new())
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

    /// Minimum Σ completions over every order of non-preemptive jobs (release, proc, due)
    /// started no earlier than `t0`, or None if no order meets every due time.
    fn brute_sum_completion(jobs: &[Job], t0: i64, releases: bool) -> Option<i64> {
        fn go(jobs: &[Job], used: &mut Vec<bool>, t: i64, sum: i64, rel: bool) -> Option<i64> {
            if used.iter().all(|&u| u) {
                return Some(sum);
            }
            let mut best: Option<i64> = None;
            for k in 0..jobs.len() {
                if used[k] {
                    continue;
                }
                let start = if rel { t.max(jobs[k].release) } else { t };
                let end = start + jobs[k].proc;
                if end > jobs[k].due {
                    continue;
                }
                used[k] = true;
                if let Some(c) = go(jobs, used, end, sum + end, rel) {
                    best = Some(best.map_or(c, |b| b.min(c)));
                }
                used[k] = false;
            }
            best
        }
        go(jobs, &mut vec![false; jobs.len()], t0, 0, releases)
    }

    fn random_jobs(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<Job> {
        use rand::Rng;
        (0..n)
            .map(|_| {
                let release = rng.random_range(0..100);
                let proc = rng.random_range(0..40);
                Job {
                    release,
                    proc,
                    due: release + proc + rng.random_range(0..80),
                }
            })
            .collect()
    }

    #[test]
    fn smith_is_exact_and_srpt_a_bound() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut smith_infeasible, mut srpt_below) = (0, 0);
        for _ in 0..400 {
            let n = rng.random_range(1..=6usize);
            let mut jobs = random_jobs(&mut rng, n);
            let t0 = jobs.iter().map(|j| j.release).min().unwrap();
            // Smith's rule solves 1|d̄|ΣC exactly (all released at t0).
            let want = brute_sum_completion(&jobs, t0, false);
            assert_eq!(smith_jobs(&mut jobs.clone(), t0), want, "{jobs:?}");
            smith_infeasible += want.is_none() as usize;
            // With release dates and due times, both are lower bounds of the true optimum,
            // and Horn's test never refuses a set that has a schedule.
            if let Some(opt) = brute_sum_completion(&jobs, t0, true) {
                let srpt = srpt_jobs(&mut jobs, &mut Vec::new());
                assert!(srpt <= opt, "{jobs:?}: srpt {srpt} > {opt}");
                srpt_below += (srpt < opt) as usize;
                assert!(edf_jobs(&mut jobs, &mut Vec::new()), "{jobs:?}");
                if let Some(s) = smith_jobs(&mut jobs, t0) {
                    assert!(s <= opt);
                }
            }
        }
        assert!(
            smith_infeasible > 20 && srpt_below > 20,
            "{smith_infeasible} {srpt_below}"
        );
    }

    #[test]
    fn mean_busy_bound_holds_on_parallel_machines() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let mut tight = 0;
        for _ in 0..300 {
            let n = rng.random_range(1..=5usize);
            let m = rng.random_range(1..=3usize);
            let jobs: Vec<(i64, i64)> = (0..n)
                .map(|_| (rng.random_range(0..60), rng.random_range(1..40)))
                .collect();
            let machines: Vec<i64> = (0..m).map(|_| rng.random_range(0..30)).collect();
            // Every machine assignment and every order, each job as early as possible.
            let mut best = f64::INFINITY;
            let mut order: Vec<usize> = (0..n).collect();
            let mut perms = Vec::new();
            permute(&mut order, 0, &mut perms);
            for code in 0..m.pow(n as u32) {
                for perm in &perms {
                    let mut free = machines.clone();
                    let mut sum = 0.0;
                    for &j in perm {
                        let mc = (code / m.pow(j as u32)) % m;
                        let start = free[mc].max(jobs[j].0);
                        free[mc] = start + jobs[j].1;
                        sum += start as f64 + jobs[j].1 as f64 / 2.0;
                    }
                    best = best.min(sum);
                }
            }
            let bound = mean_busy_sum(&mut jobs.clone(), &mut machines.clone());
            assert!(
                bound <= best + 1e-6,
                "{jobs:?} on {machines:?}: {bound} > {best}"
            );
            tight += (bound > best - 1.0) as usize;
        }
        assert!(tight > 30, "{tight}");
    }

    fn permute(v: &mut Vec<usize>, k: usize, out: &mut Vec<Vec<usize>>) {
        if k == v.len() {
            out.push(v.clone());
            return;
        }
        for j in k..v.len() {
            v.swap(k, j);
            permute(v, k + 1, out);
            v.swap(k, j);
        }
    }

    #[test]
    fn beam_schedules_are_never_better_than_the_proof() {
        use crate::gen::{instance, standin_floor, SetSpec, Windows};
        let table = standin_floor();
        let mut spec = SetSpec::paper(Windows::Wide);
        spec.tasks = 10;
        let far = Instant::now() + std::time::Duration::from_secs(30);
        let mut found = 0;
        for k in 0..12 {
            let p = instance(&table, spec, 5, k).validate().unwrap();
            let w = Weights::of(&p);
            let exact = solve(&p, far);
            assert!(exact.status.decided());
            if let Some((plan, c)) = beam(&p, &w, 8, far) {
                assert_eq!(plan.cost(&p, p.objective), c);
                assert!(c >= exact.objective.expect("beam found a schedule"));
                found += 1;
            }
        }
        assert!(found >= 6, "{found}");
    }

    #[test]
    fn edf_finds_overload() {
        assert!(edf_feasible(&mut [(0, 10, 10), (0, 5, 20)]));
        assert!(!edf_feasible(&mut [(0, 10, 10), (0, 5, 14)]));
        // A late release that still fits after an idle gap.
        assert!(edf_feasible(&mut [(0, 2, 3), (10, 2, 12)]));
    }
}
