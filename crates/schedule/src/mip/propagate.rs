//! What a node's windows, orders and assignments imply before any LP: tightened windows, fixed
//! orders, robots banned or forced, and the cheap checks and bounds on the result (overload,
//! SRPT, whether the earliest starts already are a schedule).

use super::model::{Model, Node, Pair, I_FIRST, J_FIRST, NO_ROBOT, UNKNOWN};
use crate::bounds::{edf_feasible, srpt_sum_completion};

/// Propagates windows, orders and assignments to a fixpoint. False: the node is infeasible.
pub(super) fn propagate(m: &Model, node: &mut Node) -> bool {
    loop {
        let mut changed = false;
        if m.robots > 1 {
            for i in 0..m.n {
                match narrow_robots(m, node, i) {
                    None => return false,
                    Some(c) => changed |= c,
                }
            }
            changed |= raise_to_assigned(m, node);
        }
        for (k, pr) in m.pairs.iter().enumerate() {
            match propagate_pair(m, node, k, pr) {
                None => return false,
                Some(c) => changed |= c,
            }
        }
        if !changed {
            return true;
        }
    }
}

/// An unassigned task with one robot left gets it; its earliest start rises to the earliest
/// on the robots it may still use. None: no robot is left. Some(changed).
fn narrow_robots(m: &Model, node: &mut Node, i: usize) -> Option<bool> {
    if node.robot[i] != NO_ROBOT {
        return Some(false);
    }
    let mut changed = false;
    let allowed: Vec<usize> = (0..m.robots)
        .filter(|&r| node.banned[i] & (1 << r) == 0)
        .collect();
    match allowed.as_slice() {
        [] => return None,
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
    Some(changed)
}

/// An assigned task starts no earlier than its robot can reach it. True if a window changed.
fn raise_to_assigned(m: &Model, node: &mut Node) -> bool {
    let mut changed = false;
    for i in 0..m.n {
        if node.robot[i] != NO_ROBOT {
            let f = m.first[i][node.robot[i] as usize].expect("assigned robot is allowed");
            if f > node.lo[i] {
                node.lo[i] = f;
                changed = true;
            }
        }
    }
    changed
}

/// One pair (index k): on different robots, bans sharing one when neither order fits; on the
/// same robot, fixes the only order that fits and tightens both windows to it. None: the node
/// is infeasible. Some(changed).
fn propagate_pair(m: &Model, node: &mut Node, k: usize, pr: &Pair) -> Option<bool> {
    let (i, j) = (pr.i, pr.j);
    let can_ij = node.lo[i] + pr.g_ij <= node.hi[j];
    let can_ji = node.lo[j] + pr.g_ji <= node.hi[i];
    let mut changed = false;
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
        return Some(changed);
    }
    if node.order[k] == UNKNOWN {
        match (can_ij, can_ji) {
            (false, false) => return None,
            (true, false) => node.order[k] = I_FIRST,
            (false, true) => node.order[k] = J_FIRST,
            (true, true) => return Some(false),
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
        return None;
    }
    Some(changed)
}

/// Overload check per robot: its assigned tasks as preemptive jobs (cheapest incoming drive plus
/// duration, released at lo, due by hi plus duration) must pass earliest-deadline-first.
pub(super) fn overloaded(m: &Model, node: &Node) -> bool {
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
        if jobs.len() > 1 && !edf_feasible(&mut jobs) {
            return true;
        }
    }
    false
}

/// Σ start bound when every task is assigned: per robot, preemptive shortest-remaining-time on
/// the same jobs as the overload check, minus the durations. Otherwise Σ lo.
pub(super) fn srpt_bound(m: &Model, node: &Node) -> i64 {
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
        total += srpt_sum_completion(&mut jobs) - dur;
    }
    total
}

/// True if t = lo is a schedule: every task assigned and every same-robot pair separated.
pub(super) fn lo_is_schedule(m: &Model, node: &Node) -> bool {
    if node.robot.contains(&NO_ROBOT) {
        return false;
    }
    m.pairs.iter().all(|pr| {
        !node.same_robot(pr)
            || node.lo[pr.i] + pr.g_ij <= node.lo[pr.j]
            || node.lo[pr.j] + pr.g_ji <= node.lo[pr.i]
    })
}
