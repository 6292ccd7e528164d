//! The scheduling agent (DESIGN §2, §5): answers `umr/scheduling/{quote,book,cancel}` for the
//! interface, keeps every accepted booking scheduled on the robots, and publishes each robot's
//! plan on `umr/schedule/{robot}`.
//!
//! - [`travel`]: the travel-time table between named locations that the schedules are built on;
//! - [`tasks`]: how a booking becomes a scheduling task (its window and its duration);
//! - [`core`]: the agent's logic, with no I/O.

pub mod core;
pub mod tasks;
pub mod travel;

pub use crate::core::{RobotSetup, SchedulingCore, Settings};
pub use tasks::Durations;
pub use travel::TravelTable;
