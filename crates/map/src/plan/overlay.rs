//! What one query adds to the roadmap: its blockers, ring nodes round them and the start and
//! goal linked to nodes in sight; and the checks of points and segments against the grid and
//! the blockers.

use std::collections::HashMap;

use super::navmap::NavMap;
use crate::geometry::{Point, Rect, Shape};
use crate::graph::{Edge, Node};

/// Obstacles added for one query, with the roadmap extended around them.
pub(super) struct Overlay<'a> {
    pub(super) blockers: Vec<(usize, &'a Shape, Rect)>,
    pub(super) nodes: Vec<Node>,
    /// Adjacency of overlay nodes (ids from `base`), and extra edges from base nodes.
    pub(super) adj: HashMap<u32, Vec<Edge>>,
    pub(super) base: u32,
}

impl Overlay<'_> {
    pub(super) fn empty(base: u32) -> Self {
        Overlay {
            blockers: Vec::new(),
            nodes: Vec::new(),
            adj: HashMap::new(),
            base,
        }
    }
}

impl NavMap {
    pub(super) fn node(&self, id: u32, ov: &Overlay) -> Node {
        if id < ov.base {
            self.nodes[id as usize]
        } else {
            ov.nodes[(id - ov.base) as usize]
        }
    }

    pub(super) fn point_ok(&self, fi: usize, p: Point, ov: &Overlay) -> bool {
        let need = self.config.required_clearance_m();
        self.floors[fi].grid.traversable(p)
            && ov
                .blockers
                .iter()
                .filter(|(bf, _, _)| *bf == fi)
                .all(|(_, s, _)| s.distance(p) >= need)
    }

    pub(super) fn segment_ok(&self, fi: usize, a: Point, b: Point, ov: &Overlay) -> bool {
        self.blockers_clear(fi, a, b, ov) && self.floors[fi].grid.segment_free(a, b)
    }

    pub(super) fn blockers_clear(&self, fi: usize, a: Point, b: Point, ov: &Overlay) -> bool {
        let need = self.config.required_clearance_m();
        let seg = Rect::from_corners(a, b).inflate(need);
        ov.blockers.iter().all(|(bf, s, r)| {
            *bf != fi
                || r.max.x < seg.min.x
                || r.min.x > seg.max.x
                || r.max.y < seg.min.y
                || r.min.y > seg.max.y
                || s.segment_distance(a, b) >= need
        })
    }

    pub(super) fn free_point_near(
        &self,
        fi: usize,
        p: Point,
        radius: f64,
        ov: &Overlay,
    ) -> Option<Point> {
        if self.point_ok(fi, p, ov) {
            return Some(p);
        }
        let grid = &self.floors[fi].grid;
        let cell = grid.cell_m;
        let mut best: Option<(f64, Point)> = None;
        let n = (radius / cell).ceil() as i64;
        for dj in -n..=n {
            for di in -n..=n {
                let q = Point::new(p.x + di as f64 * cell, p.y + dj as f64 * cell);
                let Some((i, j)) = grid.cell(q) else { continue };
                let c = grid.center(i, j);
                let d = c.dist(p);
                if d <= radius && best.is_none_or(|(bd, _)| d < bd) && self.point_ok(fi, c, ov) {
                    best = Some((d, c));
                }
            }
        }
        best.map(|(_, c)| c)
    }

    /// Extra nodes around a blocker so paths can go round it.
    pub(super) fn ring_nodes(&self, fi: usize, shape: &Shape, ov: &mut Overlay) {
        let need = self.config.required_clearance_m();
        let r = shape.bounds().inflate(need + 0.15);
        let c = r.center();
        let candidates = [
            r.min,
            Point::new(r.max.x, r.min.y),
            r.max,
            Point::new(r.min.x, r.max.y),
            Point::new(c.x, r.min.y),
            Point::new(c.x, r.max.y),
            Point::new(r.min.x, c.y),
            Point::new(r.max.x, c.y),
        ];
        for p in candidates {
            if self.point_ok(fi, p, ov) {
                self.attach(fi, p, ov);
            }
        }
    }

    /// Adds `p` as an overlay node linked to visible roadmap and overlay nodes nearby.
    pub(super) fn attach(&self, fi: usize, p: Point, ov: &mut Overlay) -> u32 {
        let id = ov.base + ov.nodes.len() as u32;
        let range = self.config.edge_range_m;
        let mut links = Vec::new();
        let try_within = |within: f64, links: &mut Vec<(u32, f64)>| {
            let range = self.floor_nodes[fi].clone();
            let mut cand: Vec<(f64, u32)> = self.nodes[range.clone()]
                .iter()
                .zip(range)
                .map(|(n, k)| (n.p.dist(p), k as u32))
                .chain(
                    ov.nodes
                        .iter()
                        .enumerate()
                        .filter(|(_, n)| n.floor == fi)
                        .map(|(k, n)| (n.p.dist(p), ov.base + k as u32)),
                )
                .filter(|(d, _)| *d <= within)
                .collect();
            cand.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (d, k) in cand {
                let q = self.node(k, ov).p;
                if self.segment_ok(fi, p, q, ov) {
                    links.push((k, d));
                }
            }
        };
        try_within(range, &mut links);
        if links.is_empty() {
            try_within(range * 4.0, &mut links);
        }
        if links.is_empty() && self.hand_made.is_some() {
            // A hand-made graph's nodes may be far apart: any node in sight will do.
            try_within(f64::INFINITY, &mut links);
        }
        ov.nodes.push(Node { floor: fi, p });
        let speed = self.config.speed_m_s;
        for (k, d) in links {
            let e = |to| Edge {
                to,
                length_m: d,
                time_s: d / speed,
                ride: None,
            };
            ov.adj.entry(id).or_default().push(e(k));
            ov.adj.entry(k).or_default().push(e(id));
        }
        id
    }
}
