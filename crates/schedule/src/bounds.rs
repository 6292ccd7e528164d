//! Lower bounds from one-machine and parallel-machine relaxations, shared by the solvers: the
//! exact DP prunes with them, the heuristic reports its gap with them and the MIP checks its
//! nodes with them. Each relaxes the remaining tasks to jobs (release, processing, due) whose
//! optimum is known in closed form or by a simple rule, so the bound is exact for the relaxation.

use crate::problem::Problem;

/// Per task k, the cheapest drive into its start from anywhere it could come from: the end of
/// another task or a robot's location (0 with neither).
pub(crate) fn cheapest_drive_in(p: &Problem) -> Vec<i64> {
    let n = p.n;
    (0..n)
        .map(|k| {
            let from_tasks = (0..n)
                .filter(|&j| j != k)
                .map(|j| p.travel(p.le[j], p.ls[k]));
            let from_robots = p.robots.iter().map(|rb| p.travel(rb.location, p.ls[k]));
            from_tasks.chain(from_robots).min().unwrap_or(0)
        })
        .collect()
}

/// A remaining task as a one-machine job.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Job {
    pub release: i64,
    pub proc: i64,
    pub due: i64,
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
pub(crate) fn edf_jobs(jobs: &mut [Job], rem: &mut Vec<i64>) -> bool {
    preemptive_run(jobs, rem, |j, _| j.due, |j, t| t <= j.due)
}

/// Minimum Σ completions of the preemptive jobs (releases, no deadlines), by SRPT.
pub(crate) fn srpt_jobs(jobs: &mut [Job], rem: &mut Vec<i64>) -> i64 {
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
pub(crate) fn smith_jobs(jobs: &mut [Job], t0: i64) -> Option<i64> {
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
    fn edf_finds_overload() {
        assert!(edf_feasible(&mut [(0, 10, 10), (0, 5, 20)]));
        assert!(!edf_feasible(&mut [(0, 10, 10), (0, 5, 14)]));
        // A late release that still fits after an idle gap.
        assert!(edf_feasible(&mut [(0, 2, 3), (10, 2, 12)]));
    }
}
