//! The root MIP written in free MPS, for outside solvers (e.g. to compare with the paper's).

use std::fmt::Write as _;

use super::lp::{build_lp, Lp};
use super::model::{Model, Node, NO_ROBOT, UNKNOWN};
use crate::outcome::SolveError;
use crate::problem::Problem;

/// The root MIP in MPS format (free MPS: names without spaces), for outside solvers.
pub fn to_mps(p: &Problem, name: &str) -> Result<String, SolveError> {
    let m = Model::build(p)?;
    // An infeasible root is still written, as the model without its bans.
    let root = m.root().unwrap_or_else(|| Node {
        lo: m.lo.clone(),
        hi: m.hi.clone(),
        order: vec![UNKNOWN; m.pairs.len()],
        robot: vec![if m.robots == 1 { 0 } else { NO_ROBOT }; m.n],
        banned: vec![0; m.n],
    });
    let lp = build_lp(&m, &root);
    let col_names = column_names(&m, &lp);
    let mut out = String::new();
    let _ = writeln!(out, "NAME {}", name.replace(char::is_whitespace, "_"));
    let _ = writeln!(out, "ROWS\n N obj");
    for row in &lp.rows {
        let _ = writeln!(out, " {} {}", if row.eq { "E" } else { "L" }, row.name);
    }
    write_columns(&mut out, &m, &lp, &col_names);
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

/// t_i, pre_i_j and x_i_r, in column order.
fn column_names(m: &Model, lp: &Lp) -> Vec<String> {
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
    col_names
}

/// The COLUMNS section: each column's entries (objective and rows), the binaries between
/// integer markers.
fn write_columns(out: &mut String, m: &Model, lp: &Lp, col_names: &[String]) {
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
}
