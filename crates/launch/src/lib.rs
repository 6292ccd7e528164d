//! The launcher: every agent as its own OS process, supervised like ROS 2 launch and dora —
//! a restart policy per agent with back-off and a cap, no orphans, and a clean stop.
//!
//! [`supervisor`] is the decision logic with no I/O (what to start, restart, signal, when);
//! [`runtime`] carries its decisions out on real processes, with [`preflight`] (checks before
//! anything starts), [`ports`] (what the system listens on; the onboard screens' ports follow
//! the overrides), [`accounts`] (the first launch's accounts), [`spawn`] (what each process
//! is started as), [`processes`] (the running ones and their exits), [`bus`] (the launcher's
//! session and liveliness), [`control`] (`umr/launch/control`) and [`status`] (the table and
//! the status file); [`inspect`] is `umr status`; [`child`] is what every process it starts is
//! given.

pub mod accounts;
pub mod bus;
pub mod child;
pub mod control;
pub mod inspect;
pub mod ports;
pub mod preflight;
pub mod processes;
pub mod runtime;
pub mod spawn;
pub mod status;
pub mod supervisor;

pub use runtime::{run, LaunchOptions};
