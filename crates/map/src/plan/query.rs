//! One query: from a start and a goal (and blockers) to a [`Path`]: the start moved to free
//! space, a straight drive when in sight, else A* on the roadmap with the query's overlay, the
//! grid when the roadmap finds nothing on one floor; then the nodes cut into legs.

use std::collections::HashMap;

use super::navmap::NavMap;
use super::overlay::Overlay;
use super::path::{polyline_length, Blocker, Leg, Path, Place, PlanError};
use crate::geometry::Point;
use crate::graph::Edge;
use crate::search::Search;

impl NavMap {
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
        let mut ov = self.overlay_for(blockers);
        let start_pt = self.free_start(ff, from, &ov)?;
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
        let ends = [(ff, start_pt), (tf, to.at)];
        match self.roadmap_route(ends, &mut ov, search) {
            Some(ids) => Ok(finish(self.legs_from_nodes(&ids, &ov))),
            None if ff == tf => {
                // The roadmap may miss a narrow gap: the grid decides.
                let pts = self
                    .grid_astar(ff, start_pt, to.at, &ov)
                    .ok_or_else(|| no_path(from, to))?;
                let pts = self.smooth(ff, &pts, &ov);
                Ok(finish(vec![Leg::Drive {
                    floor: from.floor,
                    waypoints: pts,
                    length_m: 0.0,
                }]))
            }
            None => Err(no_path(from, to)),
        }
    }

    /// The query's overlay: the blockers on floors of the map, no extra nodes yet.
    fn overlay_for<'a>(&self, blockers: &'a [Blocker]) -> Overlay<'a> {
        Overlay {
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
        }
    }

    /// Where the drive starts: the robot may be slightly too close to something (it got
    /// pushed, it is docking); it then first drives to the nearest cell with full clearance.
    fn free_start(&self, ff: usize, from: Place, ov: &Overlay) -> Result<Point, PlanError> {
        self.free_point_near(ff, from.at, 0.6, ov)
            .ok_or(PlanError::StartBlocked {
                floor: from.floor,
                x: from.at.x,
                y: from.at.y,
            })
    }

    /// The roadmap nodes of a quickest way between `ends` (floor index, point): ring nodes
    /// round the blockers, the ends linked in, then A* (the fast search falls back to the
    /// full one when skipping pockets found nothing).
    fn roadmap_route(
        &self,
        ends: [(usize, Point); 2],
        ov: &mut Overlay,
        search: Search,
    ) -> Option<Vec<u32>> {
        let [(ff, start_pt), (tf, goal_pt)] = ends;
        for (fi, shape, _) in ov.blockers.clone() {
            self.ring_nodes(fi, shape, ov);
        }
        let s = self.end_node(ff, start_pt, ov);
        let g = self.end_node(tf, goal_pt, ov);
        match search {
            Search::Fast => {
                let mut open = Vec::new();
                self.pocket_chain(ff, start_pt, &mut open);
                self.pocket_chain(tf, goal_pt, &mut open);
                // Skipping pockets only ever loses a way in the rare map where a dead end's
                // door is the only gap the roadmap found: then the full search decides.
                self.astar(s, g, ov, true, Some(&open))
                    .or_else(|| self.astar(s, g, ov, true, None))
            }
            Search::Reference => self.astar(s, g, ov, false, None),
        }
    }

    /// The node for an end of a query: a named location's stop point is a roadmap node
    /// already (when no blocker may cut its links), anything else is attached to the overlay.
    fn end_node(&self, fi: usize, p: Point, ov: &mut Overlay) -> u32 {
        let existing = if ov.blockers.is_empty() {
            self.locations.values().find_map(|&(k, _)| {
                let n = self.nodes[k as usize];
                (n.floor == fi && n.p == p).then_some(k)
            })
        } else {
            None
        };
        match existing {
            Some(k) => k,
            None => self.attach(fi, p, ov),
        }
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

fn no_path(from: Place, to: Place) -> PlanError {
    PlanError::NoPath {
        from_floor: from.floor,
        from_x: from.at.x,
        from_y: from.at.y,
        to_floor: to.floor,
        to_x: to.at.x,
        to_y: to.at.y,
    }
}
