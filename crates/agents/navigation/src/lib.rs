//! The navigation agent, one per robot (DESIGN §2): it takes a goal from the behaviour
//! planner, plans the global path on the map, drives it by publishing `cmd_vel` and reports
//! progress and the outcome; it localizes against the vector map from the depth scan and
//! odometry; every velocity — its own or a telepresence user's — passes a safety layer that
//! keeps clear of what the depth camera sees.
//!
//! Modules: [`pose`] (SE(2) arithmetic), [`localize`] (likelihood field and particle filter),
//! [`safety`] (obstacle memory and the dynamic-window safety layer), [`follow`] (path
//! following and progress), [`site`] (the map as navigation uses it), [`core`] (the
//! [`umr_agent::Core`] that ties them together), [`config`]; [`harness`] runs a core with the
//! sim in the loop (tests, benchmark) and [`bench`] is `umr nav bench`.

pub mod bench;
pub mod config;
pub mod core;
pub mod follow;
pub mod harness;
pub mod localize;
pub mod pose;
pub mod runtime;
pub mod safety;
pub mod site;

pub use crate::config::{NavConfig, SensorChoice};
pub use crate::core::{NavCore, StepInfo};
pub use crate::runtime::{run_agent, run_from_config};
pub use crate::site::Site;
