//! The heuristic for problems too large to prove: cheapest insertion, then local search (move
//! each task to its best position; ruin and recreate a few related tasks) until the time limit.
//! It reports the best schedule found and its gap to a lower bound (see [`lower_bound`]).

use std::time::Instant;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::bounds::{cheapest_drive_in, floor_bound, mean_busy_sum};
use crate::outcome::{Outcome, Weights};
use crate::problem::{Objective, Problem};
use crate::solution::{time_route, Plan, Status, Step};

/// Routes (task sequences per robot) and the tasks not placed.
#[derive(Clone, Debug)]
struct State {
    routes: Vec<Vec<usize>>,
    costs: Vec<i64>,
    unplaced: Vec<usize>,
}

impl State {
    fn score(&self) -> (usize, i64) {
        (self.unplaced.len(), self.costs.iter().sum())
    }
}

/// Cost of robot r doing `seq` under `w`, or None if infeasible.
fn route_cost(p: &Problem, w: &Weights, r: usize, seq: &[usize]) -> Option<i64> {
    let (steps, _, travel) = time_route(p, r, seq)?;
    let starts: i64 = steps
        .iter()
        .map(|s| match *s {
            Step::Task { task, start_s } => w.start[task] * start_s,
            Step::Charge { .. } => 0,
        })
        .sum();
    Some(starts + w.travel * travel)
}

/// Best (robot, position, new route cost) to insert task j, if any.
fn best_insertion(p: &Problem, w: &Weights, st: &State, j: usize) -> Option<(usize, usize, i64)> {
    let mut best: Option<(usize, usize, i64, i64)> = None;
    let mut seq = Vec::new();
    for r in 0..st.routes.len() {
        if !p.allowed(r, j) {
            continue;
        }
        let route = &st.routes[r];
        for pos in 0..=route.len() {
            // Skip positions that clearly break the window order.
            if pos > 0 && p.s[route[pos - 1]] > p.e[j] {
                break;
            }
            seq.clear();
            seq.extend_from_slice(&route[..pos]);
            seq.push(j);
            seq.extend_from_slice(&route[pos..]);
            if let Some(c) = route_cost(p, w, r, &seq) {
                let delta = c - st.costs[r];
                if best.is_none_or(|b| delta < b.3) {
                    best = Some((r, pos, c, delta));
                }
            }
        }
    }
    best.map(|(r, pos, c, _)| (r, pos, c))
}

fn insert_all(p: &Problem, w: &Weights, st: &mut State, order: &[usize]) {
    for &j in order {
        match best_insertion(p, w, st, j) {
            Some((r, pos, c)) => {
                st.routes[r].insert(pos, j);
                st.costs[r] = c;
            }
            None => st.unplaced.push(j),
        }
    }
}

fn construct(p: &Problem, w: &Weights) -> State {
    let nr = p.robots.len();
    let mut st = State {
        routes: vec![Vec::new(); nr],
        costs: vec![0; nr],
        unplaced: Vec::new(),
    };
    let mut order: Vec<usize> = (0..p.n).collect();
    order.sort_by_key(|&i| (p.only_robot[i].is_none(), p.e[i], p.s[i]));
    insert_all(p, w, &mut st, &order);
    st
}

/// Moves each task to its best position while that improves; retries unplaced tasks.
fn relocate_descent(p: &Problem, w: &Weights, st: &mut State, deadline: Instant) {
    loop {
        let mut improved = false;
        let pending = std::mem::take(&mut st.unplaced);
        insert_all(p, w, st, &pending);
        if st.unplaced.len() < pending.len() {
            improved = true;
        }
        for r in 0..st.routes.len() {
            let mut pos = 0;
            while pos < st.routes[r].len() {
                if Instant::now() > deadline {
                    return;
                }
                let j = st.routes[r][pos];
                let mut without = st.routes[r].clone();
                without.remove(pos);
                let Some(c_without) = route_cost(p, w, r, &without) else {
                    pos += 1;
                    continue;
                };
                let old_routes_r = std::mem::replace(&mut st.routes[r], without);
                let old_cost_r = std::mem::replace(&mut st.costs[r], c_without);
                let before = old_cost_r;
                match best_insertion(p, w, st, j) {
                    Some((r2, pos2, c2)) if c2 - st.costs[r2] + c_without < before => {
                        st.routes[r2].insert(pos2, j);
                        st.costs[r2] = c2;
                        improved = true;
                    }
                    _ => {
                        st.routes[r] = old_routes_r;
                        st.costs[r] = old_cost_r;
                    }
                }
                pos += 1;
            }
        }
        if !improved {
            return;
        }
    }
}

