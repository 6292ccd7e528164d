//! The robot manager: the robot's link to the server.
//!
//! It takes the executing manager's task commands on `umr/robot/{id}/task`, refuses a start
//! while the robot is busy, hands the rest to the behaviour planner on
//! `umr/robot/{id}/plan/command`, and publishes the robot's state (pose, floor, battery,
//! status, current task, step and progress) on `umr/robot/{id}/state` a few times a second.
//! Its runtime holds the robot's liveliness token, `umr/alive/robot-manager/{id}`, by which
//! the executing manager knows the robot is there.
//!
//! [`RobotManager`] is the core (no I/O); the state comes from odometry, the battery and the
//! planner's status, so the manager never guesses: until it has heard the robot's pose and
//! battery, it publishes no state at all.

pub mod core;

pub use crate::core::{ManagerConfig, RobotManager};
