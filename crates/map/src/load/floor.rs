//! The structure stage on one floor: walls of some length, doors with an opening no wall
//! crosses, locations with unique printable names and finite poses, furniture with unique ids.

use std::collections::{HashMap, HashSet};

use super::checker::{all_finite, pt, rect_of, Checker};
use crate::file::{DoorFile, FloorFile, FurnitureFile, LocationFile};
use crate::geometry::{segment_segment_distance, Point, Pose};
use crate::model::{Door, Floor, Furniture, Location, Wall};

impl Checker {
    pub(super) fn floor(&mut self, f: &FloorFile, names: &mut HashMap<String, i32>) -> Floor {
        let lv = Some(f.level);
        let walls = self.walls(lv, &f.walls);
        let doors = self.doors(lv, &f.doors, &walls);
        let mut locations = Vec::new();
        for l in &f.locations {
            if let Some(loc) = self.location(f.level, l, names) {
                locations.push(loc);
            }
        }
        let furniture = self.floor_furniture(lv, &f.furniture);
        Floor {
            level: f.level,
            name: f
                .name
                .clone()
                .unwrap_or_else(|| format!("Floor {}", f.level)),
            walls,
            doors,
            locations,
            furniture,
        }
    }

    fn walls(&mut self, lv: Option<i32>, raw: &[[f64; 4]]) -> Vec<Wall> {
        let mut walls = Vec::new();
        for (i, w) in raw.iter().enumerate() {
            let item = format!("wall #{} {:?}", i + 1, w);
            if !all_finite(w) {
                self.err(lv, item, "non-finite coordinate");
                continue;
            }
            let a = Point::new(w[0], w[1]);
            let b = Point::new(w[2], w[3]);
            if a.dist(b) < 1e-6 {
                self.err(lv, item, "wall has zero length");
                continue;
            }
            walls.push(Wall { a, b });
        }
        walls
    }

    fn doors(&mut self, lv: Option<i32>, raw: &[DoorFile], walls: &[Wall]) -> Vec<Door> {
        let mut doors = Vec::new();
        let mut door_names = HashSet::new();
        for d in raw {
            let item = format!("door {:?}", d.name);
            if !door_names.insert(d.name.clone()) {
                self.err(lv, &item, "another door on this floor has the same name");
            }
            if !all_finite(&d.from) || !all_finite(&d.to) {
                self.err(lv, &item, "non-finite coordinate");
                continue;
            }
            let door = Door {
                name: d.name.clone(),
                a: pt(&d.from),
                b: pt(&d.to),
                room: d.room.clone(),
            };
            if door.width_m() < 1e-6 {
                self.err(lv, &item, "door has zero width");
                continue;
            }
            for (i, w) in walls.iter().enumerate() {
                // A wall crossing the opening's inner part closes the door. Jambs touching the
                // door's ends are fine, hence the shrunken opening.
                let a = door.a.lerp(door.b, 0.02);
                let b = door.a.lerp(door.b, 0.98);
                if segment_segment_distance(a, b, w.a, w.b) < 1e-6 {
                    self.err(
                        lv,
                        &item,
                        format!("wall #{} crosses the door opening", i + 1),
                    );
                }
            }
            doors.push(door);
        }
        doors
    }

    /// One location on floor `level`; its name joins `names` (the building's name space)
    /// unless taken. None if its pose is not finite.
    fn location(
        &mut self,
        level: i32,
        l: &LocationFile,
        names: &mut HashMap<String, i32>,
    ) -> Option<Location> {
        let lv = Some(level);
        let item = format!("location {:?}", l.name);
        if l.name.trim().is_empty() || l.name.chars().any(char::is_control) {
            self.err(lv, &item, "a location needs a printable, non-empty name");
        }
        if let Some(other) = names.get(&l.name) {
            let msg = if *other == level {
                "another location on this floor has the same name".to_string()
            } else {
                format!("a location on floor {other} has the same name")
            };
            self.err(lv, &item, msg);
        } else {
            names.insert(l.name.clone(), level);
        }
        if !(l.x.is_finite() && l.y.is_finite() && l.theta.is_finite()) {
            self.err(lv, &item, "stop pose has a non-finite number");
            return None;
        }
        let area = match &l.area {
            Some(a) if !all_finite(a) => {
                self.err(lv, &item, "area has a non-finite coordinate");
                None
            }
            Some(a) => {
                let r = rect_of(a);
                if r.width() <= 0.0 || r.height() <= 0.0 {
                    self.err(lv, &item, "area rectangle has no area");
                } else if !r.contains(Point::new(l.x, l.y)) {
                    self.warn(lv, &item, "the stop pose lies outside the location's area");
                }
                Some(r)
            }
            None => None,
        };
        Some(Location {
            name: l.name.clone(),
            kind: l.kind,
            floor: level,
            pose: Pose::new(l.x, l.y, l.theta),
            area,
        })
    }

    fn floor_furniture(&mut self, lv: Option<i32>, raw: &[FurnitureFile]) -> Vec<Furniture> {
        let mut furniture = Vec::new();
        let mut ids = HashSet::new();
        for fu in raw {
            let item = format!("furniture {:?}", fu.id);
            if !ids.insert(fu.id.clone()) {
                self.err(
                    lv,
                    &item,
                    "another piece of furniture on this floor has the same id",
                );
            }
            if let Some(parsed) = self.furniture(lv, &item, fu) {
                furniture.push(parsed);
            }
        }
        furniture
    }
}
