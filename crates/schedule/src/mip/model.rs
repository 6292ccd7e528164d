//! The MIP as built at the root (pairs that can conflict, each task's earliest start per robot,
//! its window) and one node of the branch and bound (tightened windows, fixed orders, robot
//! assignments and bans).

use crate::bounds::cheapest_drive_in;
use crate::outcome::SolveError;
use crate::problem::{Objective, Problem};

/// A pair of tasks that can conflict.
#[derive(Clone, Debug)]
pub struct Pair {
    pub i: usize,
    pub j: usize,
    pub g_ij: i64,
    pub g_ji: i64,
}

/// The MIP model at the root.
#[derive(Clone, Debug)]
pub struct Model {
    pub n: usize,
    pub robots: usize,
    pub pairs: Vec<Pair>,
    /// first[i][r]: earliest start of task i on robot r (None: not allowed or unreachable).
    pub first: Vec<Vec<Option<i64>>>,
    pub lo: Vec<i64>,
    pub hi: Vec<i64>,
    pub sum_start: bool,
    /// Durations, and each task's cheapest incoming drive (for the overload check).
    pub d: Vec<i64>,
    pub min_in: Vec<i64>,
}

impl Model {
    pub fn build(p: &Problem) -> Result<Model, SolveError> {
        refuse_unsupported(p)?;
        let n = p.n;
        let nr = p.robots.len();
        let first = first_starts(p);
        let lo: Vec<i64> = (0..n)
            .map(|i| first[i].iter().flatten().copied().min().unwrap_or(p.s[i]))
            .collect();
        let hi = p.e.clone();
        let pairs = conflicting_pairs(p, &first, &lo, &hi);
        Ok(Model {
            n,
            robots: nr,
            pairs,
            first,
            lo,
            hi,
            sum_start: p.objective == Objective::SumStart,
            d: p.d.clone(),
            min_in: cheapest_drive_in(p),
        })
    }

    /// The root node (every order open, bans from the robots that cannot reach a task), or
    /// None if some task has no robot at all.
    pub(super) fn root(&self) -> Option<Node> {
        let mut node = Node {
            lo: self.lo.clone(),
            hi: self.hi.clone(),
            order: vec![UNKNOWN; self.pairs.len()],
            robot: vec![NO_ROBOT; self.n],
            banned: vec![0; self.n],
        };
        for i in 0..self.n {
            if self.first[i].iter().all(|f| f.is_none()) {
                return None;
            }
            for r in 0..self.robots {
                if self.first[i][r].is_none() {
                    node.banned[i] |= 1 << r;
                }
            }
        }
        if self.robots == 1 {
            node.robot.iter_mut().for_each(|r| *r = 0);
        }
        Some(node)
    }
}

/// The MIP has no variables for travel or battery charge.
fn refuse_unsupported(p: &Problem) -> Result<(), SolveError> {
    if p.objective == Objective::Travel {
        return Err(SolveError::Unsupported {
            solver: "mip",
            what: "the travel objective (use exact or heuristic)".into(),
        });
    }
    if p.has_battery() {
        return Err(SolveError::Unsupported {
            solver: "mip",
            what: "batteries (use exact or heuristic)".into(),
        });
    }
    Ok(())
}

/// first[i][r]: task i's earliest start on robot r, None if r may not do it or cannot reach it
/// within its window.
fn first_starts(p: &Problem) -> Vec<Vec<Option<i64>>> {
    (0..p.n)
        .map(|i| {
            (0..p.robots.len())
                .map(|r| {
                    let f = p.first_start(r, i);
                    (p.allowed(r, i) && f <= p.e[i]).then_some(f)
                })
                .collect()
        })
        .collect()
}

/// The pairs of tasks that need a disjunction: some robot can do both and their windows allow
/// an overlap.
fn conflicting_pairs(p: &Problem, first: &[Vec<Option<i64>>], lo: &[i64], hi: &[i64]) -> Vec<Pair> {
    let n = p.n;
    let nr = p.robots.len();
    let mut pairs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let (g_ij, g_ji) = (p.gap(i, j), p.gap(j, i));
            // Pruned: the windows make an overlap impossible.
            if hi[i] + g_ij <= lo[j] || hi[j] + g_ji <= lo[i] {
                continue;
            }
            if !(0..nr).any(|r| first[i][r].is_some() && first[j][r].is_some()) {
                continue;
            }
            pairs.push(Pair { i, j, g_ij, g_ji });
        }
    }
    pairs
}

/// A pair's order: not yet fixed, i before j, j before i.
pub(super) const UNKNOWN: i8 = -1;
pub(super) const I_FIRST: i8 = 1;
pub(super) const J_FIRST: i8 = 0;
/// A task not yet assigned to a robot.
pub(super) const NO_ROBOT: u8 = u8::MAX;

#[derive(Clone, Debug)]
pub(super) struct Node {
    pub(super) lo: Vec<i64>,
    pub(super) hi: Vec<i64>,
    /// Per pair of the model: UNKNOWN, I_FIRST or J_FIRST.
    pub(super) order: Vec<i8>,
    /// Per task: its robot, or NO_ROBOT.
    pub(super) robot: Vec<u8>,
    /// Per task: a bit per robot it may not use.
    pub(super) banned: Vec<u64>,
}

impl Node {
    pub(super) fn same_robot(&self, pr: &Pair) -> bool {
        self.robot[pr.i] != NO_ROBOT && self.robot[pr.i] == self.robot[pr.j]
    }

    /// May task i still go on robot r?
    pub(super) fn may_use(&self, i: usize, r: usize) -> bool {
        if self.robot[i] != NO_ROBOT {
            self.robot[i] == r as u8
        } else {
            self.banned[i] & (1 << r) == 0
        }
    }
}
