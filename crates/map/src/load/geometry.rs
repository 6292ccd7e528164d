//! The geometry stage, run when the structure is sound: on the planner's free-space grid,
//! every stop pose (and hand-made graph node) keeps the robot's clearance, every graph edge is
//! driveable, every location is reachable from the first dock; and warnings for lobbies of
//! another kind and doors too narrow to pass.

use super::checker::Checker;
use super::problem::count_errors;
use crate::geometry::Point;
use crate::model::{Building, LocationKind, NavGraph};
use crate::plan::{NavMap, PlannerConfig};

impl Checker {
    pub(super) fn geometry(&mut self, b: &Building, config: &PlannerConfig) {
        let nav = NavMap::build_unindexed(b, config);
        for l in b.locations() {
            let item = format!("location {:?}", l.name);
            self.clearance(&nav, config, l.floor, item, l.pose.point(), "stop pose");
        }
        if let Some(g) = &b.navigation {
            self.navigation_geometry(b, g, &nav, config);
        }
        if count_errors(&self.problems) > 0 {
            return;
        }
        self.reachable_from_dock(b, &nav);
        self.lobby_kinds(b);
        self.door_widths(b, config);
    }

    /// A point the robot must stand on (`what`: "stop pose", "node") is at least a robot
    /// radius from every obstacle, and as far as the planner needs.
    fn clearance(
        &mut self,
        nav: &NavMap,
        config: &PlannerConfig,
        floor: i32,
        item: String,
        p: Point,
        what: &str,
    ) {
        let need = config.required_clearance_m();
        let exact = nav.exact_clearance_m(floor, p);
        if exact < config.robot_radius_m {
            let near = nav
                .nearest_obstacle_name(floor, p)
                .unwrap_or_else(|| "an obstacle".into());
            self.err(
                Some(floor),
                item,
                format!(
                    "the {what} ({:.2}, {:.2}) is inside or too close to {near}: {exact:.2} m from it, the robot's radius is {:.2} m",
                    p.x, p.y, config.robot_radius_m
                ),
            );
        } else if !nav.is_traversable(floor, p) {
            self.err(
                Some(floor),
                item,
                format!(
                    "the {what} ({:.2}, {:.2}) has {exact:.2} m clearance; the planner needs {need:.2} m (robot radius + margin)",
                    p.x, p.y
                ),
            );
        }
    }

    fn reachable_from_dock(&mut self, b: &Building, nav: &NavMap) {
        let Some(dock) = b.docks().next() else {
            return;
        };
        let reach = nav.reachable_from(dock.floor, dock.pose.point());
        for l in b.locations() {
            if !reach.contains(l.floor, l.pose.point()) {
                self.err(
                    Some(l.floor),
                    format!("location {:?}", l.name),
                    format!(
                        "no driveable path reaches it from the dock {:?} (floor {})",
                        dock.name, dock.floor
                    ),
                );
            }
        }
    }

    fn lobby_kinds(&mut self, b: &Building) {
        for e in &b.elevators {
            for s in &e.stops {
                if let Some(l) = b.location(&s.lobby) {
                    if l.kind != LocationKind::ElevatorLobby {
                        self.warn(
                            Some(s.floor),
                            format!("elevator {:?}", e.name),
                            format!("lobby {:?} is of kind {:?}", s.lobby, l.kind.as_str()),
                        );
                    }
                }
            }
        }
    }

    fn door_widths(&mut self, b: &Building, config: &PlannerConfig) {
        let need = config.required_clearance_m();
        for f in &b.floors {
            for d in &f.doors {
                if d.width_m() < 2.0 * need {
                    self.warn(
                        Some(f.level),
                        format!("door {:?}", d.name),
                        format!(
                            "the opening is {:.2} m wide; the robot needs {:.2} m to pass",
                            d.width_m(),
                            2.0 * need
                        ),
                    );
                }
            }
        }
    }

    /// The navigation graph on the floors: nodes clear of obstacles, edges driveable with the
    /// planner's clearance, every location connected to the first dock.
    fn navigation_geometry(
        &mut self,
        b: &Building,
        g: &NavGraph,
        nav: &NavMap,
        config: &PlannerConfig,
    ) {
        for n in &g.nodes {
            let item = self
                .node_items
                .get(&n.id)
                .cloned()
                .unwrap_or_else(|| format!("navigation node {:?}", n.id));
            self.clearance(nav, config, n.floor, item, n.at, "node");
        }
        self.nav_edges_driveable(b, g, nav);
        if count_errors(&self.problems) > 0 {
            return;
        }
        self.nav_graph_connected(b, g, nav);
    }

    /// Each edge's straight drive keeps the grid's guaranteed clearance.
    fn nav_edges_driveable(&mut self, b: &Building, g: &NavGraph, nav: &NavMap) {
        let at = |name: &str| {
            g.nodes
                .iter()
                .find(|n| n.id == name)
                .map(|n| n.at)
                .or_else(|| b.location(name).map(|l| l.pose.point()))
        };
        for (e, item) in g.edges.iter().zip(self.edge_items.clone()) {
            let (Some(pa), Some(pb)) = (at(&e.a), at(&e.b)) else {
                continue;
            };
            let Some(grid) = nav.grid(e.floor) else {
                continue;
            };
            if grid.segment_free(pa, pb) {
                continue;
            }
            let (c, what) = nav
                .nearest_obstacle_to_segment(e.floor, pa, pb)
                .unwrap_or((0.0, "an obstacle".into()));
            let how = if c < 1e-9 {
                "goes through"
            } else {
                "passes too close to"
            };
            self.err(
                Some(e.floor),
                item,
                format!(
                    "the straight drive from {:?} to {:?} {how} {what} ({c:.2} m from it); edges must keep {:.2} m",
                    e.a,
                    e.b,
                    grid.guaranteed_clearance_m()
                ),
            );
        }
    }

    /// Every location (an error) and every node (a warning) joined to the first dock by the
    /// graph's edges and the elevators.
    fn nav_graph_connected(&mut self, b: &Building, g: &NavGraph, nav: &NavMap) {
        let Some(dock) = b.docks().next() else {
            return;
        };
        let reached = nav.roadmap_reach(&dock.name);
        for l in b.locations() {
            if !nav.roadmap_node(&l.name).is_some_and(|k| reached[k]) {
                self.err(
                    Some(l.floor),
                    format!("location {:?}", l.name),
                    format!(
                        "not connected to the navigation graph: no chain of edges (and elevators) joins it to the dock {:?}",
                        dock.name
                    ),
                );
            }
        }
        for n in &g.nodes {
            if !nav.roadmap_node(&n.id).is_some_and(|k| reached[k]) {
                let item = self.node_items.get(&n.id).cloned().unwrap_or_default();
                self.warn(
                    Some(n.floor),
                    item,
                    format!("no chain of edges joins it to the dock {:?}", dock.name),
                );
            }
        }
    }
}
