//! The UMR world simulator (DESIGN §6): the building of a [`umr_map::Building`] as rapier2d
//! worlds, one per floor, with robots, people, furniture in height bands, obstacles,
//! elevators, docks, and the sensors the robots carry.
//!
//! The core is [`World`]: data in sets addressed by index and rapier handles, one
//! [`World::step`], no I/O and no clock of its own — it is driven by whoever owns time (the
//! sim agent at its real-time factor, a test in lockstep, the benchmark as fast as it can).
//! What it produces (odometry, scans, collisions, battery, elevator arrivals) is queued as
//! [`SimOutput`]s for the caller to publish.

pub mod agent;
pub mod battery;
pub mod bench;
pub mod camera;
pub mod config;
pub mod people;
pub mod robot;
pub mod sensors;
mod tag;
mod testbed;
mod world;

pub use agent::{from_system, run_agent, SimAgent};
pub use config::SimConfig;
pub use world::{SimOutput, World};

/// Why the sim refused something. Each names what and why; none of them stops the world.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("bad sim configuration: {0}")]
    Config(String),
    #[error("the building cannot be simulated: {detail}")]
    Building { detail: String },
    #[error("unknown robot {0:?}")]
    UnknownRobot(String),
    #[error("command for robot {robot} refused: {detail}")]
    BadCommand { robot: String, detail: String },
    #[error("unknown location {0:?}")]
    UnknownLocation(String),
    #[error("the building has no floor {0}")]
    UnknownFloor(i32),
    #[error("unknown elevator {0:?}")]
    UnknownElevator(String),
    #[error("elevator ride for robot {robot} refused: {detail}")]
    ElevatorRefused { robot: String, detail: String },
    #[error("{0} exists already")]
    Duplicate(String),
    #[error("unknown obstacle {0:?}")]
    UnknownObstacle(String),
    #[error("unknown person {0:?}")]
    UnknownPerson(String),
    #[error("unknown door {0:?}")]
    UnknownDoor(String),
    #[error("bad scenario command: {0}")]
    BadScenario(String),
}
