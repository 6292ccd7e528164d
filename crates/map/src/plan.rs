//! Path planning on a [`Building`]: where the robot can drive, and the shortest way there.
//!
//! [`NavMap::build`] rasterises each floor into a [`FloorGrid`] (exact clearance per cell) and
//! derives a *roadmap* from it: nodes at the convex corners of the space the robot's centre
//! may occupy (the only places where shortest paths bend), at doors, at named locations and
//! on the most open cell of each piece of free space in every 2 m block (so that
//! corridors and open areas stay connected); edges join nodes within
//! [`PlannerConfig::edge_range_m`] whose straight segment keeps the clearance. Elevators add
//! edges between their lobbies, weighted by their ride time. Searches run on time (seconds):
//! driving at [`PlannerConfig::speed_m_s`] plus elevator time, so the planner picks the
//! quickest elevator. A path found on the roadmap is then shortened by line-of-sight
//! shortcuts that keep the clearance.
//!
//! Obstacles not in the map (a trolley in a corridor, a crowd) are passed to
//! [`NavMap::plan_avoiding`] as [`Blocker`]s: roadmap nodes and edges they touch are skipped
//! and a ring of extra nodes around each lets paths go round it. If the roadmap finds no way
//! but the grid might (a narrow gap the roadmap has no node in), an A* search on the grid
//! itself decides.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap, HashSet};

use serde::Serialize;

use crate::geometry::{bounds_of, Point, Rect, Shape};
use crate::grid::{tangent_at_corner, FloorGrid, NO_COMPONENT};
use crate::model::{Building, Floor, NavGraph};
use crate::search::{
    find_pockets, link_parents, pocket_at, Heuristic, Landmarks, LobbyLink, Pocket, Search,
    NO_POCKET, SCRATCH,
};

/// How many ALT landmarks the search keeps (each one costs a Dijkstra over the building when
/// the map is built and 8 bytes per node).
const LANDMARKS: usize = 12;

/// The robot and the planner's resolution. The defaults describe a CoBot-like robot: 0.25 m
/// radius, 1 m tall, driving 0.6 m/s on average.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// Robot's footprint radius, metres.
    pub robot_radius_m: f64,
    /// Extra distance kept from obstacles beyond the radius, metres. It also absorbs the
    /// grid's resolution (see [`FloorGrid`]): keep it ≥ `cell_m`.
    pub margin_m: f64,
    /// Robot height, metres: furniture parts whose band overlaps [0, height] block it.
    pub robot_height_m: f64,
    /// Average driving speed used for travel times, m/s. The paper's robots drove 4.9 km in
    /// 138 minutes of task execution, 0.59 m/s overall; their top speed was 0.75 m/s.
    pub speed_m_s: f64,
    /// Grid cell side, metres.
    pub cell_m: f64,
    /// Longest roadmap edge, metres.
    pub edge_range_m: f64,
    /// Side of the blocks that each get a roadmap node per piece of free space, metres.
    pub lattice_m: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            robot_radius_m: 0.25,
            margin_m: 0.10,
            robot_height_m: 1.0,
            speed_m_s: 0.6,
            cell_m: 0.1,
            edge_range_m: 7.0,
            lattice_m: 2.0,
        }
    }
}

impl PlannerConfig {
    /// Clearance the planner keeps between the robot's centre and any obstacle.
    pub fn required_clearance_m(&self) -> f64 {
        self.robot_radius_m + self.margin_m
    }
}

/// A point on a given floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Place {
    pub floor: i32,
    pub at: Point,
}

impl Place {
    pub fn new(floor: i32, x: f64, y: f64) -> Self {
        Self {
            floor,
            at: Point::new(x, y),
        }
    }
}

/// An obstacle that is not in the map, on one floor.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Blocker {
    pub floor: i32,
    pub shape: Shape,
}

/// One part of a path: driving on a floor, or riding an elevator.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Leg {
    /// Drive through `waypoints` (first = where the leg starts) on `floor`.
    Drive {
        floor: i32,
        waypoints: Vec<Point>,
        length_m: f64,
    },
    /// Wait for and ride elevator `elevator` from `from_floor` to `to_floor`.
    Ride {
        elevator: String,
        from_floor: i32,
        to_floor: i32,
        time_s: f64,
    },
}

