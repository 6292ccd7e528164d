//! The free-space grid of one floor: square cells (0.1 m by default) holding the exact
//! distance from the cell's centre to the nearest obstacle (walls, furniture reaching into the
//! robot's height, elevator shafts), capped at a few tens of centimetres beyond what the
//! planner needs. A cell is *traversable* when that distance is at least the required
//! clearance (robot radius + margin).
//!
//! Guarantee for segments checked by [`FloorGrid::segment_free`]: it walks every cell the
//! segment crosses; in each, the stored distance minus the farthest the segment comes from
//! that cell's centre is a lower bound of the clearance of every point of the segment in the
//! cell (the distance to obstacles is 1-Lipschitz), and it must be at least
//! `required − cell·√2/2`: 0.35 − 0.071 = 0.279 m with the defaults, more than the robot's
//! 0.25 m radius. [`FloorGrid::guaranteed_clearance_m`] returns that figure. (Nodes need the
//! full `required` at their cell centre; the slack on segments lets a path graze a corner
//! along its tangent instead of swinging wide of it.)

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
        self.required_m - self.cell_m * std::f64::consts::FRAC_1_SQRT_2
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

    /// Whether a robot can drive straight from `a` to `b` keeping the required clearance up
    /// to the grid's resolution (see the module docs for the guarantee).
    pub fn segment_free(&self, a: Point, b: Point) -> bool {
        let floor = self.required_m - self.cell_m * std::f64::consts::FRAC_1_SQRT_2;
        // Walk the cells the segment crosses (Amanatides–Woo). In each, the stored distance
        // minus the farthest the segment gets from the cell's centre bounds the clearance of
        // every point of the segment inside the cell from below (1-Lipschitz).
        let fx = (a.x - self.origin.x) / self.cell_m;
        let fy = (a.y - self.origin.y) / self.cell_m;
        let gx = (b.x - self.origin.x) / self.cell_m;
        let gy = (b.y - self.origin.y) / self.cell_m;
        if !self.holds_cell_point(fx, fy) || !self.holds_cell_point(gx, gy) {
            return false;
        }
        let (dx, dy) = (gx - fx, gy - fy);
        let (mut i, mut j) = (fx as i64, fy as i64);
        let (ei, ej) = (gx as i64, gy as i64);
        let (step_i, t_delta_x, mut t_max_x) = axis_walk(fx, dx, i);
        let (step_j, t_delta_y, mut t_max_y) = axis_walk(fy, dy, j);
        let mut t_in = 0.0f64;
        // In cell units: the cell centre is (i + 0.5, j + 0.5).
        let far_from_centre = |i: i64, j: i64, t0: f64, t1: f64| {
            let (cx, cy) = (i as f64 + 0.5, j as f64 + 0.5);
            let (ax, ay) = (fx + dx * t0 - cx, fy + dy * t0 - cy);
            let (bx, by) = (fx + dx * t1 - cx, fy + dy * t1 - cy);
            (ax * ax + ay * ay).max(bx * bx + by * by).sqrt() * self.cell_m
        };
        // A point of the cell is at most half its diagonal (0.707 cells) from the centre: a
        // cell this clear passes whatever part of it the segment crosses.
        let surely_clear = (floor + 0.75 * self.cell_m) as f32;
        // At most one step per cell boundary crossed, plus slack for rounding.
        let max_steps = (ei - i).unsigned_abs() + (ej - j).unsigned_abs() + 2;
        for _ in 0..=max_steps {
            let t_out = t_max_x.min(t_max_y).min(1.0);
            if i < 0 || j < 0 || i >= self.nx as i64 || j >= self.ny as i64 {
                return false;
            }
            let k = self.index(i as usize, j as usize);
            if self.dist[k] < surely_clear
                && (self.dist[k] as f64) - far_from_centre(i, j, t_in, t_out) < floor
            {
                return false;
            }
            if t_out >= 1.0 || (i == ei && j == ej) {
                return true;
            }
            t_in = t_out;
            if t_max_x < t_max_y {
                i += step_i;
                t_max_x += t_delta_x;
            } else {
                j += step_j;
                t_max_y += t_delta_y;
            }
        }
        true
    }

    /// Whether a point in cell units (finite) lies on the grid.
    fn holds_cell_point(&self, x: f64, y: f64) -> bool {
        x.is_finite()
            && y.is_finite()
            && x >= 0.0
            && y >= 0.0
            && x < self.nx as f64
            && y < self.ny as f64
    }

    /// One cell per connected piece of free space in each `block_m` square block: the most
    /// open cell of the piece. These keep every corridor and open area connected in the
    /// roadmap (a corridor crossing a block always gets a node on its centre line, even when
    /// the block's centre is in a wall).
    pub fn block_cells(&self, block_m: f64) -> Vec<(usize, usize)> {
        let b = ((block_m / self.cell_m).round() as usize).max(1);
        let mut label = vec![u32::MAX; b * b];
        let mut out = Vec::new();
        let mut stack = Vec::new();
        for bj in (0..self.ny).step_by(b) {
            for bi in (0..self.nx).step_by(b) {
                let (w, h) = (b.min(self.nx - bi), b.min(self.ny - bj));
                label.iter_mut().for_each(|l| *l = u32::MAX);
                let mut next = 0u32;
                for lj in 0..h {
                    for li in 0..w {
                        let k = self.index(bi + li, bj + lj);
                        if label[lj * b + li] != u32::MAX || !self.traversable_index(k) {
                            continue;
                        }
                        let mut best = (self.dist[k], bi + li, bj + lj);
                        label[lj * b + li] = next;
                        stack.push((li, lj));
                        while let Some((ci, cj)) = stack.pop() {
                            let kk = self.index(bi + ci, bj + cj);
                            if self.dist[kk] > best.0 {
                                best = (self.dist[kk], bi + ci, bj + cj);
                            }
                            let mut visit = |ni: usize, nj: usize| {
                                if label[nj * b + ni] == u32::MAX
                                    && self.traversable_index(self.index(bi + ni, bj + nj))
                                {
                                    label[nj * b + ni] = next;
                                    stack.push((ni, nj));
                                }
                            };
                            if ci > 0 {
                                visit(ci - 1, cj);
                            }
                            if ci + 1 < w {
                                visit(ci + 1, cj);
                            }
                            if cj > 0 {
                                visit(ci, cj - 1);
                            }
                            if cj + 1 < h {
                                visit(ci, cj + 1);
                            }
                        }
                        out.push((best.1, best.2));
                        next += 1;
                    }
                }
            }
        }
        out
    }

    /// Cells on a convex corner of the non-traversable region, seen from free space: the cell
    /// is traversable, a diagonal neighbour is not, and the two cells between them are. The
    /// shortest paths bend only around such corners, so these are the roadmap's nodes. Each
    /// comes with a mask of its blocked diagonals (bit k for [`DIAGONALS`]`[k]`).
    pub fn corner_cells(&self) -> Vec<(usize, usize, u8)> {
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
                let mut mask = 0u8;
                for (k, &(di, dj)) in DIAGONALS.iter().enumerate() {
                    if !t(di, dj) && t(di, 0) && t(0, dj) {
                        mask |= 1 << k;
                    }
                }
                if mask != 0 {
                    out.push((i, j, mask));
                }
            }
        }
        out
    }
}

