//! The roadmap as a graph, below both the planner ([`crate::plan`]) and its search's index
//! ([`crate::search`]): a node is a point on a floor, an edge a drive or an elevator ride with
//! its length and time, and [`QueueItem`] the entry of every A* and Dijkstra queue over them.

use std::cmp::Ordering;

use crate::geometry::Point;

#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    /// Index into `NavMap::floors`.
    pub(crate) floor: usize,
    pub(crate) p: Point,
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct Edge {
    pub(crate) to: u32,
    pub(crate) length_m: f64,
    pub(crate) time_s: f64,
    /// The elevator ridden, for elevator edges.
    pub(crate) ride: Option<u16>,
}

#[derive(PartialEq)]
pub(crate) struct QueueItem {
    pub(crate) f: f64,
    pub(crate) g: f64,
    pub(crate) node: u32,
}

impl Eq for QueueItem {}

impl Ord for QueueItem {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on f, ties by larger g (deeper first).
        o.f.total_cmp(&self.f).then(self.g.total_cmp(&o.g))
    }
}

impl PartialOrd for QueueItem {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