/// A planned path.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Path {
    pub legs: Vec<Leg>,
    /// Total driving length, metres (elevator rides not included).
    pub length_m: f64,
    /// Driving time at the nominal speed plus elevator time, seconds.
    pub travel_time_s: f64,
}

/// Why no path was planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("unknown location {0:?}")]
    UnknownLocation(String),
    #[error("the building has no floor {0}")]
    UnknownFloor(i32),
    #[error("the start ({x:.2}, {y:.2}) on floor {floor} is not within reach of free space")]
    StartBlocked { floor: i32, x: f64, y: f64 },
    #[error("the goal ({x:.2}, {y:.2}) on floor {floor} is not free space the robot fits in")]
    GoalBlocked { floor: i32, x: f64, y: f64 },
    #[error("no driveable path from floor {from_floor} ({from_x:.2}, {from_y:.2}) to floor {to_floor} ({to_x:.2}, {to_y:.2})")]
    NoPath {
        from_floor: i32,
        from_x: f64,
        from_y: f64,
        to_floor: i32,
        to_x: f64,
        to_y: f64,
    },
}

/// An obstacle of a floor with the name problems and queries show for it.
#[derive(Debug, Clone)]
struct NamedObstacle {
    name: String,
    shape: Shape,
}

#[derive(Debug, Clone)]
pub(crate) struct FloorNav {
    pub(crate) level: i32,
    pub(crate) grid: FloorGrid,
    obstacles: Vec<NamedObstacle>,
}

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

/// The planner's view of a building: a grid and roadmap per floor, elevators between them.
#[derive(Debug, Clone)]
pub struct NavMap {
    config: PlannerConfig,
    pub(crate) floors: Vec<FloorNav>,
    pub(crate) nodes: Vec<Node>,
    pub(crate) adj: Vec<Vec<Edge>>,
    elevator_names: Vec<String>,
    /// Location name → (node, floor level).
    pub(crate) locations: HashMap<String, (u32, i32)>,
    /// Location names in building order.
    pub(crate) location_names: Vec<String>,
    /// The roadmap nodes of each floor (contiguous, in floor order).
    pub(crate) floor_nodes: Vec<std::ops::Range<usize>>,
    /// Dead-end rooms (see [`crate::search`]), each floor's smallest first.
    pockets: Vec<Pocket>,
    /// The innermost pocket of each node, or [`NO_POCKET`].
    node_pocket: Vec<u32>,
    /// The elevator lobbies, for the search's lower bound across floors.
    lobbies: Vec<LobbyLink>,
    /// ALT lower bounds (see [`crate::search`]).
    landmarks: Landmarks,
    /// The roadmap is the file's hand-made navigation graph: node ids → nodes.
    hand_made: Option<HashMap<String, u32>>,
}

/// The places reachable from some start (see [`NavMap::reachable_from`]).
#[derive(Debug, Clone)]
pub struct Reach<'a> {
    nav: &'a NavMap,
    components: HashSet<(usize, u32)>,
}

impl Reach<'_> {
    /// Whether the robot can drive to `p` on floor `level`.
    pub fn contains(&self, level: i32, p: Point) -> bool {
        let Some(fi) = self.nav.floor_index(level) else {
            return false;
        };
        let c = self.nav.floors[fi].grid.component(p);
        c != NO_COMPONENT && self.components.contains(&(fi, c))
    }
}

