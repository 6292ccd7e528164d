//! The paper's MIP, solved by our own branch and bound over LP relaxations from clarabel.
//!
//! Variables: a start time t_i per task with s_i ≤ t_i ≤ e_i, and per pair of tasks that can
//! conflict one binary pre_ij (1: i before j). Per such pair the two big-M disjunctions
//!   t_i + g_ij − t_j ≤ M_ij (1 − pre_ij)      t_j + g_ji − t_i ≤ M_ji pre_ij
//! where g_ij = d_i + dist(end_i, start_j). Pairs whose windows cannot conflict
//! (e_i + g_ij ≤ s_j or e_j + g_ji ≤ s_i) are pruned. Objective min Σ t_i (or 0 for "feasible").
//!
//! One deliberate difference from the paper's text: it writes M = |e_j − s_i| (and |e_i − s_j|),
//! which is not a valid big-M — with i = [0, 1000] (d 500) and j = [0, 10], "j then i" is a valid
//! schedule that its first constraint cuts off (505 > 10). We use the smallest valid constant,
//! M_ij = e_i + g_ij − s_j (the most t_i + g_ij − t_j can be), recomputed from each node's
//! tightened bounds during the search.
//!
//! With robots, a robot's location and time tighten s_i to its earliest reachable start. With
//! several robots (beyond the paper) binaries x_ir assign tasks: Σ_r x_ir = 1,
//! t_i ≥ Σ_r first_start(r, i) x_ir, and each disjunction holds per robot r, relaxed by
//! M (2 − x_ir − x_jr) when i and j are not both on r.
//!
//! Branch and bound, depth first. At every node the windows are propagated before the LP: a
//! fixed order tightens the times (t_j ≥ t_i + g_ij, t_i ≤ t_j − g_ij), a pair with only one
//! feasible order gets it fixed, a pair with none closes the node; with several robots, a task
//! that cannot fit next to a task assigned to r is banned from r. If the propagated earliest
//! times are already a schedule, they are the node's optimum. Otherwise the LP relaxation
//! (with big-Ms from the node's bounds) gives the bound and the branching variable.
//! Not supported: the travel objective and batteries (they need other variables); those
//! instances are refused with a clear error.

mod branch;
mod lp;
mod model;
mod mps;
mod propagate;

use std::time::Instant;

use crate::outcome::{Outcome, SolveError};
use crate::problem::Problem;
use crate::solution::{Plan, Status, Step};
use branch::branch;
use lp::{build_lp, solve_lp, LpResult};
use model::Node;
use propagate::{lo_is_schedule, overloaded, propagate, srpt_bound};

pub use lp::Row;
pub use model::{Model, Pair};
pub use mps::to_mps;

/// Nodes between two LP relaxations after the root (1: every node).
pub const LP_EVERY: u64 = 256;

/// Branch and bound on the MIP of `p` until `deadline`.
pub fn solve(p: &Problem, deadline: Instant) -> Result<Outcome, SolveError> {
    let m = Model::build(p)?;
    if m.robots > 64 {
        return Err(SolveError::Unsupported {
            solver: "mip",
            what: "more than 64 robots".into(),
        });
    }
    let Some(root) = m.root() else {
        return Ok(Outcome::infeasible(1));
    };
    let mut tree = Tree {
        stack: vec![(root, i64::MIN)],
        best: None,
        nodes: 0,
        timed_out: false,
    };
    while let Some((node, parent_bound)) = tree.stack.pop() {
        if tree
            .best
            .as_ref()
            .is_some_and(|(inc, _)| parent_bound >= *inc)
        {
            continue;
        }
        if Instant::now() > deadline {
            tree.stack.push((node, parent_bound));
            tree.timed_out = true;
            break;
        }
        tree.nodes += 1;
        if !tree.visit(&m, node) {
            break;
        }
    }
    Ok(tree.outcome(&m))
}

/// The branch and bound's state: open nodes with their parents' bounds (depth first), the best
/// schedule found (its cost and node), nodes visited.
struct Tree {
    stack: Vec<(Node, i64)>,
    best: Option<(i64, Node)>,
    nodes: u64,
    timed_out: bool,
}

impl Tree {
    fn beaten(&self, bound: i64) -> bool {
        self.best.as_ref().is_some_and(|(inc, _)| bound >= *inc)
    }

    /// One node: propagate, bound, keep it as the incumbent when its earliest starts are a
    /// schedule, else push its children. False: the search is over (a feasible schedule is
    /// all the feasibility objective asks for).
    fn visit(&mut self, m: &Model, mut node: Node) -> bool {
        if !propagate(m, &mut node) || overloaded(m, &node) {
            return true;
        }
        let lo_sum: i64 = if m.sum_start {
            node.lo.iter().sum::<i64>().max(srpt_bound(m, &node))
        } else {
            0
        };
        if self.beaten(lo_sum) {
            return true;
        }
        if lo_is_schedule(m, &node) {
            self.best = Some((lo_sum, node));
            return m.sum_start;
        }
        let lp = build_lp(m, &node);
        // The big-M relaxation is weak: measured on paper instances it never bounded above the
        // propagated earliest starts and the SRPT bound (0 of 1746 nodes on paper-006), while
        // costing ~0.5 ms a node. So it runs at the root and then every `LP_EVERY` nodes.
        let use_lp = self.nodes % LP_EVERY == 1;
        let lp_result = if use_lp {
            solve_lp(m, &node, &lp)
        } else {
            LpResult::Failed
        };
        let (bound, values) = match lp_result {
            LpResult::Infeasible => return true,
            // Clarabel's accuracy is relative: keep a margin before rounding up to an integer bound.
            LpResult::Solved { obj, x } => (
                ((obj - 1e-5 * obj.abs() - 1e-3).ceil() as i64).max(lo_sum),
                Some(x),
            ),
            LpResult::Failed => (lo_sum, None),
        };
        if self.beaten(bound) {
            return true;
        }
        for child in branch(m, &node, &lp, values.as_deref()) {
            self.stack.push((child, bound));
        }
        true
    }

    /// What the search found: optimal unless it timed out, then the open nodes' least bound.
    fn outcome(self, m: &Model) -> Outcome {
        let open_bound = self.stack.iter().map(|(_, b)| *b).min();
        let nodes = self.nodes;
        match self.best {
            Some((cost, node)) => {
                let plan = node_plan(m, &node);
                let status = if self.timed_out && m.sum_start {
                    Status::Feasible
                } else {
                    Status::Optimal
                };
                let bound = if status == Status::Optimal {
                    Some(cost)
                } else {
                    open_bound.map(|b| b.min(cost).max(i64::MIN + 1))
                };
                Outcome {
                    status,
                    plan: Some(plan),
                    objective: Some(cost),
                    bound,
                    nodes,
                }
            }
            None if self.timed_out => Outcome {
                status: Status::Unknown,
                plan: None,
                objective: None,
                bound: None,
                nodes,
            },
            None => Outcome::infeasible(nodes),
        }
    }
}

/// The schedule of a node whose earliest starts are one: each robot's tasks in start order.
fn node_plan(m: &Model, node: &Node) -> Plan {
    let mut routes: Vec<Vec<(i64, usize)>> = vec![Vec::new(); m.robots];
    for i in 0..m.n {
        routes[node.robot[i] as usize].push((node.lo[i], i));
    }
    Plan {
        routes: routes
            .into_iter()
            .map(|mut r| {
                r.sort_unstable();
                r.into_iter()
                    .map(|(t, i)| Step::Task {
                        task: i,
                        start_s: t,
                    })
                    .collect()
            })
            .collect(),
    }
}
