//! The simulator's own control surface: scenario commands (obstacles, people, doors, the
//! real-time factor) sent to the `umr/sim/control` queryable, its reply, and the counters it
//! publishes on `umr/sim/stats`. Elevator rides and the battery use [`crate::ElevatorRide`]
//! and [`crate::BatteryState`] on the robot's own keys.

use serde::{Deserialize, Serialize};

use crate::{finite, keys::valid_id, SimTime, Validate};

/// The footprint of an obstacle a scenario places (a trolley, a box), map frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum ObstacleShape {
    Disc {
        x: f64,
        y: f64,
        radius: f64,
    },
    /// A rectangle of half-sizes `half_x` × `half_y`, turned by `theta` about its centre.
    Box {
        x: f64,
        y: f64,
        half_x: f64,
        half_y: f64,
        #[serde(default)]
        theta: f64,
    },
}

impl Validate for ObstacleShape {
    fn validate(&self) -> Result<(), String> {
        let (x, y, sizes) = match *self {
            ObstacleShape::Disc { x, y, radius } => {
                (x, y, [("radius", radius), ("radius", radius)])
            }
            ObstacleShape::Box {
                x,
                y,
                half_x,
                half_y,
                theta,
            } => {
                finite("theta", theta)?;
                (x, y, [("half_x", half_x), ("half_y", half_y)])
            }
        };
        finite("x", x)?;
        finite("y", y)?;
        for (what, v) in sizes {
            finite(what, v)?;
            if !(0.01..=20.0).contains(&v) {
                return Err(format!("{what} must be within 0.01..=20 m, got {v}"));
            }
        }
        Ok(())
    }
}

/// A point of a person's walk, and how long they stand there once they reach it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WalkPoint {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub pause_s: f64,
}

/// Body of a `get` on `umr/sim/control`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum SimCommand {
    /// Put an obstacle on a floor (it blocks robots, people and sensors up to `height_m`).
    PlaceObstacle {
        id: String,
        floor: i32,
        #[serde(flatten)]
        shape: ObstacleShape,
        #[serde(default = "default_obstacle_height_m")]
        height_m: f64,
    },
    RemoveObstacle {
        id: String,
    },
    /// A person walking `route` (starting at its first point), once or round and round.
    AddPerson {
        id: String,
        floor: i32,
        route: Vec<WalkPoint>,
        #[serde(default)]
        looped: bool,
        #[serde(default)]
        speed_m_s: Option<f64>,
    },
    /// A person walking between named locations of a floor at random (all of the floor's
    /// locations when `locations` is empty), pausing at each.
    AddWanderer {
        id: String,
        floor: i32,
        #[serde(default)]
        locations: Vec<String>,
    },
    RemovePerson {
        id: String,
    },
    /// Close (a collider across the opening) or open a doorway of the map.
    SetDoor {
        floor: i32,
        door: String,
        closed: bool,
    },
    /// Change the real-time factor (0 = as fast as possible).
    SetRtf {
        rtf: f64,
    },
    /// Set a robot's battery charge (0..=1): a battery that gives out, or a fresh one.
    SetBattery {
        robot: String,
        charge: f64,
    },
}

fn default_obstacle_height_m() -> f64 {
    1.0
}

fn id(what: &str, id: &str) -> Result<(), String> {
    if valid_id(id) {
        Ok(())
    } else {
        Err(format!(
            "{what} {id:?} must be 1 to 64 ASCII letters, digits, '-' or '_'"
        ))
    }
}

impl Validate for SimCommand {
    fn validate(&self) -> Result<(), String> {
        match self {
            SimCommand::PlaceObstacle {
                id: i,
                shape,
                height_m,
                ..
            } => {
                id("obstacle id", i)?;
                shape.validate()?;
                finite("height_m", *height_m)?;
                if !(0.01..=5.0).contains(height_m) {
                    return Err(format!("height_m must be within 0.01..=5, got {height_m}"));
                }
                Ok(())
            }
            SimCommand::RemoveObstacle { id: i } | SimCommand::RemovePerson { id: i } => {
                id("id", i)
            }
            SimCommand::AddPerson {
                id: i,
                route,
                speed_m_s,
                ..
            } => {
                id("person id", i)?;
                if route.is_empty() || route.len() > 1000 {
                    return Err("a route needs 1 to 1000 points".into());
                }
                for p in route {
                    finite("route x", p.x)?;
                    finite("route y", p.y)?;
                    finite("pause_s", p.pause_s)?;
                    if p.pause_s < 0.0 {
                        return Err(format!("pause_s must be >= 0, got {}", p.pause_s));
                    }
                }
                if let Some(v) = speed_m_s {
                    finite("speed_m_s", *v)?;
                    if !(0.05..=3.0).contains(v) {
                        return Err(format!("speed_m_s must be within 0.05..=3, got {v}"));
                    }
                }
                Ok(())
            }
            SimCommand::AddWanderer { id: i, .. } => id("person id", i),
            SimCommand::SetDoor { .. } => Ok(()),
            SimCommand::SetBattery { robot, charge } => {
                id("robot id", robot)?;
                finite("charge", *charge)?;
                if !(0.0..=1.0).contains(charge) {
                    return Err(format!("charge must be within 0..=1, got {charge}"));
                }
                Ok(())
            }
            SimCommand::SetRtf { rtf } => {
                finite("rtf", *rtf)?;
                if !(0.0..=100_000.0).contains(rtf) {
                    return Err(format!("rtf must be within 0..=100000, got {rtf}"));
                }
                Ok(())
            }
        }
    }
}

/// Reply to a `umr/sim/control` get.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimReply {
    pub ok: bool,
    /// What was done, or why the command was refused.
    pub detail: String,
}

impl Validate for SimReply {}

/// `umr/sim/stats`: the sim's counters, published once a (simulated) second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimStats {
    pub stamp: SimTime,
    pub step: u64,
    /// The real-time factor achieved over the last interval.
    pub rtf: f64,
    pub robots: u32,
    pub people: u32,
    pub obstacles: u32,
    /// Collisions of robots with anything since the start.
    pub collisions: u64,
    /// Commands refused since the start (bad cmd_vel, unknown robot, bad scenario command).
    pub refused_commands: u64,
    /// How often, and for how long in all (wall seconds), the sim waited for a robot's
    /// controller that had not answered in time, since the start.
    #[serde(default)]
    pub waits: u64,
    #[serde(default)]
    pub waited_s: f64,
}

impl Validate for SimStats {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode;

    #[test]
    fn place_obstacle_is_flat_json() {
        let json = br#"{"command":"place_obstacle","id":"trolley","floor":7,"shape":"box","x":1,"y":2,"half_x":0.4,"half_y":0.3}"#;
        let cmd: SimCommand = decode("umr/sim/control", json).unwrap();
        match cmd {
            SimCommand::PlaceObstacle {
                shape: ObstacleShape::Box { theta, .. },
                height_m,
                ..
            } => {
                assert_eq!(theta, 0.0);
                assert_eq!(height_m, 1.0);
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn bad_commands_are_refused() {
        for bad in [
            r#"{"command":"place_obstacle","id":"a b","floor":7,"shape":"disc","x":1,"y":2,"radius":0.3}"#,
            r#"{"command":"place_obstacle","id":"t","floor":7,"shape":"disc","x":1,"y":2,"radius":-1}"#,
            r#"{"command":"add_person","id":"p","floor":7,"route":[]}"#,
            r#"{"command":"set_rtf","rtf":-2}"#,
        ] {
            assert!(decode::<SimCommand>("k", bad.as_bytes()).is_err(), "{bad}");
        }
    }
}