#[derive(PartialEq)]
pub(crate) struct QueueItem {
    f: f64,
    g: f64,
    node: u32,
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

/// Obstacles added for one query, with the roadmap extended around them.
struct Overlay<'a> {
    blockers: Vec<(usize, &'a Shape, Rect)>,
    nodes: Vec<Node>,
    /// Adjacency of overlay nodes (ids from `base`), and extra edges from base nodes.
    adj: HashMap<u32, Vec<Edge>>,
    base: u32,
}

impl Overlay<'_> {
    fn empty(base: u32) -> Self {
        Overlay {
            blockers: Vec::new(),
            nodes: Vec::new(),
            adj: HashMap::new(),
            base,
        }
    }
}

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
        let need = config.required_clearance_m();
        let mut floors = Vec::new();
        for f in &b.floors {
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
            let grid = FloorGrid::build(&shapes, bounds, config.cell_m, need);
            floors.push(FloorNav {
                level: f.level,
                grid,
                obstacles,
            });
        }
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
        // Elevators: an edge between every two lobbies of the same elevator.
        for (ei, e) in b.elevators.iter().enumerate() {
            let lobbies: Vec<(u32, i32)> = e
                .stops
                .iter()
                .filter_map(|s| nav.locations.get(&s.lobby).copied())
                .collect();
            for &(u, fu) in &lobbies {
                for &(v, fv) in &lobbies {
                    if u != v {
                        nav.adj[u as usize].push(Edge {
                            to: v,
                            length_m: 0.0,
                            time_s: e.ride_time_s(fu, fv),
                            ride: Some(ei as u16),
                        });
                    }
                }
            }
        }
        nav
    }

    /// The search's structures: elevator lobbies with their rides, and the pockets (dead-end
    /// rooms) of every floor with each node's pocket.
    fn index_for_search(&mut self, b: &Building) {
        let ride_nodes: Vec<u32> = (0..self.nodes.len() as u32)
            .filter(|&k| self.adj[k as usize].iter().any(|e| e.ride.is_some()))
            .collect();
        self.lobbies = ride_nodes
            .iter()
            .map(|&k| LobbyLink {
                floor: self.nodes[k as usize].floor,
                at: self.nodes[k as usize].p,
                rides: self.adj[k as usize]
                    .iter()
                    .filter(|e| e.ride.is_some())
                    .filter_map(|e| {
                        let to = ride_nodes.iter().position(|&r| r == e.to)?;
                        Some((to, e.time_s))
                    })
                    .collect(),
            })
            .collect();
        let mut pockets = Vec::new();
        // A hand-made graph may lead through a room and out again: no pockets then.
        let floors_with_pockets = if self.hand_made.is_some() {
            0
        } else {
            b.floors.len()
        };
        for (fi, f) in b.floors.iter().enumerate().take(floors_with_pockets) {
            let keep_open: Vec<Point> = self
                .lobbies
                .iter()
                .filter(|l| l.floor == fi)
                .map(|l| l.at)
                .collect();
            pockets.extend(find_pockets(
                &self.floors[fi].grid,
                fi,
                &f.doors,
                &keep_open,
            ));
        }
        let grids: Vec<&FloorGrid> = self.floors.iter().map(|f| &f.grid).collect();
        link_parents(&mut pockets, &grids);
        self.node_pocket = self
            .nodes
            .iter()
            .map(|n| pocket_at(&pockets, &self.floors[n.floor].grid, n.floor, n.p))
            .collect();
        self.pockets = pockets;
        self.landmarks = Landmarks::build(&self.adj, LANDMARKS);
        tracing::debug!(pockets = self.pockets.len(), "roadmap indexed for search");
    }

    /// The lower bound through elevator lobbies towards `goal` (see [`Heuristic`]).
    fn heuristic(&self, goal: Node, across_floors: bool) -> Heuristic {
        Heuristic::new(
            goal.floor,
            goal.p,
            self.config.speed_m_s,
            self.floors.len(),
            &self.lobbies,
            across_floors,
        )
    }

    /// The pocket holding `p` on floor index `fi` and every pocket around it.
    fn pocket_chain(&self, fi: usize, p: Point, out: &mut Vec<u32>) {
        let mut k = pocket_at(&self.pockets, &self.floors[fi].grid, fi, p);
        while k != NO_POCKET && !out.contains(&k) {
            out.push(k);
            k = self.pockets[k as usize].parent;
        }
    }

    /// Number of dead-end rooms the search skips when they hold neither end, for reports.
    pub fn pocket_count(&self) -> usize {
        self.pockets.len()
    }

    #[cfg(test)]
    pub(crate) fn pocket_at_point(&self, level: i32, p: Point) -> u32 {
        let fi = self.floor_index(level).expect("a floor of the map");
        pocket_at(&self.pockets, &self.floors[fi].grid, fi, p)
    }

    /// The fast search's lower bound of the time between two named locations (lobby bound
    /// and landmarks), for tests.
    #[cfg(test)]
    pub(crate) fn lower_bound_s(&self, from: &str, to: &str) -> Result<f64, PlanError> {
        let node = |name: &str| {
            self.locations
                .get(name)
                .map(|&(k, _)| k)
                .ok_or_else(|| PlanError::UnknownLocation(name.to_string()))
        };
        let (a, g) = (node(from)?, node(to)?);
        let h = self.heuristic(self.nodes[g as usize], true);
        let n = self.nodes[a as usize];
        let alt = self
            .landmarks
            .bound(a as usize, self.landmarks.row(g as usize));
        Ok(h.at(n.floor, n.p).max(alt))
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

    fn build_roadmap(&mut self, fi: usize, f: &Floor) {
        let grid = &self.floors[fi].grid;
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
        // Named locations first: they keep their exact stop point.
        for l in &f.locations {
            let id = (self.nodes.len() + pts.len()) as u32;
            self.locations.insert(l.name.clone(), (id, f.level));
            self.location_names.push(l.name.clone());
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
        for (i, j) in grid.block_cells(self.config.lattice_m) {
            add(grid.center(i, j), &mut pts);
        }
        // Edges between nodes within range whose segment keeps clearance and that can be part
        // of a taut path at corner nodes.
        let base = self.nodes.len();
        let range = self.config.edge_range_m;
        let speed = self.config.speed_m_s;
        let cell = |p: Point| ((p.x / range).floor() as i64, (p.y / range).floor() as i64);
        let mut buckets: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (k, p) in pts.iter().enumerate() {
            buckets.entry(cell(*p)).or_default().push(k);
        }
        let mask = |n: usize| masks.get(n).copied().unwrap_or(0);
        let mut adj: Vec<Vec<Edge>> = vec![Vec::new(); pts.len()];
        let link = |adj: &mut Vec<Vec<Edge>>, k: usize, m: usize, d: f64| {
            let e = |to: usize| Edge {
                to: (base + to) as u32,
                length_m: d,
                time_s: d / speed,
                ride: None,
            };
            adj[k].push(e(m));
            adj[m].push(e(k));
        };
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
                        link(&mut adj, k, m, d);
                    }
                }
            }
        }
        // Repair: nodes in one piece of free space must be one piece of roadmap. Where the
        // roadmap splits (a gap narrower than its nodes' spacing), a grid path joins the parts.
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
        for (r, k) in joins {
            let ov = Overlay::empty(base as u32 + pts.len() as u32);
            let Some(path) = self.grid_astar(fi, pts[r], pts[k], &ov) else {
                continue;
            };
            let path = self.shortcut(fi, &path, &ov);
            tracing::debug!(floor = f.level, "roadmap repair: joined nodes {r} and {k}");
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
                link(&mut adj, prev, id, d);
                prev = id;
            }
        }
        self.nodes
            .extend(pts.iter().map(|p| Node { floor: fi, p: *p }));
        self.adj.extend(adj);
        self.floor_nodes.push(base..self.nodes.len());
    }

    /// The configuration the map was built with.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    pub(crate) fn floor_index(&self, level: i32) -> Option<usize> {
        self.floors.iter().position(|f| f.level == level)
    }

    /// The grid of floor `level`.
    pub fn grid(&self, level: i32) -> Option<&FloorGrid> {
        self.floor_index(level).map(|i| &self.floors[i].grid)
    }

    /// The area the floors' grids cover (the same frame on every floor).
    pub fn bounds(&self) -> Option<Rect> {
        self.floors
            .iter()
            .map(|f| {
                let g = &f.grid;
                Rect::from_corners(
                    g.origin,
                    Point::new(
                        g.origin.x + g.nx as f64 * g.cell_m,
                        g.origin.y + g.ny as f64 * g.cell_m,
                    ),
                )
            })
            .reduce(|a, b| a.union(&b))
    }

    /// Number of roadmap nodes and (directed) edges, for reports.
    pub fn roadmap_size(&self) -> (usize, usize) {
        (self.nodes.len(), self.adj.iter().map(Vec::len).sum())
    }

    /// Where the named location's robot stops.
    pub fn place(&self, name: &str) -> Result<Place, PlanError> {
        let &(node, floor) = self
            .locations
            .get(name)
            .ok_or_else(|| PlanError::UnknownLocation(name.to_string()))?;
        Ok(Place {
            floor,
            at: self.nodes[node as usize].p,
        })
    }

    /// Exact distance from `p` to the nearest obstacle on floor `level` (walls, furniture
    /// reaching into the robot's height, elevator shafts); 0 on an unknown floor.
    pub fn exact_clearance_m(&self, level: i32, p: Point) -> f64 {
        self.floor_index(level)
            .map(|fi| {
                self.floors[fi]
                    .obstacles
                    .iter()
                    .map(|o| o.shape.distance(p))
                    .fold(f64::INFINITY, f64::min)
            })
            .unwrap_or(0.0)
    }

    /// Exact clearance at `p`, counting `blockers` on that floor too.
    pub fn clearance_m(&self, level: i32, p: Point, blockers: &[Blocker]) -> f64 {
        blockers
            .iter()
            .filter(|b| b.floor == level)
            .map(|b| b.shape.distance(p))
            .fold(self.exact_clearance_m(level, p), f64::min)
    }

    /// Whether a disc of radius `r_m` centred at `p` on floor `level` touches no obstacle
    /// (map or `blockers`).
    pub fn is_free(&self, level: i32, p: Point, r_m: f64, blockers: &[Blocker]) -> bool {
        self.floor_index(level).is_some() && self.clearance_m(level, p, blockers) >= r_m
    }

    /// Whether the planner lets the robot's centre be at `p` (clearance ≥ radius + margin, on
    /// the grid).
    pub fn is_traversable(&self, level: i32, p: Point) -> bool {
        self.grid(level).is_some_and(|g| g.traversable(p))
    }

    /// The name of the obstacle nearest to `p` ("wall #3", "furniture \"t1\" top").
    pub fn nearest_obstacle_name(&self, level: i32, p: Point) -> Option<String> {
        let fi = self.floor_index(level)?;
        self.floors[fi]
            .obstacles
            .iter()
            .map(|o| (o.shape.distance(p), &o.name))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, n)| n.clone())
    }

    /// The obstacle nearest to the segment `a`–`b` on floor `level` and its exact distance.
    pub fn nearest_obstacle_to_segment(
        &self,
        level: i32,
        a: Point,
        b: Point,
    ) -> Option<(f64, String)> {
        let fi = self.floor_index(level)?;
        self.floors[fi]
            .obstacles
            .iter()
            .map(|o| (o.shape.segment_distance(a, b), &o.name))
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .map(|(d, n)| (d, n.clone()))
    }

    /// Every place reachable by driving (and riding elevators) from `p` on floor `level`.
    pub fn reachable_from(&self, level: i32, p: Point) -> Reach<'_> {
        let mut components = HashSet::new();
        if let Some(fi) = self.floor_index(level) {
            let c = self.floors[fi].grid.component(p);
            if c != NO_COMPONENT {
                components.insert((fi, c));
            }
        }
        // Elevator edges join the lobbies' components; grow to a fixed point.
        loop {
            let mut grew = false;
            for (u, edges) in self.adj.iter().enumerate() {
                let nu = self.nodes[u];
                let cu = self.floors[nu.floor].grid.component(nu.p);
                if !components.contains(&(nu.floor, cu)) {
                    continue;
                }
                for e in edges.iter().filter(|e| e.ride.is_some()) {
                    let nv = self.nodes[e.to as usize];
                    let cv = self.floors[nv.floor].grid.component(nv.p);
                    if cv != NO_COMPONENT && components.insert((nv.floor, cv)) {
                        grew = true;
                    }
                }
            }
            if !grew {
                break;
            }
        }
        Reach {
            nav: self,
            components,
        }
    }

    /// The shortest (quickest) path between two named locations.
    pub fn plan_between(&self, from: &str, to: &str) -> Result<Path, PlanError> {
        self.plan(self.place(from)?, self.place(to)?)
    }

    /// The quickest driveable path from `from` to `to`, through elevators if the floors differ.
    pub fn plan(&self, from: Place, to: Place) -> Result<Path, PlanError> {
        self.plan_avoiding(from, to, &[])
    }

    /// Like [`NavMap::plan`], avoiding `blockers` as well as the map's obstacles.
    pub fn plan_avoiding(
        &self,
        from: Place,
        to: Place,
        blockers: &[Blocker],
    ) -> Result<Path, PlanError> {
        self.plan_with(from, to, blockers, Search::Fast)
    }

    /// Like [`NavMap::plan_avoiding`] with a choice of search: [`Search::Reference`] is the
    /// slow whole-building search the fast one is compared with.
    pub fn plan_with(
        &self,
        from: Place,
        to: Place,
        blockers: &[Blocker],
        search: Search,
    ) -> Result<Path, PlanError> {
        let ff = self
            .floor_index(from.floor)
            .ok_or(PlanError::UnknownFloor(from.floor))?;
        let tf = self
            .floor_index(to.floor)
            .ok_or(PlanError::UnknownFloor(to.floor))?;
        let mut ov = Overlay {
            blockers: blockers
                .iter()
                .filter_map(|b| {
                    self.floor_index(b.floor)
                        .map(|fi| (fi, &b.shape, b.shape.bounds()))
                })
                .collect(),
            nodes: Vec::new(),
            adj: HashMap::new(),
            base: self.nodes.len() as u32,
        };
        let no_path = || PlanError::NoPath {
            from_floor: from.floor,
            from_x: from.at.x,
            from_y: from.at.y,
            to_floor: to.floor,
            to_x: to.at.x,
            to_y: to.at.y,
        };
        // Start: the robot may be slightly too close to something (it got pushed, it is
        // docking); it then first drives to the nearest cell with full clearance.
        let start_pt =
            self.free_point_near(ff, from.at, 0.6, &ov)
                .ok_or(PlanError::StartBlocked {
                    floor: from.floor,
                    x: from.at.x,
                    y: from.at.y,
                })?;
        if !self.point_ok(tf, to.at, &ov) {
            return Err(PlanError::GoalBlocked {
                floor: to.floor,
                x: to.at.x,
                y: to.at.y,
            });
        }
        let finish = |mut legs: Vec<Leg>| {
            if start_pt != from.at {
                if let Some(Leg::Drive { waypoints, .. }) = legs.first_mut() {
                    waypoints.insert(0, from.at);
                }
            }
            self.assemble(legs)
        };
        if ff == tf && self.segment_ok(ff, start_pt, to.at, &ov) {
            return Ok(finish(vec![Leg::Drive {
                floor: from.floor,
                waypoints: vec![start_pt, to.at],
                length_m: 0.0,
            }]));
        }
        for (fi, shape, _) in ov.blockers.clone() {
            self.ring_nodes(fi, shape, &mut ov);
        }
        // A named location's stop point is a roadmap node already: no need to link it again.
        let existing = |fi: usize, p: Point, ov: &Overlay| {
            if !ov.blockers.is_empty() {
                return None;
            }
            self.locations.values().find_map(|&(k, _)| {
                let n = self.nodes[k as usize];
                (n.floor == fi && n.p == p).then_some(k)
            })
        };
        let s = match existing(ff, start_pt, &ov) {
            Some(k) => k,
            None => self.attach(ff, start_pt, &mut ov),
        };
        let g = match existing(tf, to.at, &ov) {
            Some(k) => k,
            None => self.attach(tf, to.at, &mut ov),
        };
        let found = match search {
            Search::Fast => {
                let mut open = Vec::new();
                self.pocket_chain(ff, start_pt, &mut open);
                self.pocket_chain(tf, to.at, &mut open);
                // Skipping pockets only ever loses a way in the rare map where a dead end's
                // door is the only gap the roadmap found: then the full search decides.
                self.astar(s, g, &ov, true, Some(&open))
                    .or_else(|| self.astar(s, g, &ov, true, None))
            }
            Search::Reference => self.astar(s, g, &ov, false, None),
        };
        match found {
            Some(ids) => {
                let legs = self.legs_from_nodes(&ids, &ov);
                Ok(finish(legs))
            }
            None if ff == tf => {
                // The roadmap may miss a narrow gap: the grid decides.
                let pts = self
                    .grid_astar(ff, start_pt, to.at, &ov)
                    .ok_or_else(no_path)?;
                let pts = self.smooth(ff, &pts, &ov);
                Ok(finish(vec![Leg::Drive {
                    floor: from.floor,
                    waypoints: pts,
                    length_m: 0.0,
                }]))
            }
            None => Err(no_path()),
        }
    }

    fn node(&self, id: u32, ov: &Overlay) -> Node {
        if id < ov.base {
            self.nodes[id as usize]
        } else {
            ov.nodes[(id - ov.base) as usize]
        }
    }

    fn point_ok(&self, fi: usize, p: Point, ov: &Overlay) -> bool {
        let need = self.config.required_clearance_m();
        self.floors[fi].grid.traversable(p)
            && ov
                .blockers
                .iter()
                .filter(|(bf, _, _)| *bf == fi)
                .all(|(_, s, _)| s.distance(p) >= need)
    }

    fn segment_ok(&self, fi: usize, a: Point, b: Point, ov: &Overlay) -> bool {
        self.blockers_clear(fi, a, b, ov) && self.floors[fi].grid.segment_free(a, b)
    }

    fn blockers_clear(&self, fi: usize, a: Point, b: Point, ov: &Overlay) -> bool {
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

    fn free_point_near(&self, fi: usize, p: Point, radius: f64, ov: &Overlay) -> Option<Point> {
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
    fn ring_nodes(&self, fi: usize, shape: &Shape, ov: &mut Overlay) {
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
    fn attach(&self, fi: usize, p: Point, ov: &mut Overlay) -> u32 {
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

    /// A* from `s` to `g` on the roadmap plus `ov`, on time. `across_floors`: the lower bound
    /// through elevator lobbies (else the reference search's); `open_pockets`: skip every
    /// pocket not listed (`None`: skip none).
    fn astar(
        &self,
        s: u32,
        g: u32,
        ov: &Overlay,
        across_floors: bool,
        open_pockets: Option<&[u32]>,
    ) -> Option<Vec<u32>> {
        let h = self.heuristic(self.node(g, ov), across_floors);
        // ALT bounds hold on the roadmap with the goal added; a blocker's ring nodes could make
        // a way the bounds do not know of, so they are left out then.
        let goal_row: Option<Vec<f64>> =
            (across_floors && ov.blockers.is_empty() && !self.landmarks.is_empty()).then(|| {
                if g < ov.base {
                    self.landmarks.row(g as usize).to_vec()
                } else {
                    let links = ov.adj.get(&g).map(Vec::as_slice).unwrap_or(&[]);
                    self.landmarks.row_via(
                        links
                            .iter()
                            .filter(|e| e.to < ov.base)
                            .map(|e| (e.to, e.time_s)),
                    )
                }
            });
        let bound = |k: u32, n: Node| {
            let lobby = h.at(n.floor, n.p);
            match &goal_row {
                Some(row) if k < ov.base => lobby.max(self.landmarks.bound(k as usize, row)),
                _ => lobby,
            }
        };
        let skipped = |v: u32| {
            open_pockets.is_some_and(|open| {
                v < ov.base && {
                    let p = self.node_pocket[v as usize];
                    p != NO_POCKET && !open.contains(&p)
                }
            })
        };
        let blocked_nodes: HashSet<u32> = if ov.blockers.is_empty() {
            HashSet::new()
        } else {
            (0..ov.base)
                .filter(|&k| {
                    let n = self.nodes[k as usize];
                    !self.point_ok(n.floor, n.p, ov)
                })
                .collect()
        };
        let total = ov.base as usize + ov.nodes.len();
        SCRATCH.with_borrow_mut(|sc| {
            sc.reset(total);
            let ns = self.node(s, ov);
            let hs = bound(s, ns);
            if !hs.is_finite() {
                return None;
            }
            sc.set(s, 0.0, u32::MAX);
            sc.heap.push(QueueItem {
                f: hs,
                g: 0.0,
                node: s,
            });
            while let Some(QueueItem { g: gu, node: u, .. }) = sc.heap.pop() {
                if gu > sc.best(u) {
                    continue;
                }
                if u == g {
                    let mut path = vec![g];
                    let mut k = g;
                    while k != s {
                        k = sc.prev(k);
                        path.push(k);
                    }
                    path.reverse();
                    return Some(path);
                }
                let nu = self.node(u, ov);
                let base_edges: &[Edge] = if u < ov.base {
                    &self.adj[u as usize]
                } else {
                    &[]
                };
                let extra = ov.adj.get(&u).map(Vec::as_slice).unwrap_or(&[]);
                for e in base_edges.iter().chain(extra) {
                    let v = e.to;
                    let ng = gu + e.time_s;
                    if ng >= sc.best(v) || skipped(v) || blocked_nodes.contains(&v) {
                        continue;
                    }
                    let nv = self.node(v, ov);
                    if e.ride.is_none()
                        && !ov.blockers.is_empty()
                        && u < ov.base
                        && v < ov.base
                        && !self.blockers_clear(nu.floor, nu.p, nv.p, ov)
                    {
                        continue;
                    }
                    let hv = bound(v, nv);
                    if !hv.is_finite() {
                        continue;
                    }
                    sc.set(v, ng, u);
                    sc.heap.push(QueueItem {
                        f: ng + hv,
                        g: ng,
                        node: v,
                    });
                }
            }
            None
        })
    }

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
    fn grid_astar(&self, fi: usize, a: Point, b: Point, ov: &Overlay) -> Option<Vec<Point>> {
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
        let c = grid.cell_m;
        let diag = c * std::f64::consts::SQRT_2;
        while let Some(QueueItem { g, node, .. }) = heap.pop() {
            let k = node as usize;
            if g > best[k] {
                continue;
            }
            if k == gk {
                let mut out = vec![b];
                let mut m = prev[k];
                while m != usize::MAX && m != sk {
                    out.push(grid.center(m % nx, m / nx));
                    m = prev[m];
                }
                out.push(a);
                out.reverse();
                return Some(out);
            }
            let (i, j) = ((k % nx) as i64, (k / nx) as i64);
            for (di, dj) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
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
    fn smooth(&self, fi: usize, pts: &[Point], ov: &Overlay) -> Vec<Point> {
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
    fn shortcut(&self, fi: usize, pts: &[Point], ov: &Overlay) -> Vec<Point> {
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

    fn legs_from_nodes(&self, ids: &[u32], ov: &Overlay) -> Vec<Leg> {
        let mut legs = Vec::new();
        let mut current: Vec<Point> = Vec::new();
        let mut current_floor = self.node(ids[0], ov).floor;
        for w in 0..ids.len() {
            let n = self.node(ids[w], ov);
            if w > 0 {
                let prev = ids[w - 1];
                let ride = self.edge_between(prev, ids[w], ov).and_then(|e| e.ride);
                if let Some(ei) = ride {
                    let pts = std::mem::take(&mut current);
                    legs.push(self.drive_leg(current_floor, &pts, ov));
                    let from_floor = self.floors[current_floor].level;
                    let to_floor = self.floors[n.floor].level;
                    let e = self.edge_between(prev, ids[w], ov).expect("edge exists");
                    legs.push(Leg::Ride {
                        elevator: self.elevator_names[ei as usize].clone(),
                        from_floor,
                        to_floor,
                        time_s: e.time_s,
                    });
                    current_floor = n.floor;
                }
            }
            current.push(n.p);
        }
        legs.push(self.drive_leg(current_floor, &current, ov));
        legs
    }

    fn drive_leg(&self, fi: usize, pts: &[Point], ov: &Overlay) -> Leg {
        Leg::Drive {
            floor: self.floors[fi].level,
            waypoints: self.smooth(fi, pts, ov),
            length_m: 0.0,
        }
    }

    fn edge_between(&self, u: u32, v: u32, ov: &Overlay) -> Option<Edge> {
        let base: &[Edge] = if u < ov.base {
            &self.adj[u as usize]
        } else {
            &[]
        };
        let extra = ov.adj.get(&u).map(Vec::as_slice).unwrap_or(&[]);
        base.iter().chain(extra).find(|e| e.to == v).copied()
    }

    /// Fills in leg lengths and totals.
    fn assemble(&self, mut legs: Vec<Leg>) -> Path {
        let mut length_m = 0.0;
        let mut ride_s = 0.0;
        for leg in &mut legs {
            match leg {
                Leg::Drive {
                    waypoints,
                    length_m: l,
                    ..
                } => {
                    waypoints.dedup();
                    *l = polyline_length(waypoints);
                    length_m += *l;
                }
                Leg::Ride { time_s, .. } => ride_s += *time_s,
            }
        }
        Path {
            legs,
            length_m,
            travel_time_s: length_m / self.config.speed_m_s + ride_s,
        }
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

/// Length of a polyline, metres.
pub fn polyline_length(pts: &[Point]) -> f64 {
    pts.windows(2).map(|w| w[0].dist(w[1])).sum()
}

fn named_obstacles(b: &Building, f: &Floor, robot_height_m: f64) -> Vec<NamedObstacle> {
    let mut out: Vec<NamedObstacle> = f
        .walls
        .iter()
        .enumerate()
        .map(|(i, w)| NamedObstacle {
            name: format!("wall #{}", i + 1),
            shape: Shape::Segment { a: w.a, b: w.b },
        })
        .collect();
    for fu in &f.furniture {
        for p in &fu.parts {
            if p.band.overlaps(0.0, robot_height_m) {
                out.push(NamedObstacle {
                    name: format!("furniture {:?} ({})", fu.id, p.name),
                    shape: p.shape.clone(),
                });
            }
        }
    }
    for e in &b.elevators {
        if e.stops.iter().any(|s| s.floor == f.level) {
            out.push(NamedObstacle {
                name: format!("elevator {:?} shaft", e.name),
                shape: Shape::Rect(e.shaft),
            });
        }
    }
    out
}
