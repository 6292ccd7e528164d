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

mod dp;

use std::time::Instant;

use crate::outcome::{Outcome, Weights};
use crate::problem::Problem;
use crate::solution::{Plan, Status, Step};
use dp::{Dp, StateMap};

// The one-machine bounds used to live here; kept at their old path for callers.
pub use crate::bounds::{edf_feasible, srpt_sum_completion};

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
    let incumbent = crate::heuristic::quick(p, &w, deadline);
    let (first, stop) = search(p, &config(incumbent.clone()), deadline, None, FIRST_LABELS);
    let (r, mut labels) = if stop == Stop::Memory {
        let incumbent = improve_incumbent(p, &w, incumbent, deadline);
        (run(p, &config(incumbent), deadline), first.labels)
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

/// A better incumbent for the full DP run, when the small first run ran out of labels.
fn improve_incumbent(
    p: &Problem,
    w: &Weights,
    mut incumbent: Option<(Plan, i64)>,
    deadline: Instant,
) -> Option<(Plan, i64)> {
    // With several robots the beam (robots filled one after another) is a poor guide; a
    // short run of the heuristic's local search finds far better schedules there.
    if p.robots.len() > 1 {
        let budget = deadline
            .saturating_duration_since(Instant::now())
            .div_f64(10.0)
            .min(MULTI_ROBOT_SEARCH);
        let (out, _) = crate::heuristic::search(p, w, Instant::now() + budget, None);
        if let (Some(plan), Some(c)) = (out.plan, out.objective) {
            keep_cheaper(&mut incumbent, plan, c);
        }
    }
    // A narrow beam first; a wide one if it found nothing (tight instances, where a good
    // incumbent matters most).
    for width in [BEAM_WIDTH, BEAM_WIDTH_WIDE] {
        if let Some((plan, c)) = beam(p, w, width, deadline) {
            keep_cheaper(&mut incumbent, plan, c);
            break;
        }
    }
    incumbent
}

fn keep_cheaper(incumbent: &mut Option<(Plan, i64)>, plan: Plan, cost: i64) {
    if incumbent.as_ref().is_none_or(|(_, b)| cost < *b) {
        *incumbent = Some((plan, cost));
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
        return (incumbent_only(cfg), Stop::Finished);
    }
    let incumbent_cost = cfg.incumbent.as_ref().map(|(_, c)| *c);
    let mut dp = Dp::new(p, cfg.weights, cfg.required, cfg.partial, incumbent_cost);
    // A zero objective with a known schedule is already optimal.
    let zero = cfg.weights.is_zero();
    if zero && !cfg.partial {
        if let Some((plan, c)) = &cfg.incumbent {
            let r = DpResult {
                status: Status::Optimal,
                plan: Some(plan.clone()),
                cost: Some(*c),
                served: dp.full,
                labels: 0,
            };
            return (r, Stop::Finished);
        }
    }
    let stop = run_layers(&mut dp, deadline, beam, max_labels, zero);
    // A beam search proves nothing: what it did not find may still exist.
    let unproven = stop != Stop::Finished || beam.is_some();
    let r = if dp.partial {
        partial_result(&dp, unproven)
    } else {
        full_result(&dp, cfg, unproven)
    };
    (r, stop)
}

/// Too many tasks or robots for the masks and labels: only the incumbent, undecided.
fn incumbent_only(cfg: &Config) -> DpResult {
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
    DpResult {
        status,
        plan,
        cost,
        served: 0,
        labels: 0,
    }
}

/// Processes the layers (labels by number of tasks done) from the root until none is left, the
/// deadline passes or the labels outgrow `max_labels`.
fn run_layers(
    dp: &mut Dp,
    deadline: Instant,
    beam: Option<usize>,
    max_labels: usize,
    zero: bool,
) -> Stop {
    let nr = dp.p.robots.len();
    let mut cur = dp.root_layer();
    let mut steps: u64 = 0;
    for _layer in 0..=dp.p.n {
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
                        return Stop::Deadline;
                    }
                    if dp.arena.len() > max_labels {
                        return Stop::Memory;
                    }
                    dp.advance(mask, r, li, &mut next[r], cur.get_mut(r + 1));
                }
            }
            if zero && dp.best.is_some() && !dp.partial {
                return Stop::Finished;
            }
        }
        if !any {
            break;
        }
        cur = next;
    }
    Stop::Finished
}

fn found_status(unproven: bool) -> Status {
    if unproven {
        Status::Feasible
    } else {
        Status::Optimal
    }
}

fn none_status(unproven: bool) -> Status {
    if unproven {
        Status::Unknown
    } else {
        Status::Infeasible
    }
}

/// Partial mode's answer: the label that serves the most tasks (then costs least).
fn partial_result(dp: &Dp, unproven: bool) -> DpResult {
    let (status, plan) = match dp.best {
        Some(b) => (found_status(unproven), Some(dp.reconstruct(b))),
        None => (none_status(unproven), None),
    };
    let served = plan.as_ref().map(served_mask).unwrap_or(0);
    let cost = plan.as_ref().map(|_| dp.best_served.1);
    DpResult {
        status,
        plan,
        cost,
        served,
        labels: dp.arena.len() as u64,
    }
}

/// Full mode's answer: the best complete label, else the incumbent, else nothing.
fn full_result(dp: &Dp, cfg: &Config, unproven: bool) -> DpResult {
    let labels = dp.arena.len() as u64;
    match (dp.best, &cfg.incumbent) {
        (Some(b), _) => DpResult {
            status: found_status(unproven),
            plan: Some(dp.reconstruct(b)),
            cost: Some(dp.arena[b as usize].cost),
            served: dp.full,
            labels,
        },
        (None, Some((plan, c))) => DpResult {
            status: found_status(unproven),
            plan: Some(plan.clone()),
            cost: Some(*c),
            served: dp.full,
            labels,
        },
        (None, None) => DpResult {
            status: none_status(unproven),
            plan: None,
            cost: None,
            served: 0,
            labels,
        },
    }
}

fn served_mask(plan: &Plan) -> u64 {
    plan.routes.iter().flatten().fold(0, |m, s| match s {
        Step::Task { task, .. } => m | (1 << task),
        Step::Charge { .. } => m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