fn to_plan(p: &Problem, st: &State) -> Plan {
    let routes = (0..st.routes.len())
        .map(|r| {
            time_route(p, r, &st.routes[r])
                .expect("kept routes are feasible")
                .0
        })
        .collect();
    Plan { routes }
}

/// Construction plus one local-search descent: a quick incumbent for the exact solver.
pub fn quick(p: &Problem, w: &Weights, deadline: Instant) -> Option<(Plan, i64)> {
    let mut st = construct(p, w);
    relocate_descent(p, w, &mut st, deadline);
    if !st.unplaced.is_empty() {
        return None;
    }
    let c = st.score().1;
    Some((to_plan(p, &st), c))
}

/// Searches until `deadline`; returns the best schedule with its gap to [`lower_bound`].
pub fn solve(p: &Problem, deadline: Instant) -> Outcome {
    let w = Weights::of(p);
    search(p, &w, deadline, None).0
}

/// The search, also reporting when the first complete schedule was found (seconds from start).
pub fn search(
    p: &Problem,
    w: &Weights,
    deadline: Instant,
    seed: Option<u64>,
) -> (Outcome, Option<f64>) {
    let started = Instant::now();
    let mut best = construct(p, w);
    relocate_descent(p, w, &mut best, deadline);
    let mut first_feasible = best
        .unplaced
        .is_empty()
        .then(|| started.elapsed().as_secs_f64());
    let bound = lower_bound(p);
    let mut rng = ChaCha8Rng::seed_from_u64(seed.unwrap_or(0x5eed));
    let mut nodes = 0u64;
    let zero = w.is_zero();
    while Instant::now() < deadline && p.n > 0 {
        if best.unplaced.is_empty() && (zero || best.score().1 <= bound) {
            break;
        }
        nodes += 1;
        let Some(mut cand) = ruin_and_recreate(p, w, &best, &mut rng) else {
            continue;
        };
        if cand.score() < best.score() {
            if cand.unplaced.is_empty() {
                relocate_descent(p, w, &mut cand, deadline);
            }
            best = cand;
            if best.unplaced.is_empty() && first_feasible.is_none() {
                first_feasible = Some(started.elapsed().as_secs_f64());
            }
        }
    }
    (outcome(p, &best, bound, nodes), first_feasible)
}

/// One move of the search: removes a random task and those nearest to it in time (and every
/// unplaced one), then inserts them again in a random or deadline order. None if a route
/// without them is infeasible.
fn ruin_and_recreate(
    p: &Problem,
    w: &Weights,
    best: &State,
    rng: &mut ChaCha8Rng,
) -> Option<State> {
    let mut cand = best.clone();
    let mut removed = ruin(p, w, &mut cand, rng)?;
    if rng.random_bool(0.5) {
        removed.shuffle(rng);
    } else {
        removed.sort_by_key(|&i| (p.e[i], p.s[i]));
    }
    insert_all(p, w, &mut cand, &removed);
    Some(cand)
}

/// Takes out of `cand` a random task, the 2 to 6 placed tasks nearest to it in time and every
/// unplaced one; returns them, or None if a remaining route is infeasible.
fn ruin(p: &Problem, w: &Weights, cand: &mut State, rng: &mut ChaCha8Rng) -> Option<Vec<usize>> {
    let placed: Vec<usize> = cand.routes.iter().flatten().copied().collect();
    let k = rng.random_range(2..=6usize).min(placed.len().max(1));
    let mut removed: Vec<usize> = cand.unplaced.drain(..).collect();
    if !placed.is_empty() {
        let seed_task = placed[rng.random_range(0..placed.len())];
        let mut near = placed.clone();
        near.sort_by_key(|&i| (p.s[i] - p.s[seed_task]).abs() + (p.e[i] - p.e[seed_task]).abs());
        removed.extend(near.into_iter().take(k));
    }
    for r in 0..cand.routes.len() {
        cand.routes[r].retain(|t| !removed.contains(t));
        match route_cost(p, w, r, &cand.routes[r]) {
            Some(c) => cand.costs[r] = c,
            None => cand.costs[r] = i64::MAX / 4,
        }
    }
    if cand.costs.iter().any(|&c| c >= i64::MAX / 4) {
        return None;
    }
    Some(removed)
}

