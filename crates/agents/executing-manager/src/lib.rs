//! The executing manager (DESIGN §2): sends each robot its next task at the right time (so that
//! it reaches the task's start location when planned), follows the task through the robot's
//! events, records actual times, outcomes and navigation legs in the KBase, aborts a task whose
//! booking was cancelled or abandoned, and notices a robot that goes silent — its liveliness
//! token vanishes or its state stops — whose task then fails with that reason (the scheduling
//! agent moves its future tasks to the other robots).
//!
//! [`core::ExecutingCore`] is the logic, with no I/O.

pub mod core;

pub use crate::core::{ExecSettings, ExecutingCore};
