//! Building a [`NavMap`]: each floor's grid from its obstacles, then its roadmap (derived from
//! the grid, or the file's hand-made graph), and the elevator edges between lobbies.

use std::collections::{HashMap, HashSet};

use super::config::PlannerConfig;
use super::navmap::NavMap;
use super::obstacles::{named_obstacles, FloorNav};
use super::overlay::Overlay;
use crate::geometry::{bounds_of, Point, Rect, Shape};
use crate::graph::{Edge, Node};
use crate::grid::{tangent_at_corner, FloorGrid, NO_COMPONENT};
use crate::model::{Building, Floor, NavGraph};
use crate::search::Landmarks;

/// Disjoint sets over 0..n (path halving, union by size).
struct UnionFind {
    parent: Vec<usize>,
    size: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
            size: vec![1; n],
        }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (mut a, mut b) = (self.find(a), self.find(b));
        if a == b {
            return;
        }
        if self.size[a] < self.size[b] {
            std::mem::swap(&mut a, &mut b);
        }
        self.parent[b] = a;
        self.size[a] += self.size[b];
    }
}

impl NavMap {
    /// Builds grids and roadmap for every floor of `b`, and the search's index (dead-end
    /// rooms, lower bounds).
    pub fn build(b: &Building, config: &PlannerConfig) -> NavMap {
        let mut nav = Self::build_unindexed(b, config);
        nav.index_for_search(b);
        nav
    }

    /// Grids and roadmap only: enough for the loader's checks (clearance, reachability);
    /// its searches are correct but slower.
    pub(crate) fn build_unindexed(b: &Building, config: &PlannerConfig) -> NavMap {
        let floors = b.floors.iter().map(|f| floor_nav(b, f, config)).collect();
        let mut nav = NavMap {
            config: config.clone(),
            floors,
            nodes: Vec::new(),
            adj: Vec::new(),
            elevator_names: b.elevators.iter().map(|e| e.name.clone()).collect(),
            locations: HashMap::new(),
            location_names: Vec::new(),
            floor_nodes: Vec::new(),
            pockets: Vec::new(),
            node_pocket: Vec::new(),
            lobbies: Vec::new(),
            landmarks: Landmarks::default(),
            hand_made: b.navigation.as_ref().map(|_| HashMap::new()),
        };
        for (fi, f) in b.floors.iter().enumerate() {
            match &b.navigation {
                Some(g) => nav.graph_roadmap(fi, f, g),
                None => nav.build_roadmap(fi, f),
            }
        }
        nav.elevator_edges(b);
        nav
    }

    /// Elevators: an edge between every two lobbies of the same elevator.
    fn elevator_edges(&mut self, b: &Building) {
        for (ei, e) in b.elevators.iter().enumerate() {
            let lobbies: Vec<(u32, i32)> = e
                .stops
                .iter()
                .filter_map(|s| self.locations.get(&s.lobby).copied())
                .collect();
            for &(u, fu) in &lobbies {
                for &(v, fv) in &lobbies {
                    if u != v {
                        self.adj[u as usize].push(Edge {
                            to: v,
                            length_m: 0.0,
                            time_s: e.ride_time_s(fu, fv),
                            ride: Some(ei as u16),
                        });
                    }
                }
            }
        }
    }

    /// The roadmap of floor `fi` from a hand-made graph: its locations, then its nodes; its
    /// edges as straight drives. (The loader has checked ids, floors and clearance.)
    fn graph_roadmap(&mut self, fi: usize, f: &Floor, g: &NavGraph) {
        let base = self.nodes.len();
        let mut index: HashMap<&str, usize> = HashMap::new();
        for l in &f.locations {
            let k = self.nodes.len();
            self.locations.insert(l.name.clone(), (k as u32, f.level));
            self.location_names.push(l.name.clone());
            index.insert(&l.name, k);
            self.nodes.push(Node {
                floor: fi,
                p: l.pose.point(),
            });
        }
        for n in g.nodes.iter().filter(|n| n.floor == f.level) {
            let k = self.nodes.len();
            index.insert(&n.id, k);
            if let Some(ids) = &mut self.hand_made {
                ids.insert(n.id.clone(), k as u32);
            }
            self.nodes.push(Node { floor: fi, p: n.at });
        }
        self.adj.resize(self.nodes.len(), Vec::new());
        let speed = self.config.speed_m_s;
        for e in g.edges.iter().filter(|e| e.floor == f.level) {
            let (Some(&a), Some(&b)) = (index.get(e.a.as_str()), index.get(e.b.as_str())) else {
                continue;
            };
            let d = self.nodes[a].p.dist(self.nodes[b].p);
            for (u, v) in [(a, b), (b, a)] {
                self.adj[u].push(Edge {
                    to: v as u32,
                    length_m: d,
                    time_s: d / speed,
                    ride: None,
                });
            }
        }
        self.floor_nodes.push(base..self.nodes.len());
    }

    /// Whether the roadmap is the file's hand-made navigation graph.
    pub fn is_hand_made(&self) -> bool {
        self.hand_made.is_some()
    }

