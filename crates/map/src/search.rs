//! The single-pair search on the roadmap, made fast without changing its answers much.
//!
//! Three things keep a query small on a large building:
//!
//! - **A lower bound across floors.** On the goal's floor the heuristic is the straight-line
//!   time to the goal; on any other floor it is the least, over that floor's elevator lobbies,
//!   of the straight-line time to the lobby plus a lower bound of the lobby's time to the goal
//!   (straight lines between lobbies of a floor, the elevators' ride times, straight line to
//!   the goal). It is consistent (a minimum of consistent functions, equal to that bound at
//!   the lobbies), so A* stays exact; floors that lead nowhere near the goal get an infinite
//!   bound and are never searched.
//! - **Pockets.** A room whose only way out is one door (an office) is a dead end: a quickest
//!   path from outside to outside never goes in. [`find_pockets`] finds these from the grid
//!   itself (two floods from either side of each door, with the door line closed: the side
//!   whose flood stops without meeting the other is a pocket), so a hand-made map needs no
//!   annotations. A query skips the roadmap nodes of every pocket that does not hold its
//!   start or goal (or a room around them). A path that dips into a room and out through the
//!   same door can be a little shorter on the roadmap than the best one outside it; the tests
//!   compare against the full search and the tolerance is in docs/map.md.
//! - **Reused buffers.** The per-node costs live in a per-thread scratch space with a
//!   generation stamp, so a query does not allocate and clear arrays the size of the building.
//!
//! [`Search::Reference`] is the previous whole-building search (heuristic 0 off the goal's
//! floor, no pockets): the tests and `umr map bench` compare the fast search with it.

use std::cell::RefCell;
use std::collections::{BinaryHeap, VecDeque};

use crate::geometry::Point;
use crate::grid::FloorGrid;
use crate::model::Door;

/// Which search [`crate::NavMap::plan_with`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Search {
    /// Lower bounds through elevator lobbies, dead-end rooms skipped (the default).
    #[default]
    Fast,
    /// The whole building's roadmap, straight-line heuristic on the goal's floor only: the
    /// slow reference the fast search is measured against.
    Reference,
}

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
    // 0 unseen, 1 side A, 2 side B, 3 the door line.
    let mut mark = vec![0u8; n];
    let mut touched: Vec<usize> = Vec::new();
    let traversable_cells = (0..n).filter(|&k| grid.traversable_index(k)).count();
    // Interleaved floods stop when the smaller side is done: the whole floor bounds the work.
    let cap = traversable_cells;
    let mut out: Vec<Pocket> = Vec::new();
    for d in doors {
        let len = d.width_m();
        if len < 1e-9 {
            continue;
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
        let (Some(sa), Some(sb)) = (seed(1.0), seed(-1.0)) else {
            continue;
        };
        if grid.component_index(sa) != grid.component_index(sb) {
            continue;
        }
        // Close the door line (a 4-connected flood cannot cross a line sampled finer than a
        // cell), a little beyond the jambs.
        let steps = ((len + 0.4) / (grid.cell_m * 0.25)).ceil() as usize;
        let (ux, uy) = ((d.b.x - d.a.x) / len, (d.b.y - d.a.y) / len);
        for s in 0..=steps {
            let t = -0.2 + (len + 0.4) * s as f64 / steps as f64;
            if let Some((i, j)) = grid.cell(Point::new(d.a.x + ux * t, d.a.y + uy * t)) {
                let k = grid.index(i, j);
                if mark[k] == 0 {
                    mark[k] = 3;
                    touched.push(k);
                }
            }
        }
        if mark[sa] != 0 || mark[sb] != 0 {
            touched.drain(..).for_each(|k| mark[k] = 0);
            continue;
        }
        let mut queues = [VecDeque::from([sa]), VecDeque::from([sb])];
        let mut sides: [Vec<usize>; 2] = [vec![sa], vec![sb]];
        mark[sa] = 1;
        mark[sb] = 2;
        touched.extend([sa, sb]);
        // Flood both sides in turn; the side that runs out first is sealed by the door (the
        // floods never met). If it must stay open (a lobby), the other side may still be.
        let mut sealed: Vec<usize> = Vec::new();
        'flood: while sealed.len() < 2 {
            for side in 0..2 {
                if sealed.contains(&side) {
                    continue;
                }
                let Some(k) = queues[side].pop_front() else {
                    sealed.push(side);
                    let pocket = pocket_of(grid, floor, &sides[side]);
                    if holds_any(grid, &pocket, keep_open) {
                        continue;
                    }
                    if !out.iter().any(|q| q.cells == pocket.cells) {
                        out.push(pocket);
                    }
                    break 'flood;
                };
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
                for k2 in next.into_iter().filter(|&k2| k2 != usize::MAX) {
                    match mark[k2] {
                        0 if grid.traversable_index(k2) => {
                            mark[k2] = side as u8 + 1;
                            touched.push(k2);
                            queues[side].push_back(k2);
                            sides[side].push(k2);
                        }
                        // The floods met: the door does not seal either side.
                        m if m == 2 - side as u8 => break 'flood,
                        _ => {}
                    }
                }
                if sides[0].len() + sides[1].len() > cap {
                    break 'flood;
                }
            }
        }
        touched.drain(..).for_each(|k| mark[k] = 0);
    }
    out.sort_by_key(|p| p.cells.len());
    out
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

