//! Benchmark bookkeeping: run every solver on a set of instances, time them, count what each
//! decided and every disagreement between them. The CLI (`umr schedule bench`) prints it.

use serde::Serialize;

use crate::problem::Instance;
use crate::solution::{Solution, Status};
use crate::solve::{solve, Limits, SolverKind};

#[derive(Clone, Debug, Serialize)]
pub struct SolverStats {
    pub solver: String,
    pub time_limit_s: f64,
    /// Optimal or proven infeasible.
    pub decided: usize,
    pub total: usize,
    pub optimal: usize,
    pub infeasible: usize,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    pub mean_ms: f64,
    /// Instances where this solver contradicts another one.
    pub disagreements: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    pub instances: usize,
    pub solvers: Vec<SolverStats>,
    /// One line per disagreement: instance, solvers, what each said.
    pub disagreement_details: Vec<String>,
}

/// Two answers contradict when both decided differently, or a verified schedule beats a
/// proven optimum, or one has a schedule where another proved infeasibility.
pub fn contradicts(a: &Solution, b: &Solution) -> bool {
    use Status::*;
    match (a.status, b.status) {
        (Optimal, Optimal) => a.objective != b.objective,
        (Optimal, Infeasible) | (Infeasible, Optimal) => true,
        (Feasible, Infeasible) | (Infeasible, Feasible) => true,
        (Optimal, Feasible) => b.objective < a.objective,
        (Feasible, Optimal) => a.objective < b.objective,
        _ => false,
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[k]
}

/// Runs each (solver, limit) on every instance. `progress` is called after each solve.
pub fn run(
    instances: &[Instance],
    solvers: &[(SolverKind, Limits)],
    mut progress: impl FnMut(&str),
) -> BenchReport {
    let mut results: Vec<Vec<Solution>> = vec![Vec::with_capacity(instances.len()); solvers.len()];
    for inst in instances {
        for (k, (kind, limits)) in solvers.iter().enumerate() {
            let sol = solve(inst, *kind, *limits).unwrap_or_else(|e| Solution {
                status: Status::Unknown,
                objective: None,
                schedule: Vec::new(),
                charges: Vec::new(),
                solver: format!("{} (error: {e})", kind.name()),
                seconds: 0.0,
                nodes: 0,
                bound: None,
                gap: None,
            });
            results[k].push(sol);
            progress(kind.name());
        }
    }
    let (disagreements, details) = disagreements(instances, solvers, &results);
    let stats = solvers
        .iter()
        .zip(&results)
        .zip(disagreements)
        .map(|(((kind, limits), r), d)| stats_of(*kind, *limits, r, d))
        .collect();
    BenchReport {
        instances: instances.len(),
        solvers: stats,
        disagreement_details: details,
    }
}

/// Per solver, how many instances another solver contradicts it on; and one line per
/// contradiction.
fn disagreements(
    instances: &[Instance],
    solvers: &[(SolverKind, Limits)],
    results: &[Vec<Solution>],
) -> (Vec<usize>, Vec<String>) {
    let mut disagreements = vec![0usize; solvers.len()];
    let mut details = Vec::new();
    for (i, inst) in instances.iter().enumerate() {
        for a in 0..solvers.len() {
            for b in a + 1..solvers.len() {
                let (x, y) = (&results[a][i], &results[b][i]);
                if contradicts(x, y) {
                    disagreements[a] += 1;
                    disagreements[b] += 1;
                    details.push(format!(
                        "{}: {} says {:?} {:?}, {} says {:?} {:?}",
                        inst.name.clone().unwrap_or_else(|| format!("#{i}")),
                        solvers[a].0.name(),
                        x.status,
                        x.objective,
                        solvers[b].0.name(),
                        y.status,
                        y.objective
                    ));
                }
            }
        }
    }
    (disagreements, details)
}

/// One solver's counts and time percentiles over its solutions `r`.
fn stats_of(kind: SolverKind, limits: Limits, r: &[Solution], disagreements: usize) -> SolverStats {
    let mut ms: Vec<f64> = r.iter().map(|s| s.seconds * 1000.0).collect();
    ms.sort_by(f64::total_cmp);
    SolverStats {
        solver: kind.name().to_string(),
        time_limit_s: limits.time.as_secs_f64(),
        decided: r.iter().filter(|s| s.status.decided()).count(),
        total: r.len(),
        optimal: r.iter().filter(|s| s.status == Status::Optimal).count(),
        infeasible: r.iter().filter(|s| s.status == Status::Infeasible).count(),
        p50_ms: percentile(&ms, 0.5),
        p99_ms: percentile(&ms, 0.99),
        max_ms: ms.last().copied().unwrap_or(0.0),
        mean_ms: if ms.is_empty() {
            0.0
        } else {
            ms.iter().sum::<f64>() / ms.len() as f64
        },
        disagreements,
    }
}

/// The heuristic at scale: time to its first complete schedule and its gap after the limit.
#[derive(Clone, Debug, Serialize)]
pub struct ScaleStats {
    pub robots: usize,
    pub tasks: usize,
    pub instances: usize,
    pub time_limit_s: f64,
    /// Instances where a complete schedule was found.
    pub feasible: usize,
    pub first_feasible_ms_p50: f64,
    pub first_feasible_ms_max: f64,
    pub gap_p50: f64,
    pub gap_max: f64,
}

pub fn scale(instances: &[Instance], limits: Limits, mut progress: impl FnMut()) -> ScaleStats {
    let mut first = Vec::new();
    let mut gaps = Vec::new();
    let (mut robots, mut tasks) = (0, 0);
    for inst in instances {
        let p = inst.validate().expect("generated instances are valid");
        robots = p.robots.len();
        tasks = p.n;
        let w = crate::solve::Weights::of(&p);
        let deadline = std::time::Instant::now() + limits.time;
        let (out, ff) = crate::heuristic::search(&p, &w, deadline, None);
        if let (Some(ff), Some(c), Some(b)) = (ff, out.objective, out.bound) {
            first.push(ff * 1000.0);
            gaps.push(if c > 0 {
                (c - b) as f64 / c as f64
            } else {
                0.0
            });
        }
        progress();
    }
    first.sort_by(f64::total_cmp);
    gaps.sort_by(f64::total_cmp);
    ScaleStats {
        robots,
        tasks,
        instances: instances.len(),
        time_limit_s: limits.time.as_secs_f64(),
        feasible: first.len(),
        first_feasible_ms_p50: percentile(&first, 0.5),
        first_feasible_ms_max: first.last().copied().unwrap_or(0.0),
        gap_p50: percentile(&gaps, 0.5),
        gap_max: gaps.last().copied().unwrap_or(0.0),
    }
}
