//! The planner's view of a building, [`NavMap`]: a grid and roadmap per floor, elevators
//! between them, and the index the fast search uses. This file holds the map and what can be
//! asked of it directly: its floors and places, clearance at a point, what is reachable.

use std::collections::{HashMap, HashSet};

use super::config::PlannerConfig;
use super::obstacles::FloorNav;
use super::path::{Blocker, Place, PlanError};
use crate::geometry::{Point, Rect};
use crate::graph::{Edge, Node};
use crate::grid::{FloorGrid, NO_COMPONENT};
use crate::search::{Landmarks, LobbyLink, Pocket};

/// The planner's view of a building: a grid and roadmap per floor, elevators between them.
#[derive(Debug, Clone)]
pub struct NavMap {
    pub(crate) config: PlannerConfig,
    pub(crate) floors: Vec<FloorNav>,
    pub(crate) nodes: Vec<Node>,
    pub(crate) adj: Vec<Vec<Edge>>,
    pub(crate) elevator_names: Vec<String>,
    /// Location name → (node, floor level).
    pub(crate) locations: HashMap<String, (u32, i32)>,
    /// Location names in building order.
    pub(crate) location_names: Vec<String>,
    /// The roadmap nodes of each floor (contiguous, in floor order).
    pub(crate) floor_nodes: Vec<std::ops::Range<usize>>,
    /// Dead-end rooms (see [`crate::search`]), each floor's smallest first.
    pub(crate) pockets: Vec<Pocket>,
    /// The innermost pocket of each node, or [`NO_POCKET`].
    pub(crate) node_pocket: Vec<u32>,
    /// The elevator lobbies, for the search's lower bound across floors.
    pub(crate) lobbies: Vec<LobbyLink>,
    /// ALT lower bounds (see [`crate::search`]).
    pub(crate) landmarks: Landmarks,
    /// The roadmap is the file's hand-made navigation graph: node ids → nodes.
    pub(crate) hand_made: Option<HashMap<String, u32>>,
}

/// The places reachable from some start (see [`NavMap::reachable_from`]).
#[derive(Debug, Clone)]
pub struct Reach<'a> {
    pub(crate) nav: &'a NavMap,
    pub(crate) components: HashSet<(usize, u32)>,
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

impl NavMap {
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
}
