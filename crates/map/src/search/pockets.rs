//! Pockets: dead-end rooms found from the grid itself, two floods from either side of each
//! door with the door line closed (see [`super`]); their nesting, and which pocket holds a
//! point.

use std::collections::VecDeque;

use crate::geometry::Point;
use crate::grid::FloorGrid;
use crate::model::Door;

/// Pocket id meaning "in no pocket".
pub(crate) const NO_POCKET: u32 = u32::MAX;

/// A dead-end region of one floor: the traversable cells behind one door.
#[derive(Debug, Clone)]
pub(crate) struct Pocket {
    /// Index into `NavMap::floors`.
    pub(crate) floor: usize,
    /// Bounding box of the cells, inclusive: (i0, j0, i1, j1).
    bbox: (usize, usize, usize, usize),
    /// Sorted cell indices.
    cells: Vec<u32>,
    /// The smallest pocket holding this one, or [`NO_POCKET`].
    pub(crate) parent: u32,
}

impl Pocket {
    fn contains_cell(&self, i: usize, j: usize, k: u32) -> bool {
        let (i0, j0, i1, j1) = self.bbox;
        i >= i0 && i <= i1 && j >= j0 && j <= j1 && self.cells.binary_search(&k).is_ok()
    }
}

/// Finds the pockets of one floor (see the module docs). `keep_open` are points that must
/// never be in a pocket (elevator lobbies: paths between floors pass them). Pockets are
/// returned smallest first, without parents.
pub(crate) fn find_pockets(
    grid: &FloorGrid,
    floor: usize,
    doors: &[Door],
    keep_open: &[Point],
) -> Vec<Pocket> {
    let n = grid.nx * grid.ny;
    let mut marks = Marks {
        mark: vec![0u8; n],
        touched: Vec::new(),
    };
    // Interleaved floods stop when the smaller side is done: the whole floor bounds the work.
    let cap = (0..n).filter(|&k| grid.traversable_index(k)).count();
    let mut out: Vec<Pocket> = Vec::new();
    for d in doors {
        let Some((sa, sb)) = door_seeds(grid, d) else {
            continue;
        };
        marks.close_door_line(grid, d);
        if marks.mark[sa] == 0 && marks.mark[sb] == 0 {
            let flood = Flood {
                grid,
                floor,
                keep_open,
                cap,
            };
            if let Some(pocket) = flood.run(&mut marks, sa, sb) {
                if !out.iter().any(|q| q.cells == pocket.cells) {
                    out.push(pocket);
                }
            }
        }
        marks.clear();
    }
    out.sort_by_key(|p| p.cells.len());
    out
}

/// The two cells just beside door `d`'s middle, one on either side, when both are free and
/// in one piece of free space (else the door cannot seal anything).
fn door_seeds(grid: &FloorGrid, d: &Door) -> Option<(usize, usize)> {
    let len = d.width_m();
    if len < 1e-9 {
        return None;
    }
    let c = d.center();
    let nrm = Point::new(-(d.b.y - d.a.y) / len, (d.b.x - d.a.x) / len);
    let seed = |sign: f64| {
        [0.6, 0.45, 0.8, 1.0].iter().find_map(|s| {
            let p = Point::new(c.x + nrm.x * s * sign, c.y + nrm.y * s * sign);
            grid.traversable(p)
                .then(|| grid.cell(p).map(|(i, j)| grid.index(i, j)))
                .flatten()
        })
    };
    let (sa, sb) = (seed(1.0)?, seed(-1.0)?);
    (grid.component_index(sa) == grid.component_index(sb)).then_some((sa, sb))
}

/// Per cell: 0 unseen, 1 side A, 2 side B, 3 the door line; and which cells to reset.
struct Marks {
    mark: Vec<u8>,
    touched: Vec<usize>,
}

impl Marks {
    fn set(&mut self, k: usize, m: u8) {
        self.mark[k] = m;
        self.touched.push(k);
    }

    fn clear(&mut self) {
        let mark = &mut self.mark;
        self.touched.drain(..).for_each(|k| mark[k] = 0);
    }

    /// Closes the door line (a 4-connected flood cannot cross a line sampled finer than a
    /// cell), a little beyond the jambs.
    fn close_door_line(&mut self, grid: &FloorGrid, d: &Door) {
        let len = d.width_m();
        let steps = ((len + 0.4) / (grid.cell_m * 0.25)).ceil() as usize;
        let (ux, uy) = ((d.b.x - d.a.x) / len, (d.b.y - d.a.y) / len);
        for s in 0..=steps {
            let t = -0.2 + (len + 0.4) * s as f64 / steps as f64;
            if let Some((i, j)) = grid.cell(Point::new(d.a.x + ux * t, d.a.y + uy * t)) {
                let k = grid.index(i, j);
                if self.mark[k] == 0 {
                    self.set(k, 3);
                }
            }
        }
    }
}

