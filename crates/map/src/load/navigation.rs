//! The structure stage of the hand-made `[navigation]` graph: node ids unique and distinct
//! from location names, on existing floors, with finite coordinates; edges between known
//! ends on one floor, each pair joined once.

use std::collections::{HashMap, HashSet};

use super::checker::Checker;
use crate::file::NavigationFile;
use crate::geometry::Point;
use crate::model::{NavEdge, NavGraph, NavNode};

impl Checker {
    /// The `[navigation]` section: ids, floors, numbers and the edges' ends.
    pub(super) fn navigation(
        &mut self,
        raw: &NavigationFile,
        levels: &HashSet<i32>,
        names: &HashMap<String, i32>,
    ) -> NavGraph {
        let (nodes, floor_of) = self.nav_nodes(raw, levels, names);
        let edges = self.nav_edges(raw, &floor_of, names);
        NavGraph { nodes, edges }
    }

    /// The valid nodes, and each one's floor by id.
    fn nav_nodes(
        &mut self,
        raw: &NavigationFile,
        levels: &HashSet<i32>,
        names: &HashMap<String, i32>,
    ) -> (Vec<NavNode>, HashMap<String, i32>) {
        let mut nodes = Vec::new();
        let mut floor_of: HashMap<String, i32> = HashMap::new();
        for (i, sn) in raw.nodes.iter().enumerate() {
            let n = sn.get_ref();
            let item = format!(
                "navigation node #{} {:?}{}",
                i + 1,
                n.id,
                self.line(sn.span())
            );
            let lv = levels.contains(&n.floor).then_some(n.floor);
            if n.id.trim().is_empty() {
                self.err(lv, item, "the node has no id");
            } else if lv.is_none() {
                self.err(None, item, format!("floor {} does not exist", n.floor));
            } else if let Some(lf) = names.get(&n.id) {
                self.err(
                    lv,
                    item,
                    format!("the id is also the name of a location (on floor {lf}); edges name both, so they must differ"),
                );
            } else if floor_of.contains_key(&n.id) {
                self.err(lv, item, "another navigation node has the same id");
            } else if !(n.x.is_finite() && n.y.is_finite()) {
                self.err(lv, item, "non-finite coordinate");
            } else {
                floor_of.insert(n.id.clone(), n.floor);
                self.node_items.insert(n.id.clone(), item);
                nodes.push(NavNode {
                    id: n.id.clone(),
                    floor: n.floor,
                    at: Point::new(n.x, n.y),
                });
            }
        }
        (nodes, floor_of)
    }

    /// The valid edges: both ends known (a node or a location), distinct, on one floor; a
    /// pair joined again is a warning and kept once.
    fn nav_edges(
        &mut self,
        raw: &NavigationFile,
        floor_of: &HashMap<String, i32>,
        names: &HashMap<String, i32>,
    ) -> Vec<NavEdge> {
        let mut edges = Vec::new();
        let mut seen: HashSet<(String, String)> = HashSet::new();
        for (i, se) in raw.edges.iter().enumerate() {
            let [a, b] = se.get_ref();
            let item = format!(
                "navigation edge #{} [{a:?}, {b:?}]{}",
                i + 1,
                self.line(se.span())
            );
            let end = |x: &str| floor_of.get(x).or_else(|| names.get(x)).copied();
            let (fa, fb) = (end(a), end(b));
            for (name, f) in [(a, fa), (b, fb)] {
                if f.is_none() {
                    self.err(
                        None,
                        &item,
                        format!("unknown node {name:?}: neither a navigation node nor a location"),
                    );
                }
            }
            let (Some(fa), Some(fb)) = (fa, fb) else {
                continue;
            };
            if a == b {
                self.err(Some(fa), item, "the edge joins a node to itself");
            } else if fa != fb {
                self.err(
                    None,
                    item,
                    format!("{a:?} is on floor {fa} and {b:?} on floor {fb}: floors are joined by elevators, not edges"),
                );
            } else {
                let key = if a < b {
                    (a.clone(), b.clone())
                } else {
                    (b.clone(), a.clone())
                };
                if !seen.insert(key) {
                    self.warn(Some(fa), item, "the same two nodes are joined again");
                    continue;
                }
                self.edge_items.push(item);
                edges.push(NavEdge {
                    floor: fa,
                    a: a.clone(),
                    b: b.clone(),
                });
            }
        }
        edges
    }
}
