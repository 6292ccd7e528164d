//! What every solver shares, below all of them: the weights it minimises, what it returns
//! and why it could not run. The solvers and `solve` (which calls them) both use this
//! module, so the uses go one way.

use crate::problem::{InvalidInstance, Objective, Problem};
use crate::solution::{Plan, Status};

/// The coefficients every solver minimises: Σ start_w[i]·t_i + travel_w·(empty driving).
#[derive(Clone, Debug)]
pub struct Weights {
    pub start: Vec<i64>,
    pub travel: i64,
}

impl Weights {
    pub fn of(p: &Problem) -> Weights {
        Weights::for_objective(p.n, p.objective)
    }

    pub fn for_objective(n: usize, o: Objective) -> Weights {
        match o {
            Objective::SumStart => Weights {
                start: vec![1; n],
                travel: 0,
            },
            Objective::Travel => Weights {
                start: vec![0; n],
                travel: 1,
            },
            Objective::Feasible => Weights {
                start: vec![0; n],
                travel: 0,
            },
        }
    }

    pub fn is_zero(&self) -> bool {
        self.travel == 0 && self.start.iter().all(|&w| w == 0)
    }
}

/// What a solver found, in index form.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub status: Status,
    pub plan: Option<Plan>,
    /// Objective of `plan`.
    pub objective: Option<i64>,
    /// Proven lower bound on the optimum.
    pub bound: Option<i64>,
    pub nodes: u64,
}

impl Outcome {
    pub fn infeasible(nodes: u64) -> Outcome {
        Outcome {
            status: Status::Infeasible,
            plan: None,
            objective: None,
            bound: None,
            nodes,
        }
    }
}

/// Why a solver could not run on an instance.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error(transparent)]
    Invalid(#[from] InvalidInstance),
    #[error("the {solver} solver does not support {what}")]
    Unsupported { solver: &'static str, what: String },
    #[error("the {solver} solver returned a schedule the verifier rejects: {errors:?}")]
    Unverified {
        solver: &'static str,
        errors: Vec<String>,
    },
}
