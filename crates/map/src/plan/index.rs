//! The fast search's index, built once per map: elevator lobbies with their rides (for the
//! bound across floors), the dead-end pockets of every floor with each node's pocket, and the
//! ALT landmarks.

use super::navmap::NavMap;
#[cfg(test)]
use super::path::PlanError;
use crate::geometry::Point;
use crate::graph::Node;
use crate::grid::FloorGrid;
use crate::model::Building;
use crate::search::{
    find_pockets, link_parents, pocket_at, Heuristic, Landmarks, LobbyLink, NO_POCKET,
};

/// How many ALT landmarks the search keeps (each one costs a Dijkstra over the building when
/// the map is built and 8 bytes per node).
const LANDMARKS: usize = 12;

impl NavMap {
    /// The search's structures: elevator lobbies with their rides, and the pockets (dead-end
    /// rooms) of every floor with each node's pocket.
    pub(super) fn index_for_search(&mut self, b: &Building) {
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
    pub(super) fn heuristic(&self, goal: Node, across_floors: bool) -> Heuristic {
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
    pub(super) fn pocket_chain(&self, fi: usize, p: Point, out: &mut Vec<u32>) {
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
            include_str!("../../tests/fixtures/two_floors.toml"),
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
        let text = include_str!("../../tests/fixtures/two_floors.toml")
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
