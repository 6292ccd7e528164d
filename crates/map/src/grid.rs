//! The free-space grid of one floor: square cells (0.1 m by default) holding the exact
//! distance from the cell's centre to the nearest obstacle (walls, furniture reaching into the
//! robot's height, elevator shafts), capped at a few tens of centimetres beyond what the
//! planner needs. A cell is *traversable* when that distance is at least the required
//! clearance (robot radius + margin).
//!
//! Guarantee for segments checked by [`FloorGrid::segment_free`]: samples are taken every half
//! cell and each must fall in a traversable cell. The distance to obstacles is 1-Lipschitz, a
//! sample is at most `cell·√2/2` from its cell's centre and any point of the segment at most
//! `cell/4` from a sample, so every point of an accepted segment keeps at least
//! `required − cell·(√2/2 + 1/4)` from every obstacle (0.35 − 0.096 = 0.254 m with the
//! defaults: more than the robot's 0.25 m radius). [`FloorGrid::guaranteed_clearance_m`]
//! returns that figure.

use std::collections::VecDeque;

use crate::geometry::{Point, Rect, Shape};

/// Label of cells that are not traversable.
pub const NO_COMPONENT: u32 = u32::MAX;

/// One floor's clearance grid.
#[derive(Debug, Clone)]
pub struct FloorGrid {
    /// Centre of cell (0, 0) minus half a cell: the grid's south-west corner.
    pub origin: Point,
    pub cell_m: f64,
    pub nx: usize,
    pub ny: usize,
    /// Distance from each cell's centre to the nearest obstacle, metres, capped at `cap_m`.
    dist: Vec<f32>,
    cap_m: f64,
    required_m: f64,
    /// Connected component (4-neighbour) of each traversable cell, or [`NO_COMPONENT`].
    component: Vec<u32>,
}

impl FloorGrid {
    /// Rasterises `obstacles` over `bounds` (grown by a metre) with cells of `cell_m`.
    pub fn build(obstacles: &[Shape], bounds: Rect, cell_m: f64, required_m: f64) -> Self {
        let b = bounds.inflate(1.0);
        let nx = ((b.width() / cell_m).ceil() as usize).max(1);
        let ny = ((b.height() / cell_m).ceil() as usize).max(1);
        let cap_m = required_m + 0.6;
        let mut g = FloorGrid {
            origin: b.min,
            cell_m,
            nx,
            ny,
            dist: vec![cap_m as f32; nx * ny],
            cap_m,
            required_m,
            component: Vec::new(),
        };
        for s in obstacles {
            g.stamp(s);
        }
        g.label_components();
        g
    }

    /// Lowers every cell's distance to `s`'s exact distance where that is smaller.
    fn stamp(&mut self, s: &Shape) {
        let r = s.bounds().inflate(self.cap_m);
        let (i0, j0) = self.cell_clamped(r.min);
        let (i1, j1) = self.cell_clamped(r.max);
        for j in j0..=j1 {
            for i in i0..=i1 {
                let c = self.center(i, j);
                let d = s.distance(c) as f32;
                let k = j * self.nx + i;
                if d < self.dist[k] {
                    self.dist[k] = d;
                }
            }
        }
    }

    fn label_components(&mut self) {
        let n = self.nx * self.ny;
        self.component = vec![NO_COMPONENT; n];
        let mut next = 0u32;
        let mut queue = VecDeque::new();
        for start in 0..n {
            if self.component[start] != NO_COMPONENT || !self.traversable_index(start) {
                continue;
            }
            self.component[start] = next;
            queue.push_back(start);
            while let Some(k) = queue.pop_front() {
                let (i, j) = (k % self.nx, k / self.nx);
                let mut visit = |k2: usize| {
                    if self.component[k2] == NO_COMPONENT && self.dist[k2] as f64 >= self.required_m
                    {
                        self.component[k2] = next;
                        queue.push_back(k2);
                    }
                };
                if i > 0 {
                    visit(k - 1);
                }
                if i + 1 < self.nx {
                    visit(k + 1);
                }
                if j > 0 {
                    visit(k - self.nx);
                }
                if j + 1 < self.ny {
                    visit(k + self.nx);
                }
            }
            next += 1;
        }
    }

    /// The centre of cell (i, j).
    pub fn center(&self, i: usize, j: usize) -> Point {
        Point::new(
            self.origin.x + (i as f64 + 0.5) * self.cell_m,
            self.origin.y + (j as f64 + 0.5) * self.cell_m,
        )
    }

    /// The cell holding `p`, if it is on the grid.
    pub fn cell(&self, p: Point) -> Option<(usize, usize)> {
        let fx = (p.x - self.origin.x) / self.cell_m;
        let fy = (p.y - self.origin.y) / self.cell_m;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (i, j) = (fx as usize, fy as usize);
        (i < self.nx && j < self.ny).then_some((i, j))
    }

    fn cell_clamped(&self, p: Point) -> (usize, usize) {
        let fx = ((p.x - self.origin.x) / self.cell_m).floor();
        let fy = ((p.y - self.origin.y) / self.cell_m).floor();
        (
            (fx.max(0.0) as usize).min(self.nx - 1),
            (fy.max(0.0) as usize).min(self.ny - 1),
        )
    }

