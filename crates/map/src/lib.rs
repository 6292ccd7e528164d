//! Building maps for UMR, usable on their own: the map file ([`file`], docs/map-format.md),
//! the checked building model ([`model`]), loading with a report of every problem ([`load`]),
//! path planning with clearance across floors ([`plan`]; on a roadmap derived from the walls
//! or on the file's hand-made navigation graph) and its fast single-pair search ([`search`]),
//! the travel-time oracle the scheduler uses ([`travel`]), an SVG rendering ([`svg`]), the
//! generator of the default office building ([`office`]) and the `umr map bench` benchmark
//! ([`bench`]).
//!
//! ```no_run
//! let building = umr_map::load("maps/office.toml")?;
//! let nav = umr_map::NavMap::build(&building, &umr_map::PlannerConfig::default());
//! let path = nav.plan_between("7705", "7005")?;
//! let times = umr_map::TravelTimes::compute(&nav);
//! let m = times.travel_matrix(&["7001", "7005", "7705"])?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod bench;
pub mod file;
pub mod geometry;
mod graph;
pub mod grid;
pub mod load;
pub mod model;
pub mod office;
pub mod plan;
pub mod search;
pub mod svg;
pub mod travel;

pub use geometry::{Point, Pose, Rect, Shape};
pub use load::{load, load_with, MapError, Problem, Severity};
pub use model::{
    Building, Door, Elevator, ElevatorStop, Floor, Furniture, FurnitureKind, FurniturePart,
    HeightBand, Location, LocationKind, NavEdge, NavGraph, NavNode, Wall,
};
pub use plan::{Blocker, Leg, NavMap, Path, Place, PlanError, PlannerConfig};
pub use search::Search;
pub use travel::{TravelTimes, UnknownLocation};
