//! A* on the roadmap plus one query's overlay, on time: the lobby bound across floors, the
//! ALT landmarks, pockets skipped, blockers respected.

use std::collections::HashSet;

use super::navmap::NavMap;
use super::overlay::Overlay;
use crate::graph::{Edge, Node, QueueItem};
use crate::search::{Heuristic, Scratch, NO_POCKET, SCRATCH};

/// What one A* run prunes and bounds with.
struct Rules<'a> {
    h: Heuristic,
    /// The landmarks' times to the goal, when their bounds hold for this query.
    goal_row: Option<Vec<f64>>,
    open_pockets: Option<&'a [u32]>,
    /// Roadmap nodes a blocker leaves too little room at.
    blocked_nodes: HashSet<u32>,
}

impl NavMap {
    /// A* from `s` to `g` on the roadmap plus `ov`, on time. `across_floors`: the lower bound
    /// through elevator lobbies (else the reference search's); `open_pockets`: skip every
    /// pocket not listed (`None`: skip none).
    pub(super) fn astar(
        &self,
        s: u32,
        g: u32,
        ov: &Overlay,
        across_floors: bool,
        open_pockets: Option<&[u32]>,
    ) -> Option<Vec<u32>> {
        let rules = Rules {
            h: self.heuristic(self.node(g, ov), across_floors),
            goal_row: self.goal_row(g, ov, across_floors),
            open_pockets,
            blocked_nodes: self.blocked_nodes(ov),
        };
        let total = ov.base as usize + ov.nodes.len();
        SCRATCH.with_borrow_mut(|sc| {
            sc.reset(total);
            let hs = self.bound(&rules, s, self.node(s, ov), ov);
            if !hs.is_finite() {
                return None;
            }
            sc.set(s, 0.0, u32::MAX);
            sc.heap.push(QueueItem {
                f: hs,
                g: 0.0,
                node: s,
            });
            while let Some(QueueItem { g: gu, node: u, .. }) = sc.heap.pop() {
                if gu > sc.best(u) {
                    continue;
                }
                if u == g {
                    return Some(trace_back(sc, s, g));
                }
                self.relax(&rules, sc, u, gu, ov);
            }
            None
        })
    }

    /// ALT bounds hold on the roadmap with the goal added; a blocker's ring nodes could make
    /// a way the bounds do not know of, so they are left out then.
    fn goal_row(&self, g: u32, ov: &Overlay, across_floors: bool) -> Option<Vec<f64>> {
        (across_floors && ov.blockers.is_empty() && !self.landmarks.is_empty()).then(|| {
            if g < ov.base {
                self.landmarks.row(g as usize).to_vec()
            } else {
                let links = ov.adj.get(&g).map(Vec::as_slice).unwrap_or(&[]);
                self.landmarks.row_via(
                    links
                        .iter()
                        .filter(|e| e.to < ov.base)
                        .map(|e| (e.to, e.time_s)),
                )
            }
        })
    }

    fn blocked_nodes(&self, ov: &Overlay) -> HashSet<u32> {
        if ov.blockers.is_empty() {
            return HashSet::new();
        }
        (0..ov.base)
            .filter(|&k| {
                let n = self.nodes[k as usize];
                !self.point_ok(n.floor, n.p, ov)
            })
            .collect()
    }

    /// The lower bound at node k: the lobby bound, raised by the landmarks' where they hold.
    fn bound(&self, rules: &Rules, k: u32, n: Node, ov: &Overlay) -> f64 {
        let lobby = rules.h.at(n.floor, n.p);
        match &rules.goal_row {
            Some(row) if k < ov.base => lobby.max(self.landmarks.bound(k as usize, row)),
            _ => lobby,
        }
    }

    /// Is roadmap node v in a pocket the query does not open?
    fn skipped(&self, rules: &Rules, v: u32, ov: &Overlay) -> bool {
        rules.open_pockets.is_some_and(|open| {
            v < ov.base && {
                let p = self.node_pocket[v as usize];
                p != NO_POCKET && !open.contains(&p)
            }
        })
    }

    /// Pushes every neighbour of u (reached at time gu) that this way reaches sooner.
    fn relax(&self, rules: &Rules, sc: &mut Scratch, u: u32, gu: f64, ov: &Overlay) {
        let nu = self.node(u, ov);
        let base_edges: &[Edge] = if u < ov.base {
            &self.adj[u as usize]
        } else {
            &[]
        };
        let extra = ov.adj.get(&u).map(Vec::as_slice).unwrap_or(&[]);
        for e in base_edges.iter().chain(extra) {
            let v = e.to;
            let ng = gu + e.time_s;
            if ng >= sc.best(v) || self.skipped(rules, v, ov) || rules.blocked_nodes.contains(&v) {
                continue;
            }
            let nv = self.node(v, ov);
            if e.ride.is_none()
                && !ov.blockers.is_empty()
                && u < ov.base
                && v < ov.base
                && !self.blockers_clear(nu.floor, nu.p, nv.p, ov)
            {
                continue;
            }
            let hv = self.bound(rules, v, nv, ov);
            if !hv.is_finite() {
                continue;
            }
            sc.set(v, ng, u);
            sc.heap.push(QueueItem {
                f: ng + hv,
                g: ng,
                node: v,
            });
        }
    }
}

/// The nodes from s to g, following the search's predecessors back from g.
fn trace_back(sc: &Scratch, s: u32, g: u32) -> Vec<u32> {
    let mut path = vec![g];
    let mut k = g;
    while k != s {
        k = sc.prev(k);
        path.push(k);
    }
    path.reverse();
    path
}
