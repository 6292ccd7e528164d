//! The LP relaxation at a node: its columns (start times, open orders, open assignments), its
//! rows (the big-M disjunctions with the node's bounds, assignment and release rows), and its
//! solution by clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};

use super::model::{Model, Node, Pair, I_FIRST, J_FIRST, NO_ROBOT, UNKNOWN};

/// Column layout of one LP.
pub(super) struct Cols {
    /// Per pair of the model: the column of pre_ij while its order is open.
    pub(super) pre: Vec<Option<usize>>,
    /// x[i * robots + r]
    pub(super) x: Vec<Option<usize>>,
    pub(super) count: usize,
}

enum Coef {
    Const(f64),
    Var(usize),
}

impl Coef {
    fn is_zero(&self) -> bool {
        matches!(self, Coef::Const(v) if *v == 0.0)
    }
}

/// One linear row Σ a·x (≤ or =) b, with its name for MPS.
pub struct Row {
    pub name: String,
    pub terms: Vec<(usize, f64)>,
    pub rhs: f64,
    pub eq: bool,
}

pub(super) struct Lp {
    pub(super) cols: Cols,
    pub(super) rows: Vec<Row>,
}

/// The MIP rows at a node (the root's are the model as written).
pub(super) fn build_lp(m: &Model, node: &Node) -> Lp {
    let cols = columns(m, node);
    let mut rows = Vec::new();
    for (k, pr) in m.pairs.iter().enumerate() {
        disjunction_rows(m, node, &cols, k, pr, &mut rows);
    }
    if m.robots > 1 {
        assignment_rows(m, &cols, &mut rows);
    }
    Lp { cols, rows }
}

/// The columns: t_i first (0..n), then pre_ij for each open order of a pair that could share
/// a robot, then x_ir for each unassigned task and robot it may use.
fn columns(m: &Model, node: &Node) -> Cols {
    let n = m.n;
    let mut count = n;
    let pre: Vec<Option<usize>> = m
        .pairs
        .iter()
        .enumerate()
        .map(|(k, pr)| {
            let shared = (0..m.robots).any(|r| node.may_use(pr.i, r) && node.may_use(pr.j, r));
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
                    if node.may_use(i, r) {
                        x[i * m.robots + r] = Some(count);
                        count += 1;
                    }
                }
            }
        }
    }
    Cols { pre, x, count }
}

/// x_ir in a row: its column, or the constant it is fixed to at this node.
fn x_coef(m: &Model, node: &Node, cols: &Cols, i: usize, r: usize) -> Coef {
    if m.robots == 1 {
        return Coef::Const(1.0);
    }
    match cols.x[i * m.robots + r] {
        Some(c) => Coef::Var(c),
        None => Coef::Const(if node.robot[i] == r as u8 { 1.0 } else { 0.0 }),
    }
}

/// Pair k's two disjunctions per robot both tasks may use, with big-Ms from the node's bounds.
fn disjunction_rows(m: &Model, node: &Node, cols: &Cols, k: usize, pr: &Pair, rows: &mut Vec<Row>) {
    let (i, j) = (pr.i, pr.j);
    let m_ij = (node.hi[i] + pr.g_ij - node.lo[j]) as f64;
    let m_ji = (node.hi[j] + pr.g_ji - node.lo[i]) as f64;
    for r in 0..m.robots {
        let (xi, xj) = (x_coef(m, node, cols, i, r), x_coef(m, node, cols, j, r));
        if xi.is_zero() || xj.is_zero() {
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
            if !order_relaxation(node, cols, k, row, big, &mut terms, &mut rhs) {
                continue;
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

/// Adds pair k's order term to disjunction `row` (row 1 relaxes with 1 − pre, row 2 with pre).
/// False when the row is inactive: the order is fixed the other way, or unknown without a
/// column (the pair cannot share a robot).
fn order_relaxation(
    node: &Node,
    cols: &Cols,
    k: usize,
    row: i32,
    big: f64,
    terms: &mut Vec<(usize, f64)>,
    rhs: &mut f64,
) -> bool {
    if let Some(c) = cols.pre[k] {
        if row == 1 {
            terms.push((c, big));
            *rhs += big;
        } else {
            terms.push((c, -big));
        }
        return true;
    }
    let pre_val = match node.order[k] {
        I_FIRST => 1.0,
        J_FIRST => 0.0,
        _ => return false,
    };
    let relax = if row == 1 {
        big * (1.0 - pre_val)
    } else {
        big * pre_val
    };
    // A positive relaxation: this side is inactive under the fixed order.
    relax <= 0.0
}

/// Per unassigned task: Σ_r x_ir = 1, and t_i ≥ Σ_r first_start(r, i) x_ir.
fn assignment_rows(m: &Model, cols: &Cols, rows: &mut Vec<Row>) {
    for i in 0..m.n {
        let vars: Vec<(usize, usize)> = (0..m.robots)
            .filter_map(|r| cols.x[i * m.robots + r].map(|c| (r, c)))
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

pub(super) enum LpResult {
    Infeasible,
    Solved { obj: f64, x: Vec<f64> },
    Failed,
}

/// The constraint matrix in triplets, row by row, with its right-hand sides.
#[derive(Default)]
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    values: Vec<f64>,
    rhs: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, terms: &[(usize, f64)], rhs: f64) {
        let row = self.rhs.len();
        for &(c, a) in terms {
            self.rows.push(row);
            self.cols.push(c);
            self.values.push(a);
        }
        self.rhs.push(rhs);
    }
}

/// The LP's rows for clarabel: equalities first (its zero cone), then the inequalities, the
/// node's time bounds and the binaries' [0, 1] bounds. Returns the rows and the equality count.
fn constraint_rows(m: &Model, node: &Node, lp: &Lp) -> (Triplets, usize) {
    let mut t = Triplets::default();
    let eqs: Vec<&Row> = lp.rows.iter().filter(|r| r.eq).collect();
    for r in &eqs {
        t.push(&r.terms, r.rhs);
    }
    for r in lp.rows.iter().filter(|r| !r.eq) {
        t.push(&r.terms, r.rhs);
    }
    for i in 0..m.n {
        t.push(&[(i, 1.0)], node.hi[i] as f64);
        t.push(&[(i, -1.0)], -(node.lo[i] as f64));
    }
    for c in lp.cols.pre.iter().flatten() {
        t.push(&[(*c, 1.0)], 1.0);
        t.push(&[(*c, -1.0)], 0.0);
    }
    for c in lp.cols.x.iter().flatten() {
        t.push(&[(*c, -1.0)], 0.0);
    }
    (t, eqs.len())
}

pub(super) fn solve_lp(m: &Model, node: &Node, lp: &Lp) -> LpResult {
    let nc = lp.cols.count;
    let (t, n_eq) = constraint_rows(m, node, lp);
    let n_rows = t.rhs.len();
    let a = CscMatrix::new_from_triplets(n_rows, nc, t.rows, t.cols, t.values);
    let pm = CscMatrix::<f64>::zeros((nc, nc));
    let mut q = vec![0.0; nc];
    if m.sum_start {
        q[..m.n].iter_mut().for_each(|x| *x = 1.0);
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
    let Ok(mut solver) = DefaultSolver::new(&pm, &q, &a, &t.rhs, &cones, settings) else {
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