    /// Index of cell (i, j) in row-major order.
    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }

    /// Clearance (capped) at the centre of the cell holding `p`; 0 off the grid.
    pub fn clearance_m(&self, p: Point) -> f64 {
        self.cell(p)
            .map(|(i, j)| self.dist[self.index(i, j)] as f64)
            .unwrap_or(0.0)
    }

    /// The cap on stored distances: clearances at or above it read as the cap.
    pub fn cap_m(&self) -> f64 {
        self.cap_m
    }

    /// The clearance every accepted segment keeps at least (see the module docs).
    pub fn guaranteed_clearance_m(&self) -> f64 {
        self.required_m - self.cell_m * (std::f64::consts::FRAC_1_SQRT_2 + 0.25)
    }

    pub fn traversable_index(&self, k: usize) -> bool {
        self.dist[k] as f64 >= self.required_m
    }

    /// Whether the cell holding `p` is traversable (on the grid and clear enough).
    pub fn traversable(&self, p: Point) -> bool {
        self.cell(p)
            .is_some_and(|(i, j)| self.traversable_index(self.index(i, j)))
    }

    /// The component label of the cell holding `p` ([`NO_COMPONENT`] when not traversable).
    pub fn component(&self, p: Point) -> u32 {
        self.cell(p)
            .map(|(i, j)| self.component[self.index(i, j)])
            .unwrap_or(NO_COMPONENT)
    }

    pub fn component_index(&self, k: usize) -> u32 {
        self.component[k]
    }

    /// Whether a robot can drive straight from `a` to `b` keeping the required clearance
    /// (sampled every half cell; see the module docs for the guarantee).
    pub fn segment_free(&self, a: Point, b: Point) -> bool {
        let len = a.dist(b);
        let step = self.cell_m * 0.5;
        let n = (len / step).ceil() as usize;
        for s in 0..=n {
            let t = if n == 0 { 0.0 } else { s as f64 / n as f64 };
            if !self.traversable(a.lerp(b, t)) {
                return false;
            }
        }
        true
    }

    /// The traversable cell centre nearest to `p` within `radius_m`, if any (ties: first found).
    pub fn nearest_traversable(&self, p: Point, radius_m: f64) -> Option<Point> {
        let r = Rect {
            min: Point::new(p.x - radius_m, p.y - radius_m),
            max: Point::new(p.x + radius_m, p.y + radius_m),
        };
        let (i0, j0) = self.cell_clamped(r.min);
        let (i1, j1) = self.cell_clamped(r.max);
        let mut best: Option<(f64, Point)> = None;
        for j in j0..=j1 {
            for i in i0..=i1 {
                if !self.traversable_index(self.index(i, j)) {
                    continue;
                }
                let c = self.center(i, j);
                let d = c.dist(p);
                if d <= radius_m && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, c));
                }
            }
        }
        best.map(|(_, c)| c)
    }

    /// Cells on a convex corner of the non-traversable region, seen from free space: the cell
    /// is traversable, a diagonal neighbour is not, and the two cells between them are. The
    /// shortest paths bend only around such corners, so these are the roadmap's nodes.
    pub fn corner_cells(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for j in 1..self.ny.saturating_sub(1) {
            for i in 1..self.nx.saturating_sub(1) {
                if !self.traversable_index(self.index(i, j)) {
                    continue;
                }
                let t = |di: isize, dj: isize| {
                    let ii = (i as isize + di) as usize;
                    let jj = (j as isize + dj) as usize;
                    self.traversable_index(self.index(ii, jj))
                };
                let corner = [(-1, -1), (-1, 1), (1, -1), (1, 1)]
                    .iter()
                    .any(|&(di, dj)| !t(di, dj) && t(di, 0) && t(0, dj));
                if corner {
                    out.push((i, j));
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_room() -> FloorGrid {
        let w = |a: (f64, f64), b: (f64, f64)| Shape::Segment {
            a: Point::new(a.0, a.1),
            b: Point::new(b.0, b.1),
        };
        let walls = vec![
            w((0.0, 0.0), (10.0, 0.0)),
            w((10.0, 0.0), (10.0, 10.0)),
            w((10.0, 10.0), (0.0, 10.0)),
            w((0.0, 10.0), (0.0, 0.0)),
        ];
        let bounds = Rect::from_corners(Point::new(0.0, 0.0), Point::new(10.0, 10.0));
        FloorGrid::build(&walls, bounds, 0.1, 0.35)
    }

    #[test]
    fn distances_are_exact_at_cell_centres() {
        let g = square_room();
        let p = Point::new(0.25, 5.05);
        let (i, j) = g.cell(p).unwrap();
        let c = g.center(i, j);
        assert!(
            (g.clearance_m(p) - c.x).abs() < 1e-5,
            "{} vs {}",
            g.clearance_m(p),
            c.x
        );
        assert!(!g.traversable(Point::new(0.2, 5.0)));
        assert!(g.traversable(Point::new(5.0, 5.0)));
    }

    #[test]
    fn inside_and_outside_are_different_components() {
        let g = square_room();
        let inside = g.component(Point::new(5.0, 5.0));
        let outside = g.component(Point::new(-0.6, -0.6));
        assert_ne!(inside, NO_COMPONENT);
        assert_ne!(outside, NO_COMPONENT);
        assert_ne!(inside, outside);
        assert_eq!(inside, g.component(Point::new(9.5, 9.5)));
    }

    #[test]
    fn segments_keep_clearance() {
        let g = square_room();
        assert!(g.segment_free(Point::new(1.0, 1.0), Point::new(9.0, 9.0)));
        assert!(!g.segment_free(Point::new(1.0, 1.0), Point::new(9.0, 10.5)));
        assert!(g.guaranteed_clearance_m() > 0.25);
    }
}
