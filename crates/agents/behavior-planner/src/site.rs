//! What the planner needs to know about the building: which floor each named place is on and
//! which elevators join which floors (with the lobby to wait in and where to stand in the car).
//!
//! Kept this small on purpose: the planner reasons about floors and lobbies, navigation about
//! geometry. [`Site::from_building`] fills it from the map.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use umr_msgs::Pose;

/// A floor an elevator serves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ElevatorStop {
    pub floor: i32,
    /// The location where a robot waits for the car on this floor.
    pub lobby: String,
    /// Where the robot stands inside the car on this floor (map frame). `None` when the car
    /// is a closed box to navigation (the building map's elevators, and the sim's: the sim
    /// moves a robot standing at the lobby), so "navigate into the elevator" means driving
    /// up to its door at the lobby.
    #[serde(default)]
    pub car: Option<Pose>,
}

/// An elevator and the floors it serves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SiteElevator {
    pub name: String,
    pub stops: Vec<ElevatorStop>,
}

impl SiteElevator {
    pub fn stop(&self, floor: i32) -> Option<&ElevatorStop> {
        self.stops.iter().find(|s| s.floor == floor)
    }
}

/// Places and elevators, by name.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Site {
    /// Location name → floor level.
    pub places: BTreeMap<String, i32>,
    pub elevators: Vec<SiteElevator>,
}

/// One elevator ride of a route between floors.
#[derive(Debug, Clone, PartialEq)]
pub struct Ride<'a> {
    pub elevator: &'a str,
    pub from: &'a ElevatorStop,
    pub to: &'a ElevatorStop,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SiteError {
    #[error("unknown location `{0}`: it is not on the building map")]
    UnknownPlace(String),
    #[error("no elevator joins floor {from} and floor {to}")]
    NoElevator { from: i32, to: i32 },
    #[error(
        "elevator `{elevator}`: lobby `{lobby}` of floor {floor} is not a location of the map"
    )]
    BadLobby {
        elevator: String,
        lobby: String,
        floor: i32,
    },
}

impl Site {
    /// The places and elevators of a building map.
    pub fn from_building(building: &umr_map::Building) -> Self {
        let mut site = Site::default();
        for l in building.locations() {
            site.places.insert(l.name.clone(), l.floor);
        }
        for e in &building.elevators {
            site = site.with_elevator(SiteElevator {
                name: e.name.clone(),
                stops: e
                    .stops
                    .iter()
                    .map(|s| ElevatorStop {
                        floor: s.floor,
                        lobby: s.lobby.clone(),
                        car: None,
                    })
                    .collect(),
            });
        }
        site
    }

    /// Adds (or moves) a named place.
    pub fn with_place(mut self, name: &str, floor: i32) -> Self {
        self.places.insert(name.to_string(), floor);
        self
    }

    /// Adds an elevator; its lobbies become places too.
    pub fn with_elevator(mut self, elevator: SiteElevator) -> Self {
        for s in &elevator.stops {
            self.places.insert(s.lobby.clone(), s.floor);
        }
        self.elevators.push(elevator);
        self
    }

    /// The floor `place` is on.
    pub fn floor_of(&self, place: &str) -> Result<i32, SiteError> {
        self.places
            .get(place)
            .copied()
            .ok_or_else(|| SiteError::UnknownPlace(place.to_string()))
    }

    /// The ride from floor `from` to floor `to`: the first elevator (in map order) serving both.
    /// Routes needing two elevators are not supported.
    pub fn ride(&self, from: i32, to: i32) -> Result<Ride<'_>, SiteError> {
        self.elevators
            .iter()
            .find_map(|e| {
                Some(Ride {
                    elevator: &e.name,
                    from: e.stop(from)?,
                    to: e.stop(to)?,
                })
            })
            .ok_or(SiteError::NoElevator { from, to })
    }

    /// Checks that every elevator lobby is a known place.
    pub fn check(&self) -> Result<(), SiteError> {
        for e in &self.elevators {
            for s in &e.stops {
                if self.places.get(&s.lobby) != Some(&s.floor) {
                    return Err(SiteError::BadLobby {
                        elevator: e.name.clone(),
                        lobby: s.lobby.clone(),
                        floor: s.floor,
                    });
                }
            }
        }
        Ok(())
    }
}

/// The site the planner's unit tests use: floors 7 and 5 joined by elevator A (lobbies
/// `lobby-A-7`, `lobby-A-5`, the car at (10, 2)), offices 7705, 7005, 7412 and 5101, the dock
/// `dock-7`.
#[cfg(test)]
pub(crate) fn fixture() -> Site {
    Site::default()
        .with_place("7705", 7)
        .with_place("7005", 7)
        .with_place("7412", 7)
        .with_place("dock-7", 7)
        .with_place("5101", 5)
        .with_elevator(SiteElevator {
            name: "A".into(),
            stops: [7, 5]
                .into_iter()
                .map(|floor| ElevatorStop {
                    floor,
                    lobby: format!("lobby-A-{floor}"),
                    car: Some(Pose {
                        x: 10.0,
                        y: 2.0,
                        theta: 0.0,
                    }),
                })
                .collect(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floors_and_rides() {
        let site = fixture();
        assert_eq!(site.floor_of("5101"), Ok(5));
        assert_eq!(site.floor_of("lobby-A-7"), Ok(7));
        assert!(matches!(site.floor_of("9999"), Err(SiteError::UnknownPlace(p)) if p == "9999"));
        let ride = site.ride(7, 5).unwrap();
        assert_eq!(ride.elevator, "A");
        assert_eq!(ride.from.lobby, "lobby-A-7");
        assert_eq!(ride.to.lobby, "lobby-A-5");
        assert_eq!(
            site.ride(7, 3),
            Err(SiteError::NoElevator { from: 7, to: 3 })
        );
        site.check().unwrap();
        let mut bad = site.clone();
        bad.places.remove("lobby-A-5");
        assert!(matches!(bad.check(), Err(SiteError::BadLobby { .. })));
    }

    #[test]
    fn the_office_map_fills_the_site() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../maps/office.toml");
        let building = umr_map::load(path).unwrap();
        let site = Site::from_building(&building);
        site.check().unwrap();
        assert_eq!(site.floor_of("7705"), Ok(7));
        assert_eq!(site.floor_of("dock-1"), Ok(7));
        let ride = site.ride(7, 6).unwrap();
        assert_eq!(ride.elevator, "A");
        assert_eq!(ride.from.lobby, "elevator-A-7");
        assert_eq!(ride.to.lobby, "elevator-A-6");
        assert_eq!(ride.from.car, None);
    }
}