/// The two floods from either side of one closed door.
struct Flood<'a> {
    grid: &'a FloorGrid,
    floor: usize,
    keep_open: &'a [Point],
    /// Cells both floods may visit together before giving up.
    cap: usize,
}

impl Flood<'_> {
    /// Floods both sides in turn; the side that runs out first is sealed by the door (the
    /// floods never met) and is the pocket. If it must stay open (a lobby), the other side
    /// may still be. None if the floods meet or no side is a pocket.
    fn run(&self, marks: &mut Marks, sa: usize, sb: usize) -> Option<Pocket> {
        let mut queues = [VecDeque::from([sa]), VecDeque::from([sb])];
        let mut sides: [Vec<usize>; 2] = [vec![sa], vec![sb]];
        marks.set(sa, 1);
        marks.set(sb, 2);
        let mut sealed: Vec<usize> = Vec::new();
        while sealed.len() < 2 {
            for side in 0..2 {
                if sealed.contains(&side) {
                    continue;
                }
                let Some(k) = queues[side].pop_front() else {
                    sealed.push(side);
                    let pocket = pocket_of(self.grid, self.floor, &sides[side]);
                    if holds_any(self.grid, &pocket, self.keep_open) {
                        continue;
                    }
                    return Some(pocket);
                };
                for k2 in neighbours4(self.grid, k) {
                    match marks.mark[k2] {
                        0 if self.grid.traversable_index(k2) => {
                            marks.set(k2, side as u8 + 1);
                            queues[side].push_back(k2);
                            sides[side].push(k2);
                        }
                        // The floods met: the door does not seal either side.
                        m if m == 2 - side as u8 => return None,
                        _ => {}
                    }
                }
                if sides[0].len() + sides[1].len() > self.cap {
                    return None;
                }
            }
        }
        None
    }
}

/// The 4-connected neighbours of cell k on the grid.
fn neighbours4(grid: &FloorGrid, k: usize) -> impl Iterator<Item = usize> {
    let (i, j) = (k % grid.nx, k / grid.nx);
    let mut next = [usize::MAX; 4];
    if i > 0 {
        next[0] = k - 1;
    }
    if i + 1 < grid.nx {
        next[1] = k + 1;
    }
    if j > 0 {
        next[2] = k - grid.nx;
    }
    if j + 1 < grid.ny {
        next[3] = k + grid.nx;
    }
    next.into_iter().filter(|&k2| k2 != usize::MAX)
}

/// The pocket made of `cells` (indices on `grid`).
fn pocket_of(grid: &FloorGrid, floor: usize, cells: &[usize]) -> Pocket {
    let mut sorted: Vec<u32> = cells.iter().map(|&k| k as u32).collect();
    sorted.sort_unstable();
    let (mut i0, mut j0, mut i1, mut j1) = (usize::MAX, usize::MAX, 0, 0);
    for &k in &sorted {
        let (i, j) = (k as usize % grid.nx, k as usize / grid.nx);
        (i0, j0, i1, j1) = (i0.min(i), j0.min(j), i1.max(i), j1.max(j));
    }
    Pocket {
        floor,
        bbox: (i0, j0, i1, j1),
        cells: sorted,
        parent: NO_POCKET,
    }
}

fn holds_any(grid: &FloorGrid, pocket: &Pocket, points: &[Point]) -> bool {
    points.iter().any(|p| {
        grid.cell(*p)
            .is_some_and(|(i, j)| pocket.contains_cell(i, j, grid.index(i, j) as u32))
    })
}

/// Fills in every pocket's parent (the smallest other pocket holding its cells); `pockets`
/// are all floors' pockets, each floor's smallest first.
pub(crate) fn link_parents(pockets: &mut [Pocket], grids: &[&FloorGrid]) {
    for a in 0..pockets.len() {
        let k = pockets[a].cells[0];
        let g = grids[pockets[a].floor];
        let (i, j) = (k as usize % g.nx, k as usize / g.nx);
        let parent = (0..pockets.len())
            .filter(|&b| {
                b != a
                    && pockets[b].floor == pockets[a].floor
                    && pockets[b].cells.len() > pockets[a].cells.len()
                    && pockets[b].contains_cell(i, j, k)
            })
            .min_by_key(|&b| pockets[b].cells.len());
        pockets[a].parent = parent.map_or(NO_POCKET, |b| b as u32);
    }
}

/// The innermost pocket of floor `floor` holding `p`, or [`NO_POCKET`].
pub(crate) fn pocket_at(pockets: &[Pocket], grid: &FloorGrid, floor: usize, p: Point) -> u32 {
    let Some((i, j)) = grid.cell(p) else {
        return NO_POCKET;
    };
    let k = grid.index(i, j) as u32;
    // Smallest first within a floor, so the first hit is the innermost.
    pockets
        .iter()
        .enumerate()
        .filter(|(_, q)| q.floor == floor)
        .find(|(_, q)| q.contains_cell(i, j, k))
        .map_or(NO_POCKET, |(id, _)| id as u32)
}
