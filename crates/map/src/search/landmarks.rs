//! ALT landmarks: shortest times from a few far-apart nodes to every node, whose differences
//! bound any node's time to the goal from below.

use std::collections::BinaryHeap;

use crate::graph::Edge;

/// ALT lower bounds: shortest times from a few far-apart *landmark* nodes to every node, over
/// the whole building (drives and rides). By the triangle inequality `|d(L, g) − d(L, n)|`
/// bounds the time from `n` to `g` from below for every landmark `L`, and the largest of these
/// follows the corridors where the straight line cuts through walls.
#[derive(Debug, Clone, Default)]
pub(crate) struct Landmarks {
    count: usize,
    /// Node-major: `time_s[n * count + l]`, seconds from landmark `l` to node `n`.
    time_s: Vec<f64>,
}

impl Landmarks {
    /// Picks `count` landmarks farthest apart (each the node farthest from those already
    /// chosen) and stores their shortest times to every node.
    pub(crate) fn build(adj: &[Vec<Edge>], count: usize) -> Self {
        let n = adj.len();
        if n == 0 || count == 0 {
            return Self::default();
        }
        let mut nearest = vec![f64::INFINITY; n];
        let mut rows: Vec<Vec<f64>> = Vec::with_capacity(count);
        // The first landmark: the node farthest from node 0.
        let mut next = farthest(&dijkstra(adj, 0), None);
        while rows.len() < count {
            let Some(l) = next else { break };
            let d = dijkstra(adj, l);
            for (m, &t) in nearest.iter_mut().zip(&d) {
                *m = m.min(t);
            }
            rows.push(d);
            next = farthest(&nearest, Some(&rows));
        }
        let count = rows.len();
        let mut time_s = vec![f64::INFINITY; n * count];
        for (l, row) in rows.iter().enumerate() {
            for (k, &t) in row.iter().enumerate() {
                time_s[k * count + l] = t;
            }
        }
        Landmarks { count, time_s }
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Times from every landmark to node `k`.
    pub(crate) fn row(&self, k: usize) -> &[f64] {
        &self.time_s[k * self.count..(k + 1) * self.count]
    }

    /// Times from every landmark to a point joined to the nodes `links` (node, seconds): the
    /// least over its links, exactly its time on the roadmap with it added.
    pub(crate) fn row_via(&self, links: impl Iterator<Item = (u32, f64)>) -> Vec<f64> {
        let mut out = vec![f64::INFINITY; self.count];
        for (k, t) in links {
            for (o, d) in out.iter_mut().zip(self.row(k as usize)) {
                *o = o.min(d + t);
            }
        }
        out
    }

    /// The lower bound of the time from node `k` to the goal whose row is `goal`; infinite
    /// when `k` cannot reach it.
    pub(crate) fn bound(&self, k: usize, goal: &[f64]) -> f64 {
        let mut best: f64 = 0.0;
        for (&dg, &dn) in goal.iter().zip(self.row(k)) {
            if dg.is_finite() {
                if !dn.is_finite() {
                    return f64::INFINITY;
                }
                best = best.max((dg - dn).abs());
            }
        }
        best
    }
}

/// The reachable node with the largest `d`, skipping nodes that already are landmarks.
fn farthest(d: &[f64], chosen: Option<&[Vec<f64>]>) -> Option<usize> {
    let is_landmark = |k: usize| chosen.is_some_and(|rows| rows.iter().any(|r| r[k] == 0.0));
    d.iter()
        .enumerate()
        .filter(|(k, t)| t.is_finite() && **t > 0.0 && !is_landmark(*k))
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, _)| k)
}

/// Shortest times from `src` to every node (drives and rides).
fn dijkstra(adj: &[Vec<Edge>], src: usize) -> Vec<f64> {
    #[derive(PartialEq)]
    struct Item(f64, u32);
    impl Eq for Item {}
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0)
        }
    }
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    let mut d = vec![f64::INFINITY; adj.len()];
    let mut heap = BinaryHeap::new();
    d[src] = 0.0;
    heap.push(Item(0.0, src as u32));
    while let Some(Item(t, u)) = heap.pop() {
        if t > d[u as usize] {
            continue;
        }
        for e in &adj[u as usize] {
            let nt = t + e.time_s;
            if nt < d[e.to as usize] {
                d[e.to as usize] = nt;
                heap.push(Item(nt, e.to));
            }
        }
    }
    d
}
