//! The structure stage over the whole building: the format version, the floors (each checked
//! by `floor`), the elevators and their stops, the rooms doors name, at least one dock, and
//! the hand-made navigation graph.

use std::collections::{HashMap, HashSet};

use super::checker::{all_finite, rect_of, Checker};
use crate::file::{BuildingFile, ElevatorFile, FORMAT_VERSION};
use crate::model::{Building, Elevator, ElevatorStop, Floor, LocationKind};

impl Checker {
    pub(super) fn structure(&mut self, raw: &BuildingFile) -> Building {
        if raw.format != FORMAT_VERSION {
            self.err(
                None,
                "format",
                format!(
                    "format version {} is not supported (this reader knows {FORMAT_VERSION})",
                    raw.format
                ),
            );
        }
        if raw.floors.is_empty() {
            self.err(None, "floors", "the building has no floors");
        }
        let mut levels = HashSet::new();
        let mut names: HashMap<String, i32> = HashMap::new();
        let mut floors = Vec::new();
        for f in &raw.floors {
            if !levels.insert(f.level) {
                self.err(Some(f.level), "floor", "another floor has the same level");
            }
            floors.push(self.floor(f, &mut names));
        }
        floors.sort_by_key(|f: &Floor| f.level);
        let mut elevators = Vec::new();
        let mut elevator_names = HashSet::new();
        for e in &raw.elevators {
            elevators.push(self.elevator(e, &mut elevator_names, &levels, &names));
        }
        self.door_rooms(&floors, &names);
        if !floors
            .iter()
            .any(|f| f.locations.iter().any(|l| l.kind == LocationKind::Dock))
        {
            self.err(
                None,
                "docks",
                "the building has no location of kind \"dock\" (the robots' home)",
            );
        }
        let navigation = raw
            .navigation
            .as_ref()
            .map(|n| self.navigation(n, &levels, &names));
        Building {
            name: raw.name.clone(),
            floors,
            elevators,
            navigation,
        }
    }

    /// One elevator: a unique name, a shaft with area, sane times, and its stops.
    fn elevator(
        &mut self,
        e: &ElevatorFile,
        elevator_names: &mut HashSet<String>,
        levels: &HashSet<i32>,
        names: &HashMap<String, i32>,
    ) -> Elevator {
        let item = format!("elevator {:?}", e.name);
        if e.name.trim().is_empty() {
            self.err(None, &item, "elevator has no name");
        }
        if !elevator_names.insert(e.name.clone()) {
            self.err(None, &item, "another elevator has the same name");
        }
        if !all_finite(&e.shaft) {
            self.err(None, &item, "shaft has a non-finite coordinate");
        }
        let shaft = rect_of(&e.shaft);
        if shaft.width() <= 0.0 || shaft.height() <= 0.0 {
            self.err(None, &item, "shaft rectangle has no area");
        }
        if !(e.wait_s.is_finite() && e.wait_s >= 0.0) {
            self.err(
                None,
                &item,
                format!("wait_s must be a finite number ≥ 0, got {}", e.wait_s),
            );
        }
        if !(e.ride_s_per_floor.is_finite() && e.ride_s_per_floor > 0.0) {
            self.err(
                None,
                &item,
                format!(
                    "ride_s_per_floor must be a finite number > 0, got {}",
                    e.ride_s_per_floor
                ),
            );
        }
        self.elevator_stops(e, &item, levels, names);
        Elevator {
            name: e.name.clone(),
            shaft,
            wait_s: e.wait_s,
            ride_s_per_floor: e.ride_s_per_floor,
            stops: e
                .stops
                .iter()
                .map(|s| ElevatorStop {
                    floor: s.floor,
                    lobby: s.lobby.clone(),
                })
                .collect(),
        }
    }

    /// At least two stops, each on an existing floor (one per floor), at a lobby location on
    /// that floor.
    fn elevator_stops(
        &mut self,
        e: &ElevatorFile,
        item: &str,
        levels: &HashSet<i32>,
        names: &HashMap<String, i32>,
    ) {
        if e.stops.len() < 2 {
            self.err(
                None,
                item,
                format!("an elevator needs at least 2 stops, has {}", e.stops.len()),
            );
        }
        let mut stop_floors = HashSet::new();
        for s in &e.stops {
            if !levels.contains(&s.floor) {
                self.err(
                    None,
                    item,
                    format!("stop on floor {} which does not exist", s.floor),
                );
                continue;
            }
            if !stop_floors.insert(s.floor) {
                self.err(
                    Some(s.floor),
                    item,
                    "two stops on the same floor".to_string(),
                );
            }
            match names.get(&s.lobby) {
                None => self.err(
                    Some(s.floor),
                    item,
                    format!("lobby {:?} is not a location", s.lobby),
                ),
                Some(&lf) if lf != s.floor => self.err(
                    Some(s.floor),
                    item,
                    format!(
                        "lobby {:?} is on floor {lf}, not on floor {}",
                        s.lobby, s.floor
                    ),
                ),
                Some(_) => {}
            }
        }
    }

    /// Door rooms refer to locations anywhere in the building's name space.
    fn door_rooms(&mut self, floors: &[Floor], names: &HashMap<String, i32>) {
        for f in floors {
            for d in &f.doors {
                if let Some(room) = &d.room {
                    if f.location(room).is_none() {
                        let msg = match names.get(room) {
                            Some(other) => format!("room {room:?} is on floor {other}"),
                            None => format!("room {room:?} is not a location"),
                        };
                        self.err(Some(f.level), format!("door {:?}", d.name), msg);
                    }
                }
            }
        }
    }
}