/// The search's answer: the best state's schedule (optimal once it meets the bound), or
/// undecided with the bound if some task never found a place.
fn outcome(p: &Problem, best: &State, bound: i64, nodes: u64) -> Outcome {
    if !best.unplaced.is_empty() {
        return Outcome {
            status: Status::Unknown,
            plan: None,
            objective: None,
            bound: Some(bound),
            nodes,
        };
    }
    let c = best.score().1;
    let b = if p.objective == Objective::Feasible {
        0
    } else {
        bound
    };
    let status = if c <= b {
        Status::Optimal
    } else {
        Status::Feasible
    };
    Outcome {
        status,
        plan: Some(to_plan(p, best)),
        objective: Some(c),
        bound: Some(b.min(c)),
        nodes,
    }
}

/// A lower bound on the optimum of the instance's own objective.
///
/// Σ starts: the largest of (a) each task at its earliest possible start on any robot, (b) a
/// parallel-machine bound: with each task as a job of its duration plus its cheapest incoming
/// drive, Σ completions on R machines (free from the earliest robot time) is at least that of
/// shortest-job-first round robin; Σ starts = Σ completions − Σ durations, and (c) the
/// mean-busy-time bound of the same jobs with their release dates on the robots from when each
/// is free ([`crate::bounds::mean_busy_sum`]). Travel: each task's cheapest incoming drive.
/// Feasible: 0.
pub fn lower_bound(p: &Problem) -> i64 {
    let n = p.n;
    let nr = p.robots.len();
    let min_in = cheapest_drive_in(p);
    match p.objective {
        Objective::Feasible => 0,
        Objective::Travel => min_in.iter().sum(),
        Objective::SumStart => {
            let release: i64 = (0..n)
                .map(|i| {
                    (0..nr)
                        .filter(|&r| p.allowed(r, i))
                        .map(|r| p.first_start(r, i))
                        .min()
                        .unwrap_or(p.s[i])
                })
                .sum();
            // Mean busy times on the robots from when each is free (see bounds::mean_busy_sum):
            // each task as a job of its cheapest incoming drive plus its duration, released at
            // its earliest start minus that drive.
            let mut jobs = Vec::with_capacity(n);
            let mut extra = 0;
            for (i, &drive_in) in min_in.iter().enumerate() {
                let earliest = (0..nr)
                    .filter(|&r| p.allowed(r, i))
                    .map(|r| p.first_start(r, i))
                    .min()
                    .unwrap_or(p.s[i]);
                let m = if p.batch { 0 } else { drive_in };
                if m + p.d[i] == 0 {
                    extra += earliest;
                } else {
                    jobs.push((earliest - m, m + p.d[i]));
                    extra += m;
                }
            }
            let procs: i64 = jobs.iter().map(|j| j.1).sum();
            let mut machines: Vec<i64> = p.robots.iter().map(|r| r.available_s).collect();
            let busy = mean_busy_sum(&mut jobs, &mut machines);
            let mean_busy = floor_bound(busy - procs as f64 / 2.0) + extra;
            if p.batch {
                return release.max(mean_busy);
            }
            let a0 = p.robots.iter().map(|r| r.available_s).min().unwrap_or(0);
            let mut jobs: Vec<i64> = (0..n).map(|k| p.d[k] + min_in[k]).collect();
            jobs.sort_unstable();
            let mut machines = vec![a0; nr];
            let mut completions = 0;
            for (q, pj) in jobs.iter().enumerate() {
                let m = q % nr;
                machines[m] += pj;
                completions += machines[m];
            }
            let durations: i64 = p.d.iter().sum();
            release.max(completions - durations).max(mean_busy)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Instance;

    #[test]
    fn places_easy_tasks_and_respects_the_bound() {
        let inst = Instance::from_json(
            r#"{"locations":["a","b"],"travel_s":[[0,10],[10,0]],
                "robots":[{"id":"r0","location":0,"available_s":0},{"id":"r1","location":1,"available_s":0}],
                "tasks":[{"id":"t0","window_s":[0,1000],"duration_s":100,"start":0,"end":0},
                         {"id":"t1","window_s":[0,1000],"duration_s":100,"start":1,"end":1},
                         {"id":"t2","window_s":[50,1000],"duration_s":10,"start":0,"end":1}],
                "objective":"sum_start"}"#,
        )
        .unwrap();
        let p = inst.validate().unwrap();
        let out = solve(&p, Instant::now() + std::time::Duration::from_millis(50));
        assert!(out.plan.is_some());
        let c = out.objective.unwrap();
        assert!(out.bound.unwrap() <= c);
        // t0 at 0 on r0, t1 at 0 on r1, t2 after one of them at 100 or 110.
        assert_eq!(c, 100);
    }
}
