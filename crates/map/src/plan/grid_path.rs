//! Paths on the grid itself (when the roadmap misses a narrow gap, and as a reference), and
//! the smoothing every path gets: line-of-sight shortcuts and bends pulled taut.

use std::collections::BinaryHeap;

use super::navmap::NavMap;
use super::overlay::Overlay;
use super::path::Place;
use crate::geometry::Point;
use crate::graph::QueueItem;
use crate::grid::FloorGrid;

impl NavMap {
    /// The shortest path on the grid itself (8 neighbours, no corner cutting), smoothed like
    /// every path: a slower reference for the roadmap's answers (same floor only).
    pub fn plan_on_grid(&self, from: Place, to: Place) -> Option<Vec<Point>> {
        if from.floor != to.floor {
            return None;
        }
        let fi = self.floor_index(from.floor)?;
        let ov = Overlay::empty(self.nodes.len() as u32);
        let pts = self.grid_astar(fi, from.at, to.at, &ov)?;
        Some(self.smooth(fi, &pts, &ov))
    }

    /// A* on the grid itself (8 neighbours, no corner cutting), for when the roadmap fails.
    pub(super) fn grid_astar(
        &self,
        fi: usize,
        a: Point,
        b: Point,
        ov: &Overlay,
    ) -> Option<Vec<Point>> {
        let grid = &self.floors[fi].grid;
        let (si, sj) = grid.cell(a)?;
        let (gi, gj) = grid.cell(b)?;
        let nx = grid.nx;
        let sk = grid.index(si, sj);
        let gk = grid.index(gi, gj);
        let cell_ok = |k: usize| {
            grid.traversable_index(k) && {
                let c = grid.center(k % nx, k / nx);
                self.point_ok(fi, c, ov)
            }
        };
        let goal_c = grid.center(gi, gj);
        let h = |k: usize| grid.center(k % nx, k / nx).dist(goal_c);
        let n = nx * grid.ny;
        let mut best = vec![f64::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut heap = BinaryHeap::new();
        best[sk] = 0.0;
        heap.push(QueueItem {
            f: h(sk),
            g: 0.0,
            node: sk as u32,
        });
        while let Some(QueueItem { g, node, .. }) = heap.pop() {
            let k = node as usize;
            if g > best[k] {
                continue;
            }
            if k == gk {
                return Some(cell_path(grid, &prev, sk, gk, a, b));
            }
            for (k2, step) in grid_steps(grid, k, &cell_ok) {
                let ng = g + step;
                if ng < best[k2] {
                    best[k2] = ng;
                    prev[k2] = k;
                    heap.push(QueueItem {
                        f: ng + h(k2),
                        g: ng,
                        node: k2 as u32,
                    });
                }
            }
        }
        None
    }

    /// Shortens a path: line-of-sight shortcuts, then each bend is pulled towards the straight
    /// line joining its neighbours as far as the clearance allows (a taut string), then
    /// shortcuts again.
    pub(super) fn smooth(&self, fi: usize, pts: &[Point], ov: &Overlay) -> Vec<Point> {
        let mut pts = self.shortcut(fi, pts, ov);
        for _ in 0..3 {
            for i in 1..pts.len().saturating_sub(1) {
                let (p, w, q) = (pts[i - 1], pts[i], pts[i + 1]);
                let target = closest_on_segment(w, p, q);
                let ok = |c: Point| self.segment_ok(fi, p, c, ov) && self.segment_ok(fi, c, q, ov);
                if ok(target) {
                    pts[i] = target;
                    continue;
                }
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..8 {
                    let mid = 0.5 * (lo + hi);
                    if ok(w.lerp(target, mid)) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                pts[i] = w.lerp(target, lo);
            }
        }
        self.shortcut(fi, &pts, ov)
    }

    /// Greedy line-of-sight shortcutting: from each kept waypoint jump to the farthest later
    /// one in sight.
    pub(super) fn shortcut(&self, fi: usize, pts: &[Point], ov: &Overlay) -> Vec<Point> {
        if pts.len() <= 2 {
            return pts.to_vec();
        }
        let mut out = vec![pts[0]];
        let mut i = 0;
        while i < pts.len() - 1 {
            let mut j = pts.len() - 1;
            while j > i + 1 && !self.segment_ok(fi, pts[i], pts[j], ov) {
                j -= 1;
            }
            out.push(pts[j]);
            i = j;
        }
        out
    }
}

fn closest_on_segment(w: Point, p: Point, q: Point) -> Point {
    let (dx, dy) = (q.x - p.x, q.y - p.y);
    let len2 = dx * dx + dy * dy;
    if len2 == 0.0 {
        return p;
    }
    let t = (((w.x - p.x) * dx + (w.y - p.y) * dy) / len2).clamp(0.0, 1.0);
    p.lerp(q, t)
}

/// From `a` through the centres of the cells the search passed (following `prev` back from
/// the goal cell `gk` to the start cell `sk`) to `b`.
fn cell_path(
    grid: &FloorGrid,
    prev: &[usize],
    sk: usize,
    gk: usize,
    a: Point,
    b: Point,
) -> Vec<Point> {
    let nx = grid.nx;
    let mut out = vec![b];
    let mut m = prev[gk];
    while m != usize::MAX && m != sk {
        out.push(grid.center(m % nx, m / nx));
        m = prev[m];
    }
    out.push(a);
    out.reverse();
    out
}

/// The cells one step from cell k that `cell_ok` allows, with the step's length: the four
/// sides, and the diagonals whose two side cells are allowed too (no corner cutting).
fn grid_steps(
    grid: &FloorGrid,
    k: usize,
    cell_ok: &impl Fn(usize) -> bool,
) -> impl Iterator<Item = (usize, f64)> {
    let nx = grid.nx;
    let c = grid.cell_m;
    let diag = c * std::f64::consts::SQRT_2;
    let (i, j) = ((k % nx) as i64, (k / nx) as i64);
    // A fixed array: this runs for every cell the search pops, so it does not allocate.
    let mut out = [None; 8];
    for (slot, (di, dj)) in [
        (1, 0),
        (-1, 0),
        (0, 1),
        (0, -1),
        (1, 1),
        (1, -1),
        (-1, 1),
        (-1, -1),
    ]
    .into_iter()
    .enumerate()
    {
        let (ii, jj) = (i + di, j + dj);
        if ii < 0 || jj < 0 || ii >= nx as i64 || jj >= grid.ny as i64 {
            continue;
        }
        let k2 = jj as usize * nx + ii as usize;
        if !cell_ok(k2) {
            continue;
        }
        let step = if di != 0 && dj != 0 {
            let side1 = j as usize * nx + ii as usize;
            let side2 = jj as usize * nx + i as usize;
            if !cell_ok(side1) || !cell_ok(side2) {
                continue;
            }
            diag
        } else {
            c
        };
        out[slot] = Some((k2, step));
    }
    out.into_iter().flatten()
}
