//! Choosing a node's children: an assignment first (the most fractional x, or without LP
//! values the earliest reachable robot), then an order (the pre closest to 1/2, or the most
//! constrained pair).

use super::lp::Lp;
use super::model::{Model, Node, I_FIRST, J_FIRST, NO_ROBOT, UNKNOWN};

/// Children of a node, the one to explore first last (it is popped first).
pub(super) fn branch(m: &Model, node: &Node, lp: &Lp, values: Option<&[f64]>) -> Vec<Node> {
    if m.robots > 1 {
        if let Some((i, r)) = assignment_to_branch(m, node, lp, values) {
            let mut on = node.clone();
            on.robot[i] = r as u8;
            let mut off = node.clone();
            off.banned[i] |= 1 << r;
            return vec![off, on];
        }
    }
    let Some((k, v)) = order_to_branch(m, node, lp, values) else {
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

/// The (task, robot) to branch on: the most fractional x among unassigned tasks.
fn assignment_to_branch(
    m: &Model,
    node: &Node,
    lp: &Lp,
    values: Option<&[f64]>,
) -> Option<(usize, usize)> {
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
    pick.map(|(i, r, _)| (i, r))
}

/// The pair (index, value of pre) to branch on: the pre closest to 1/2 among same-robot pairs
/// still open. Without LP values: the most constrained pair (least slack in its better order),
/// the order of the earlier lower bound first.
fn order_to_branch(
    m: &Model,
    node: &Node,
    lp: &Lp,
    values: Option<&[f64]>,
) -> Option<(usize, f64)> {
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
    pick
}