    /// The roadmap node of a location or hand-made graph node, by name.
    pub(crate) fn roadmap_node(&self, name: &str) -> Option<usize> {
        self.locations
            .get(name)
            .map(|&(k, _)| k as usize)
            .or_else(|| self.hand_made.as_ref()?.get(name).map(|&k| k as usize))
    }

    /// Which roadmap nodes a chain of edges and elevator rides joins to location `from`.
    pub(crate) fn roadmap_reach(&self, from: &str) -> Vec<bool> {
        let mut seen = vec![false; self.nodes.len()];
        let Some(s) = self.roadmap_node(from) else {
            return seen;
        };
        let mut stack = vec![s];
        seen[s] = true;
        while let Some(u) = stack.pop() {
            for e in &self.adj[u] {
                if !seen[e.to as usize] {
                    seen[e.to as usize] = true;
                    stack.push(e.to as usize);
                }
            }
        }
        seen
    }

    /// The roadmap of floor `fi` derived from its grid: points at the named locations, the
    /// corner cells, beside the doors and one per piece of free space in every lattice block;
    /// edges between points in sight of each other; then the splits repaired.
    fn build_roadmap(&mut self, fi: usize, f: &Floor) {
        let base = self.nodes.len();
        // Named locations first: they keep their exact stop point.
        for (k, l) in f.locations.iter().enumerate() {
            self.locations
                .insert(l.name.clone(), ((base + k) as u32, f.level));
            self.location_names.push(l.name.clone());
        }
        let grid = &self.floors[fi].grid;
        let (mut pts, masks) = roadmap_points(grid, f, self.config.lattice_m);
        let links = Links {
            base,
            speed: self.config.speed_m_s,
        };
        let mut adj = roadmap_edges(grid, &pts, &masks, self.config.edge_range_m, &links);
        self.repair_splits(fi, f.level, &mut pts, &mut adj, &links);
        self.nodes
            .extend(pts.iter().map(|p| Node { floor: fi, p: *p }));
        self.adj.extend(adj);
        self.floor_nodes.push(base..self.nodes.len());
    }

    /// Repair: nodes in one piece of free space must be one piece of roadmap. Where the
    /// roadmap splits (a gap narrower than its nodes' spacing), a grid path joins the parts.
    fn repair_splits(
        &self,
        fi: usize,
        level: i32,
        pts: &mut Vec<Point>,
        adj: &mut Vec<Vec<Edge>>,
        links: &Links,
    ) {
        let grid = &self.floors[fi].grid;
        for (r, k) in split_parts(grid, pts, adj, links.base) {
            let ov = Overlay::empty(links.base as u32 + pts.len() as u32);
            let Some(path) = self.grid_astar(fi, pts[r], pts[k], &ov) else {
                continue;
            };
            let path = self.shortcut(fi, &path, &ov);
            tracing::debug!(floor = level, "roadmap repair: joined nodes {r} and {k}");
            let mut prev = r;
            for (i, p) in path.iter().enumerate().skip(1) {
                let id = if i + 1 == path.len() {
                    k
                } else {
                    pts.push(*p);
                    adj.push(Vec::new());
                    pts.len() - 1
                };
                let d = pts[prev].dist(pts[id]);
                links.link(adj, prev, id, d);
                prev = id;
            }
        }
    }
}

/// The grid and obstacles of floor `f`, the grid spanning its obstacles and stop points.
fn floor_nav(b: &Building, f: &Floor, config: &PlannerConfig) -> FloorNav {
    let obstacles = named_obstacles(b, f, config.robot_height_m);
    let pts = obstacles
        .iter()
        .flat_map(|o| {
            let r = o.shape.bounds();
            [r.min, r.max]
        })
        .chain(f.locations.iter().map(|l| l.pose.point()));
    let bounds = bounds_of(pts).unwrap_or(Rect {
        min: Point::new(0.0, 0.0),
        max: Point::new(1.0, 1.0),
    });
    let shapes: Vec<Shape> = obstacles.iter().map(|o| o.shape.clone()).collect();
    let grid = FloorGrid::build(
        &shapes,
        bounds,
        config.cell_m,
        config.required_clearance_m(),
    );
    FloorNav {
        level: f.level,
        grid,
        obstacles,
    }
}

/// How a floor's roadmap edges are made: node ids from `base`, times at `speed` m/s.
struct Links {
    base: usize,
    speed: f64,
}

impl Links {
    /// Joins points k and m (floor-local indices) both ways.
    fn link(&self, adj: &mut [Vec<Edge>], k: usize, m: usize, d: f64) {
        let e = |to: usize| Edge {
            to: (self.base + to) as u32,
            length_m: d,
            time_s: d / self.speed,
            ride: None,
        };
        adj[k].push(e(m));
        adj[m].push(e(k));
    }
}