/// The four diagonal directions, in the order of [`FloorGrid::corner_cells`]'s mask bits.
pub const DIAGONALS: [(isize, isize); 4] = [(-1, -1), (-1, 1), (1, -1), (1, 1)];

/// Whether a straight line through a corner cell with blocked-diagonal `mask`, in direction
/// `(ex, ey)`, can be part of a taut path bending there: it must not point straight away from
/// every blocked corner (then the line, extended back, runs into the obstacle, so a shortest
/// path would not bend at this cell). Non-corner cells (`mask` 0) accept every direction.
pub fn tangent_at_corner(mask: u8, ex: f64, ey: f64) -> bool {
    if mask == 0 {
        return true;
    }
    DIAGONALS.iter().enumerate().any(|(k, &(dx, dy))| {
        let away = ex * (dx as f64) < 0.0 && ey * (dy as f64) < 0.0;
        mask & (1 << k) != 0 && !away
    })
}

/// Amanatides–Woo's set-up on one axis for a walk from `f` by `d` (cell units) that starts in
/// cell `i`: the step, the walk's t per cell, and its t at the first cell boundary.
fn axis_walk(f: f64, d: f64, i: i64) -> (i64, f64, f64) {
    let step = if d > 0.0 { 1 } else { -1 };
    let t_delta = if d != 0.0 {
        (1.0 / d).abs()
    } else {
        f64::INFINITY
    };
    let t_max = if d > 0.0 {
        ((i + 1) as f64 - f) / d
    } else if d < 0.0 {
        (i as f64 - f) / d
    } else {
        f64::INFINITY
    };
    (step, t_delta, t_max)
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