/// The lower bound of the time from anywhere to one goal (see the module docs).
pub(crate) struct Heuristic {
    goal_floor: usize,
    goal: Point,
    inv_speed: f64,
    /// Per floor: (lobby point, lower bound of its time to the goal).
    via: Vec<Vec<(Point, f64)>>,
    /// `false`: the reference search's bound (straight line on the goal's floor, 0 elsewhere).
    across_floors: bool,
}

/// An elevator lobby node for the heuristic: where, which floor, and its rides (other lobby's
/// index in the same list, seconds).
#[derive(Debug, Clone)]
pub(crate) struct LobbyLink {
    pub(crate) floor: usize,
    pub(crate) at: Point,
    pub(crate) rides: Vec<(usize, f64)>,
}

impl Heuristic {
    pub(crate) fn new(
        goal_floor: usize,
        goal: Point,
        speed: f64,
        floors: usize,
        lobbies: &[LobbyLink],
        across_floors: bool,
    ) -> Self {
        let inv_speed = 1.0 / speed;
        // Bellman–Ford on the handful of lobbies.
        let mut lb: Vec<f64> = lobbies
            .iter()
            .map(|l| {
                if l.floor == goal_floor {
                    l.at.dist(goal) * inv_speed
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        for _ in 0..=lobbies.len() {
            let mut changed = false;
            for a in 0..lobbies.len() {
                let mut best = lb[a];
                for (b, l) in lobbies.iter().enumerate() {
                    if b != a && l.floor == lobbies[a].floor {
                        best = best.min(lobbies[a].at.dist(l.at) * inv_speed + lb[b]);
                    }
                }
                for &(b, t) in &lobbies[a].rides {
                    best = best.min(t + lb[b]);
                }
                if best < lb[a] {
                    lb[a] = best;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let mut via = vec![Vec::new(); floors];
        for (l, b) in lobbies.iter().zip(lb) {
            if b.is_finite() {
                via[l.floor].push((l.at, b));
            }
        }
        Heuristic {
            goal_floor,
            goal,
            inv_speed,
            via,
            across_floors,
        }
    }

    /// Lower bound of the time from `p` on floor `floor` to the goal; infinite if the goal
    /// cannot be reached from that floor at all.
    pub(crate) fn at(&self, floor: usize, p: Point) -> f64 {
        let direct = if floor == self.goal_floor {
            p.dist(self.goal) * self.inv_speed
        } else {
            f64::INFINITY
        };
        if !self.across_floors {
            return if direct.is_finite() { direct } else { 0.0 };
        }
        self.via[floor]
            .iter()
            .map(|(l, b)| p.dist(*l) * self.inv_speed + b)
            .fold(direct, f64::min)
    }
}

/// Per-thread buffers of the search: costs and predecessors valid where `stamp == gen`.
#[derive(Default)]
pub(crate) struct Scratch {
    gen: u32,
    stamp: Vec<u32>,
    best: Vec<f64>,
    prev: Vec<u32>,
    pub(crate) heap: BinaryHeap<crate::plan::QueueItem>,
}

impl Scratch {
    /// Starts a search over `n` nodes.
    pub(crate) fn reset(&mut self, n: usize) {
        if self.stamp.len() < n {
            self.stamp.resize(n, 0);
            self.best.resize(n, f64::INFINITY);
            self.prev.resize(n, u32::MAX);
        }
        self.gen = self.gen.wrapping_add(1);
        if self.gen == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.gen = 1;
        }
        self.heap.clear();
    }

    pub(crate) fn best(&self, k: u32) -> f64 {
        if self.stamp[k as usize] == self.gen {
            self.best[k as usize]
        } else {
            f64::INFINITY
        }
    }

    pub(crate) fn set(&mut self, k: u32, g: f64, prev: u32) {
        let k = k as usize;
        self.stamp[k] = self.gen;
        self.best[k] = g;
        self.prev[k] = prev;
    }

    pub(crate) fn prev(&self, k: u32) -> u32 {
        self.prev[k as usize]
    }
}

thread_local! {
    pub(crate) static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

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
    pub(crate) fn build(adj: &[Vec<crate::plan::Edge>], count: usize) -> Self {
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
fn dijkstra(adj: &[Vec<crate::plan::Edge>], src: usize) -> Vec<f64> {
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

#[cfg(test)]
mod tests {
    use crate::geometry::Point;
    use crate::plan::{NavMap, PlannerConfig};
    use crate::search::NO_POCKET;
    use crate::travel::TravelTimes;
    use crate::Building;

    fn two_floors() -> (Building, NavMap) {
        let b = Building::from_toml_str(
            include_str!("../tests/fixtures/two_floors.toml"),
            "two_floors.toml",
        )
        .unwrap();
        let nav = NavMap::build(&b, &PlannerConfig::default());
        (b, nav)
    }

    #[test]
    fn the_room_behind_a_door_is_a_pocket_and_the_lobby_side_is_not() {
        let (_, nav) = two_floors();
        // Floor 1: office 101 is behind door d101; the west room holds the lobby, so it stays
        // open even though it too is sealed by the door. Floor 2 has no doors.
        assert_eq!(nav.pocket_count(), 1);
        let at = |x, y| nav.pocket_at_point(1, Point::new(x, y));
        assert_ne!(at(9.0, 4.0), NO_POCKET);
        assert_eq!(at(9.0, 4.0), at(11.0, 2.0));
        assert_eq!(at(1.5, 1.5), NO_POCKET);
        assert_eq!(at(1.8, 6.2), NO_POCKET);
        // The door line itself belongs to neither side.
        assert_eq!(at(6.0, 4.0), NO_POCKET);
    }

    #[test]
    fn a_room_with_two_doors_is_no_pocket() {
        let text = include_str!("../tests/fixtures/two_floors.toml")
            .replacen("[6.0, 4.5, 6.0, 8.0],", "[6.0, 4.5, 6.0, 6.0],\n  [6.0, 7.0, 6.0, 8.0],", 1)
            .replacen(
                "  { name = \"d101\",",
                "  { name = \"d101b\", from = [6.0, 6.0], to = [6.0, 7.0], room = \"101\" },\n  { name = \"d101\",",
                1,
            );
        let b = Building::from_toml_str(&text, "t.toml").unwrap();
        let nav = NavMap::build(&b, &PlannerConfig::default());
        assert_eq!(nav.pocket_count(), 0);
    }

    /// The search's lower bound never exceeds the true roadmap time (the oracle's), between
    /// any two locations of the default building, on the same floor or not.
    #[test]
    fn the_bounds_are_lower_bounds_on_the_default_map() {
        let path = format!("{}/../../maps/office.toml", env!("CARGO_MANIFEST_DIR"));
        let b = crate::load(&path).unwrap();
        let nav = NavMap::build(&b, &PlannerConfig::default());
        assert!(nav.pocket_count() > 100, "{}", nav.pocket_count());
        let tt = TravelTimes::compute(&nav);
        let names = tt.names().to_vec();
        let mut checked = 0;
        for (i, a) in names.iter().enumerate().step_by(3) {
            for c in names.iter().skip(i % 5).step_by(7) {
                let bound = nav.lower_bound_s(a, c).unwrap();
                let t = tt.time_s(a, c).unwrap();
                assert!(bound <= t + 1e-6, "{a} -> {c}: bound {bound} > time {t}");
                checked += 1;
            }
        }
        assert!(checked > 1000, "{checked}");
    }
}