/// The roadmap's points on one floor, in id order: the named locations' stop points, every
/// corner cell (with its corner mask), points beside each door and one per piece of free
/// space in every `lattice_m` block, at most one per 0.3 m bucket and only in free space a
/// named location is in.
fn roadmap_points(grid: &FloorGrid, f: &Floor, lattice_m: f64) -> (Vec<Point>, Vec<u8>) {
    // Only the free space a named location is in matters (not the building's outside, not
    // closed shafts); plans from elsewhere fall back to the grid.
    let useful: HashSet<u32> = f
        .locations
        .iter()
        .map(|l| grid.component(l.pose.point()))
        .filter(|&c| c != NO_COMPONENT)
        .collect();
    let in_use = |p: Point| useful.contains(&grid.component(p));
    let spacing = 0.3;
    let bucket = |p: Point| {
        (
            (p.x / spacing).floor() as i64,
            (p.y / spacing).floor() as i64,
        )
    };
    let mut taken: HashSet<(i64, i64)> = HashSet::new();
    let mut pts: Vec<Point> = Vec::new();
    for l in &f.locations {
        pts.push(l.pose.point());
        taken.insert(bucket(l.pose.point()));
    }
    // Every corner cell is kept: thinning them loses the ones a tight path needs.
    let mut masks: Vec<u8> = vec![0; pts.len()];
    for (i, j, mask) in grid.corner_cells() {
        let p = grid.center(i, j);
        if in_use(p) {
            taken.insert(bucket(p));
            pts.push(p);
            masks.push(mask);
        }
    }
    let mut add = |p: Point, pts: &mut Vec<Point>| {
        if in_use(p) && taken.insert(bucket(p)) {
            pts.push(p);
        }
    };
    for d in &f.doors {
        let c = d.center();
        let (dx, dy) = (d.b.x - d.a.x, d.b.y - d.a.y);
        let len = dx.hypot(dy);
        let n = Point::new(-dy / len, dx / len);
        for s in [-0.6, 0.0, 0.6] {
            let p = Point::new(c.x + n.x * s, c.y + n.y * s);
            if grid.traversable(p) {
                add(p, &mut pts);
            }
        }
    }
    for (i, j) in grid.block_cells(lattice_m) {
        add(grid.center(i, j), &mut pts);
    }
    (pts, masks)
}

/// Edges between points within `range` m whose segment keeps clearance and that can be part
/// of a taut path at corner points (a corner's edges leave it along its tangents).
fn roadmap_edges(
    grid: &FloorGrid,
    pts: &[Point],
    masks: &[u8],
    range: f64,
    links: &Links,
) -> Vec<Vec<Edge>> {
    let cell = |p: Point| ((p.x / range).floor() as i64, (p.y / range).floor() as i64);
    let mut buckets: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (k, p) in pts.iter().enumerate() {
        buckets.entry(cell(*p)).or_default().push(k);
    }
    let mask = |n: usize| masks.get(n).copied().unwrap_or(0);
    let mut adj: Vec<Vec<Edge>> = vec![Vec::new(); pts.len()];
    for (k, p) in pts.iter().enumerate() {
        if !grid.traversable(*p) {
            continue;
        }
        let (cx, cy) = cell(*p);
        for bx in cx - 1..=cx + 1 {
            for by in cy - 1..=cy + 1 {
                let Some(list) = buckets.get(&(bx, by)) else {
                    continue;
                };
                for &m in list {
                    if m <= k {
                        continue;
                    }
                    let q = pts[m];
                    let d = p.dist(q);
                    let (ex, ey) = (q.x - p.x, q.y - p.y);
                    if d > range
                        || !tangent_at_corner(mask(k), ex, ey)
                        || !tangent_at_corner(mask(m), -ex, -ey)
                        || !grid.segment_free(*p, q)
                    {
                        continue;
                    }
                    links.link(&mut adj, k, m, d);
                }
            }
        }
    }
    adj
}

/// Pairs (first point of a piece of free space, first point of another roadmap part in the
/// same piece) to join, in point order.
fn split_parts(
    grid: &FloorGrid,
    pts: &[Point],
    adj: &[Vec<Edge>],
    base: usize,
) -> Vec<(usize, usize)> {
    let mut uf = UnionFind::new(pts.len());
    for (k, edges) in adj.iter().enumerate() {
        for e in edges {
            uf.union(k, e.to as usize - base);
        }
    }
    let mut first_of: HashMap<(u32, usize), usize> = HashMap::new();
    let mut rep_of_component: HashMap<u32, usize> = HashMap::new();
    for (k, p) in pts.iter().enumerate() {
        let c = grid.component(*p);
        if c == NO_COMPONENT {
            continue;
        }
        first_of.entry((c, uf.find(k))).or_insert(k);
    }
    let mut joins: Vec<(usize, usize)> = Vec::new();
    let mut firsts: Vec<((u32, usize), usize)> = first_of.into_iter().collect();
    firsts.sort_by_key(|&(_, k)| k);
    for ((c, _), k) in firsts {
        match rep_of_component.get(&c) {
            None => {
                rep_of_component.insert(c, k);
            }
            Some(&r) => joins.push((r, k)),
        }
    }
    joins
}
