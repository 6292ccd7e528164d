//! The launcher: every agent as its own OS process, supervised like ROS 2 launch and dora —
//! a restart policy per agent with back-off and a cap, no orphans, and a clean stop.
//!
//! [`supervisor`] is the decision logic with no I/O (what to start, restart, signal, when);
//! the process runtime that executes its decisions lives in the `umr` binary; [`child`] is
//! what every process it starts is given.

pub mod child;
pub mod supervisor;
