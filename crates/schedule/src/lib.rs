//! Scheduling office-robot tasks with time windows (DESIGN §5).
//!
//! One problem ([`Instance`] in JSON, [`Problem`] validated), three solvers behind one call
//! ([`solve`]): the paper's MIP by our own branch and bound over clarabel LP relaxations
//! ([`mip`]), an exact label-setting DP over task subsets ([`exact`]) and an insertion + local
//! search heuristic ([`heuristic`]); one verifier ([`verify`]) that checks any solution
//! independently; and the answers a booking system needs ([`advice`]): why a request does not
//! fit and when it would, which tasks to abandon after an overrun. The crate takes a travel-time
//! matrix and knows nothing of maps.

pub mod advice;
pub mod bench;
pub mod bounds;
pub mod exact;
pub mod gen;
pub mod heuristic;
pub mod mip;
pub mod outcome;
pub mod problem;
pub mod solution;
pub mod solve;
pub mod verify;

pub use problem::{Battery, Fixed, Instance, InvalidInstance, Objective, Problem, Robot, Task};
pub use solution::{Assignment, ChargeStop, Plan, Solution, Status, Step};
pub use solve::{solve, Limits, Outcome, SolveError, SolverKind};
pub use verify::{verify, Verified};
