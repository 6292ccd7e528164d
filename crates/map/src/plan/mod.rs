//! Path planning on a [`Building`]: where the robot can drive, and the shortest way there.
//!
//! [`NavMap::build`] rasterises each floor into a [`FloorGrid`] (exact clearance per cell) and
//! derives a *roadmap* from it: nodes at the convex corners of the space the robot's centre
//! may occupy (the only places where shortest paths bend), at doors, at named locations and
//! on the most open cell of each piece of free space in every 2 m block (so that
//! corridors and open areas stay connected); edges join nodes within
//! [`PlannerConfig::edge_range_m`] whose straight segment keeps the clearance. Elevators add
//! edges between their lobbies, weighted by their ride time. Searches run on time (seconds):
//! driving at [`PlannerConfig::speed_m_s`] plus elevator time, so the planner picks the
//! quickest elevator. A path found on the roadmap is then shortened by line-of-sight
//! shortcuts that keep the clearance.
//!
//! Obstacles not in the map (a trolley in a corridor, a crowd) are passed to
//! [`NavMap::plan_avoiding`] as [`Blocker`]s: roadmap nodes and edges they touch are skipped
//! and a ring of extra nodes around each lets paths go round it. If the roadmap finds no way
//! but the grid might (a narrow gap the roadmap has no node in), an A* search on the grid
//! itself decides.

mod astar;
mod config;
mod grid_path;
mod index;
mod navmap;
mod obstacles;
mod overlay;
mod path;
mod query;
mod roadmap;

pub use config::PlannerConfig;
pub use navmap::{NavMap, Reach};
pub use path::{polyline_length, Blocker, Leg, Path, Place, PlanError};
