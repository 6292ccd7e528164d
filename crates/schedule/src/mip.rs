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

use std::fmt::Write as _;
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};

use crate::problem::{Objective, Problem};
use crate::solution::{Plan, Status, Step};
use crate::solve::{Outcome, SolveError};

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
        let n = p.n;
        let nr = p.robots.len();
        let first: Vec<Vec<Option<i64>>> = (0..n)
            .map(|i| {
                (0..nr)
                    .map(|r| {
                        let f = p.first_start(r, i);
                        (p.allowed(r, i) && f <= p.e[i]).then_some(f)
                    })
                    .collect()
            })
            .collect();
        let lo: Vec<i64> = (0..n)
            .map(|i| first[i].iter().flatten().copied().min().unwrap_or(p.s[i]))
            .collect();
        let hi = p.e.clone();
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
        let min_in = (0..n)
            .map(|k| {
                let from_tasks = (0..n)
                    .filter(|&j| j != k)
                    .map(|j| p.travel(p.le[j], p.ls[k]));
                let from_robots = p.robots.iter().map(|rb| p.travel(rb.location, p.ls[k]));
                from_tasks.chain(from_robots).min().unwrap_or(0)
            })
            .collect();
        Ok(Model {
            n,
            robots: nr,
            pairs,
            first,
            lo,
            hi,
            sum_start: p.objective == Objective::SumStart,
            d: p.d.clone(),
            min_in,
        })
    }

    fn root(&self) -> Option<Node> {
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

/// Nodes between two LP relaxations after the root (1: every node).
pub const LP_EVERY: u64 = 256;

const UNKNOWN: i8 = -1;
const I_FIRST: i8 = 1;
const J_FIRST: i8 = 0;
const NO_ROBOT: u8 = u8::MAX;

#[derive(Clone, Debug)]
struct Node {
    lo: Vec<i64>,
    hi: Vec<i64>,
    order: Vec<i8>,
    robot: Vec<u8>,
    banned: Vec<u64>,
}

impl Node {
    fn same_robot(&self, pr: &Pair) -> bool {
        self.robot[pr.i] != NO_ROBOT && self.robot[pr.i] == self.robot[pr.j]
    }
}

/// Propagates windows, orders and assignments to a fixpoint. False: the node is infeasible.
fn propagate(m: &Model, node: &mut Node) -> bool {
    loop {
        let mut changed = false;
        if m.robots > 1 {
            for i in 0..m.n {
                if node.robot[i] != NO_ROBOT {
                    continue;
                }
                let allowed: Vec<usize> = (0..m.robots)
                    .filter(|&r| node.banned[i] & (1 << r) == 0)
                    .collect();
                match allowed.as_slice() {
                    [] => return false,
                    [r] => {
                        node.robot[i] = *r as u8;
                        changed = true;
                    }
                    _ => {}
                }
                let lb = allowed
                    .iter()
                    .filter_map(|&r| m.first[i][r])
                    .min()
                    .expect("allowed robots have a first start");
                if lb > node.lo[i] {
                    node.lo[i] = lb;
                    changed = true;
                }
            }
            for i in 0..m.n {
                if node.robot[i] != NO_ROBOT {
                    let f = m.first[i][node.robot[i] as usize].expect("assigned robot is allowed");
                    if f > node.lo[i] {
                        node.lo[i] = f;
                        changed = true;
                    }
                }
            }
        }
        for (k, pr) in m.pairs.iter().enumerate() {
            let (i, j) = (pr.i, pr.j);
            let can_ij = node.lo[i] + pr.g_ij <= node.hi[j];
            let can_ji = node.lo[j] + pr.g_ji <= node.hi[i];
            if !node.same_robot(pr) {
                // With several robots: neither order fits, so they cannot share a robot.
                if m.robots > 1 && !can_ij && !can_ji {
                    for (a, b) in [(i, j), (j, i)] {
                        if node.robot[a] != NO_ROBOT && node.banned[b] & (1 << node.robot[a]) == 0 {
                            node.banned[b] |= 1 << node.robot[a];
                            changed = true;
                        }
                    }
                }
                continue;
            }
            if node.order[k] == UNKNOWN {
                match (can_ij, can_ji) {
                    (false, false) => return false,
                    (true, false) => node.order[k] = I_FIRST,
                    (false, true) => node.order[k] = J_FIRST,
                    (true, true) => continue,
                }
                changed = true;
            }
            let (a, b, g) = if node.order[k] == I_FIRST {
                (i, j, pr.g_ij)
            } else {
                (j, i, pr.g_ji)
            };
            if node.lo[a] + g > node.lo[b] {
                node.lo[b] = node.lo[a] + g;
                changed = true;
            }
            if node.hi[b] - g < node.hi[a] {
                node.hi[a] = node.hi[b] - g;
                changed = true;
            }
            if node.lo[b] > node.hi[b] || node.lo[a] > node.hi[a] {
                return false;
            }
        }
        if !changed {
            return true;
        }
    }
}

/// Overload check per robot: its assigned tasks as preemptive jobs (cheapest incoming drive plus
/// duration, released at lo, due by hi plus duration) must pass earliest-deadline-first.
fn overloaded(m: &Model, node: &Node) -> bool {
    let mut jobs = Vec::with_capacity(m.n);
    for r in 0..m.robots {
        jobs.clear();
        for i in 0..m.n {
            if node.robot[i] == r as u8 {
                jobs.push((
                    node.lo[i] - m.min_in[i],
                    m.min_in[i] + m.d[i],
                    node.hi[i] + m.d[i],
                ));
            }
        }
        if jobs.len() > 1 && !crate::exact::edf_feasible(&mut jobs) {
            return true;
        }
    }
    false
}

/// Σ start bound when every task is assigned: per robot, preemptive shortest-remaining-time on
/// the same jobs as the overload check, minus the durations. Otherwise Σ lo.
fn srpt_bound(m: &Model, node: &Node) -> i64 {
    if node.robot.contains(&NO_ROBOT) {
        return i64::MIN;
    }
    let mut total = 0;
    for r in 0..m.robots {
        let mut jobs = Vec::new();
        let mut dur = 0;
        for i in 0..m.n {
            if node.robot[i] == r as u8 {
                jobs.push((node.lo[i] - m.min_in[i], m.min_in[i] + m.d[i]));
                dur += m.d[i];
            }
        }
        total += crate::exact::srpt_sum_completion(&mut jobs) - dur;
    }
    total
}

/// True if t = lo is a schedule: every task assigned and every same-robot pair separated.
fn lo_is_schedule(m: &Model, node: &Node) -> bool {
    if node.robot.contains(&NO_ROBOT) {
        return false;
    }
    m.pairs.iter().all(|pr| {
        !node.same_robot(pr)
            || node.lo[pr.i] + pr.g_ij <= node.lo[pr.j]
            || node.lo[pr.j] + pr.g_ji <= node.lo[pr.i]
    })
}

/// Column layout of one LP.
struct Cols {
    pre: Vec<Option<usize>>,
    /// x[i * robots + r]
    x: Vec<Option<usize>>,
    count: usize,
}

enum Coef {
    Const(f64),
    Var(usize),
}

/// One linear row Σ a·x (≤ or =) b, with its name for MPS.
pub struct Row {
    pub name: String,
    pub terms: Vec<(usize, f64)>,
    pub rhs: f64,
    pub eq: bool,
}

struct Lp {
    cols: Cols,
    rows: Vec<Row>,
}

/// The MIP rows at a node (the root's are the model as written).
fn build_lp(m: &Model, node: &Node) -> Lp {
    let n = m.n;
    let mut count = n;
    let pre: Vec<Option<usize>> = m
        .pairs
        .iter()
        .enumerate()
        .map(|(k, pr)| {
            let shared = (0..m.robots).any(|r| may_use(node, pr.i, r) && may_use(node, pr.j, r));
            (node.order[k] == UNKNOWN && shared).then(|| {
                count += 1;
                count - 1
            })
        })
        .collect();
    let mut x = vec![None; n * m.robots];
    if m.robots > 1 {
        for i in 0..n {
            if node.robot[i] == NO_ROBOT {
                for r in 0..m.robots {
                    if may_use(node, i, r) {
                        x[i * m.robots + r] = Some(count);
                        count += 1;
                    }
                }
            }
        }
    }
    let xcoef = |i: usize, r: usize| -> Coef {
        if m.robots == 1 {
            return Coef::Const(1.0);
        }
        match x[i * m.robots + r] {
            Some(c) => Coef::Var(c),
            None => Coef::Const(if node.robot[i] == r as u8 { 1.0 } else { 0.0 }),
        }
    };
    let mut rows = Vec::new();
    for (k, pr) in m.pairs.iter().enumerate() {
        let (i, j) = (pr.i, pr.j);
        let m_ij = (node.hi[i] + pr.g_ij - node.lo[j]) as f64;
        let m_ji = (node.hi[j] + pr.g_ji - node.lo[i]) as f64;
        for r in 0..m.robots {
            let (xi, xj) = (xcoef(i, r), xcoef(j, r));
            if matches!(xi, Coef::Const(v) if v == 0.0) || matches!(xj, Coef::Const(v) if v == 0.0)
            {
                continue;
            }
            // Row 1: t_i + g_ij − t_j ≤ M (1 − pre) + M (1 − x_ir) + M (1 − x_jr).
            // Row 2: t_j + g_ji − t_i ≤ M' pre + M' (1 − x_ir) + M' (1 − x_jr).
            for (row, big, sign) in [(1, m_ij, 1.0), (2, m_ji, -1.0)] {
                if big <= 0.0 {
                    continue; // always satisfied within the node's bounds
                }
                let g = if row == 1 { pr.g_ij } else { pr.g_ji } as f64;
                let mut terms = vec![(i, sign), (j, -sign)];
                let mut rhs = -g;
                // Row 1 relaxes with (1 − pre), row 2 with pre.
                match (pre[k], node.order[k]) {
                    (Some(c), _) => {
                        if row == 1 {
                            terms.push((c, big));
                            rhs += big;
                        } else {
                            terms.push((c, -big));
                        }
                    }
                    (None, o) => {
                        let pre_val = if o == I_FIRST {
                            1.0
                        } else if o == J_FIRST {
                            0.0
                        } else {
                            continue;
                        };
                        let relax = if row == 1 {
                            big * (1.0 - pre_val)
                        } else {
                            big * pre_val
                        };
                        if relax > 0.0 {
                            continue; // this side is inactive under the fixed order
                        }
                    }
                }
                for xc in [&xi, &xj] {
                    if let Coef::Var(c) = xc {
                        terms.push((*c, big));
                        rhs += big;
                    }
                }
                rows.push(Row {
                    name: format!("d{row}_{i}_{j}_r{r}"),
                    terms,
                    rhs,
                    eq: false,
                });
            }
        }
    }
    if m.robots > 1 {
        for i in 0..n {
            let vars: Vec<(usize, usize)> = (0..m.robots)
                .filter_map(|r| x[i * m.robots + r].map(|c| (r, c)))
                .collect();
            if vars.is_empty() {
                continue;
            }
            rows.push(Row {
                name: format!("assign_{i}"),
                terms: vars.iter().map(|&(_, c)| (c, 1.0)).collect(),
                rhs: 1.0,
                eq: true,
            });
            let mut terms = vec![(i, -1.0)];
            for &(r, c) in &vars {
                terms.push((
                    c,
                    m.first[i][r].expect("x exists only for allowed robots") as f64,
                ));
            }
            rows.push(Row {
                name: format!("release_{i}"),
                terms,
                rhs: 0.0,
                eq: false,
            });
        }
    }
    Lp {
        cols: Cols { pre, x, count },
        rows,
    }
}

fn may_use(node: &Node, i: usize, r: usize) -> bool {
    if node.robot[i] != NO_ROBOT {
        node.robot[i] == r as u8
    } else {
        node.banned[i] & (1 << r) == 0
    }
}

enum LpResult {
    Infeasible,
    Solved { obj: f64, x: Vec<f64> },
    Failed,
}

fn solve_lp(m: &Model, node: &Node, lp: &Lp) -> LpResult {
    let n = m.n;
    let nc = lp.cols.count;
    let (mut ri, mut cj, mut v, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = 0;
    let mut push = |terms: &[(usize, f64)],
                    rhs: f64,
                    ri: &mut Vec<usize>,
                    cj: &mut Vec<usize>,
                    v: &mut Vec<f64>,
                    b: &mut Vec<f64>| {
        for &(c, a) in terms {
            ri.push(row);
            cj.push(c);
            v.push(a);
        }
        b.push(rhs);
        row += 1;
    };
    let eqs: Vec<&Row> = lp.rows.iter().filter(|r| r.eq).collect();
    for r in &eqs {
        push(&r.terms, r.rhs, &mut ri, &mut cj, &mut v, &mut b);
    }
    let n_eq = eqs.len();
    for r in lp.rows.iter().filter(|r| !r.eq) {
        push(&r.terms, r.rhs, &mut ri, &mut cj, &mut v, &mut b);
    }
    for i in 0..n {
        push(
            &[(i, 1.0)],
            node.hi[i] as f64,
            &mut ri,
            &mut cj,
            &mut v,
            &mut b,
        );
        push(
            &[(i, -1.0)],
            -(node.lo[i] as f64),
            &mut ri,
            &mut cj,
            &mut v,
            &mut b,
        );
    }
    for c in lp.cols.pre.iter().flatten() {
        push(&[(*c, 1.0)], 1.0, &mut ri, &mut cj, &mut v, &mut b);
        push(&[(*c, -1.0)], 0.0, &mut ri, &mut cj, &mut v, &mut b);
    }
    for c in lp.cols.x.iter().flatten() {
        push(&[(*c, -1.0)], 0.0, &mut ri, &mut cj, &mut v, &mut b);
    }
    let n_rows = b.len();
    let a = CscMatrix::new_from_triplets(n_rows, nc, ri, cj, v);
    let pm = CscMatrix::<f64>::zeros((nc, nc));
    let mut q = vec![0.0; nc];
    if m.sum_start {
        q[..n].iter_mut().for_each(|x| *x = 1.0);
    }
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    if n_eq > 0 {
        cones.push(ZeroConeT(n_eq));
    }
    cones.push(NonnegativeConeT(n_rows - n_eq));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(100)
        .build()
        .expect("valid settings");
    let Ok(mut solver) = DefaultSolver::new(&pm, &q, &a, &b, &cones, settings) else {
        return LpResult::Failed;
    };
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => LpResult::Solved {
            obj: solver.solution.obj_val,
            x: solver.solution.x.clone(),
        },
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            LpResult::Infeasible
        }
        _ => LpResult::Failed,
    }
}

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
    let mut stack: Vec<(Node, i64)> = vec![(root, i64::MIN)];
    let mut best: Option<(i64, Node)> = None;
    let mut nodes = 0u64;
    let mut timed_out = false;
    while let Some((mut node, parent_bound)) = stack.pop() {
        if let Some((inc, _)) = &best {
            if parent_bound >= *inc {
                continue;
            }
        }
        if Instant::now() > deadline {
            stack.push((node, parent_bound));
            timed_out = true;
            break;
        }
        nodes += 1;
        if !propagate(&m, &mut node) || overloaded(&m, &node) {
            continue;
        }
        let lo_sum: i64 = if m.sum_start {
            node.lo.iter().sum::<i64>().max(srpt_bound(&m, &node))
        } else {
            0
        };
        if best.as_ref().is_some_and(|(inc, _)| lo_sum >= *inc) {
            continue;
        }
        if lo_is_schedule(&m, &node) {
            best = Some((lo_sum, node));
            if !m.sum_start {
                break;
            }
            continue;
        }
        let lp = build_lp(&m, &node);
        // The big-M relaxation is weak: measured on paper instances it never bounded above the
        // propagated earliest starts and the SRPT bound (0 of 1746 nodes on paper-006), while
        // costing ~0.5 ms a node. So it runs at the root and then every `LP_EVERY` nodes.
        let use_lp = nodes % LP_EVERY == 1;
        let lp_result = if use_lp {
            solve_lp(&m, &node, &lp)
        } else {
            LpResult::Failed
        };
        let (bound, values) = match lp_result {
            LpResult::Infeasible => continue,
            // Clarabel's accuracy is relative: keep a margin before rounding up to an integer bound.
            LpResult::Solved { obj, x } => (
                ((obj - 1e-5 * obj.abs() - 1e-3).ceil() as i64).max(lo_sum),
                Some(x),
            ),
            LpResult::Failed => (lo_sum, None),
        };
        if best.as_ref().is_some_and(|(inc, _)| bound >= *inc) {
            continue;
        }
        for child in branch(&m, &node, &lp, values.as_deref()) {
            stack.push((child, bound));
        }
    }
    let open_bound = stack.iter().map(|(_, b)| *b).min();
    Ok(match best {
        Some((cost, node)) => {
            let plan = node_plan(&m, &node);
            let status = if timed_out && m.sum_start {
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
        None if timed_out => Outcome {
            status: Status::Unknown,
            plan: None,
            objective: None,
            bound: None,
            nodes,
        },
        None => Outcome::infeasible(nodes),
    })
}

/// Children of a node, the one to explore first last (it is popped first).
fn branch(m: &Model, node: &Node, lp: &Lp, values: Option<&[f64]>) -> Vec<Node> {
    // Assignment first: the most fractional x.
    if m.robots > 1 {
        let mut pick: Option<(usize, usize, f64)> = None;
        for i in 0..m.n {
            if node.robot[i] != NO_ROBOT {
                continue;
            }
            // With LP values, the robot it leans to most; without, the earliest reachable.
            let (r, v) = (0..m.robots)
                .filter_map(|r| {
                    lp.cols.x[i * m.robots + r].map(|c| match values {
                        Some(v) => (r, v[c]),
                        None => (r, -(m.first[i][r].unwrap_or(i64::MAX) as f64)),
                    })
                })
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .expect("an unassigned task has allowed robots");
            let v = if values.is_some() {
                v
            } else {
                node.hi[i] as f64
            };
            if pick.is_none_or(|p| v < p.2) {
                pick = Some((i, r, v));
            }
        }
        if let Some((i, r, _)) = pick {
            let mut on = node.clone();
            on.robot[i] = r as u8;
            let mut off = node.clone();
            off.banned[i] |= 1 << r;
            return vec![off, on];
        }
    }
    // Orders: the pre closest to 1/2 among same-robot pairs still open.
    // Without LP values: the most constrained pair (least slack in its better order), the
    // order of the earlier lower bound first.
    let mut pick: Option<(usize, f64)> = None;
    let mut pick_key = f64::INFINITY;
    for (k, pr) in m.pairs.iter().enumerate() {
        if node.order[k] != UNKNOWN || !node.same_robot(pr) {
            continue;
        }
        let (v, key) = match (values, lp.cols.pre[k]) {
            (Some(x), Some(c)) => (x[c], (x[c] - 0.5).abs()),
            _ => {
                let slack_ij = node.hi[pr.j] - node.lo[pr.i] - pr.g_ij;
                let slack_ji = node.hi[pr.i] - node.lo[pr.j] - pr.g_ji;
                let v = if node.lo[pr.i] <= node.lo[pr.j] {
                    1.0
                } else {
                    0.0
                };
                (v, slack_ij.max(slack_ji) as f64)
            }
        };
        if key < pick_key {
            pick_key = key;
            pick = Some((k, v));
        }
    }
    let Some((k, v)) = pick else {
        return Vec::new();
    };
    let mut a = node.clone();
    a.order[k] = I_FIRST;
    let mut b = node.clone();
    b.order[k] = J_FIRST;
    if v >= 0.5 {
        vec![b, a]
    } else {
        vec![a, b]
    }
}

/// The root MIP in MPS format (free MPS: names without spaces), for outside solvers.
pub fn to_mps(p: &Problem, name: &str) -> Result<String, SolveError> {
    let m = Model::build(p)?;
    let root = m.root().unwrap_or_else(|| Node {
        lo: m.lo.clone(),
        hi: m.hi.clone(),
        order: vec![UNKNOWN; m.pairs.len()],
        robot: vec![if m.robots == 1 { 0 } else { NO_ROBOT }; m.n],
        banned: vec![0; m.n],
    });
    let lp = build_lp(&m, &root);
    let mut col_names = vec![String::new(); lp.cols.count];
    for (i, c) in col_names.iter_mut().enumerate().take(m.n) {
        *c = format!("t_{i}");
    }
    for (k, c) in lp.cols.pre.iter().enumerate() {
        if let Some(c) = c {
            col_names[*c] = format!("pre_{}_{}", m.pairs[k].i, m.pairs[k].j);
        }
    }
    for (ix, c) in lp.cols.x.iter().enumerate() {
        if let Some(c) = c {
            col_names[*c] = format!("x_{}_{}", ix / m.robots, ix % m.robots);
        }
    }
    let mut per_col: Vec<Vec<(String, f64)>> = vec![Vec::new(); lp.cols.count];
    if m.sum_start {
        for c in per_col.iter_mut().take(m.n) {
            c.push(("obj".into(), 1.0));
        }
    }
    for row in &lp.rows {
        for &(c, a) in &row.terms {
            per_col[c].push((row.name.clone(), a));
        }
    }
    let mut out = String::new();
    let _ = writeln!(out, "NAME {}", name.replace(char::is_whitespace, "_"));
    let _ = writeln!(out, "ROWS\n N obj");
    for row in &lp.rows {
        let _ = writeln!(out, " {} {}", if row.eq { "E" } else { "L" }, row.name);
    }
    let _ = writeln!(out, "COLUMNS");
    let mut in_int = false;
    for (c, name) in col_names.iter().enumerate() {
        let int = c >= m.n;
        if int != in_int {
            let _ = writeln!(
                out,
                "    MARKER 'MARKER' {}",
                if int { "'INTORG'" } else { "'INTEND'" }
            );
            in_int = int;
        }
        if per_col[c].is_empty() {
            let _ = writeln!(out, "    {name} obj 0");
        }
        for (row, a) in &per_col[c] {
            let _ = writeln!(out, "    {name} {row} {a}");
        }
    }
    if in_int {
        let _ = writeln!(out, "    MARKER 'MARKER' 'INTEND'");
    }
    let _ = writeln!(out, "RHS");
    for row in &lp.rows {
        if row.rhs != 0.0 {
            let _ = writeln!(out, "    rhs {} {}", row.name, row.rhs);
        }
    }
    let _ = writeln!(out, "BOUNDS");
    for (i, name) in col_names.iter().enumerate() {
        if i < m.n {
            let _ = writeln!(out, " LO bnd {name} {}", root.lo[i]);
            let _ = writeln!(out, " UP bnd {name} {}", root.hi[i]);
        } else {
            let _ = writeln!(out, " BV bnd {name}");
        }
    }
    let _ = writeln!(out, "ENDATA");
    Ok(out)
}
