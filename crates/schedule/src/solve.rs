//! One interface over the solvers: a kind, limits, and a verified JSON solution.

use std::time::{Duration, Instant};

use crate::problem::{Instance, Problem};
use crate::solution::{Solution, Status};
use crate::{exact, heuristic, mip};

// Defined below the solvers (they return them); re-exported here, where callers meet them.
pub use crate::outcome::{Outcome, SolveError, Weights};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverKind {
    Mip,
    Exact,
    Heuristic,
    /// Exact when the instance is small enough to prove, else the heuristic.
    Auto,
}

impl SolverKind {
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Mip => "mip",
            SolverKind::Exact => "exact",
            SolverKind::Heuristic => "heuristic",
            SolverKind::Auto => "auto",
        }
    }
}

/// Task count up to which `Auto` uses the exact solver.
pub const AUTO_EXACT_MAX_TASKS: usize = 24;

#[derive(Clone, Copy, Debug)]
pub struct Limits {
    pub time: Duration,
}

impl Limits {
    pub fn seconds(s: f64) -> Limits {
        Limits {
            time: Duration::from_secs_f64(s.max(0.0)),
        }
    }
}

/// Runs `kind` on `inst`, verifies what it returns and builds the JSON solution.
pub fn solve(inst: &Instance, kind: SolverKind, limits: Limits) -> Result<Solution, SolveError> {
    let p = inst.validate()?;
    let started = Instant::now();
    let kind = match kind {
        SolverKind::Auto if p.n <= AUTO_EXACT_MAX_TASKS => SolverKind::Exact,
        SolverKind::Auto => SolverKind::Heuristic,
        k => k,
    };
    let out = run(&p, kind, limits)?;
    finish(inst, &p, kind.name(), out, started)
}

/// Runs one solver on a validated problem (index form, unverified).
pub fn run(p: &Problem, kind: SolverKind, limits: Limits) -> Result<Outcome, SolveError> {
    let deadline = Instant::now() + limits.time;
    Ok(match kind {
        SolverKind::Mip => mip::solve(p, deadline)?,
        SolverKind::Exact | SolverKind::Auto => exact::solve(p, deadline),
        SolverKind::Heuristic => heuristic::solve(p, deadline),
    })
}

/// Verifies an outcome and turns it into the JSON solution.
pub fn finish(
    inst: &Instance,
    p: &Problem,
    solver: &'static str,
    out: Outcome,
    started: Instant,
) -> Result<Solution, SolveError> {
    let (schedule, charges) = match &out.plan {
        Some(plan) => plan.to_assignments(inst),
        None => (Vec::new(), Vec::new()),
    };
    let objective = out.plan.as_ref().map(|pl| pl.cost(p, p.objective));
    let bound = match out.status {
        Status::Optimal => objective,
        Status::Infeasible => None,
        _ => out.bound,
    };
    let gap = match (objective, bound) {
        (Some(o), Some(b)) if o > 0 => Some(((o - b) as f64 / o as f64).max(0.0)),
        (Some(_), Some(_)) => Some(0.0),
        _ => None,
    };
    let sol = Solution {
        status: out.status,
        objective,
        schedule,
        charges,
        solver: solver.to_string(),
        seconds: started.elapsed().as_secs_f64(),
        nodes: out.nodes,
        bound,
        gap,
    };
    crate::verify::verify(inst, &sol)
        .map_err(|errors| SolveError::Unverified { solver, errors })?;
    Ok(sol)
}
