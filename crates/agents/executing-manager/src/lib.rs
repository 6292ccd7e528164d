//! The executing manager (DESIGN §2): sends each robot its next task at the right time (so that
//! it reaches the task's start location when planned, with the robot's own fitted travel
//! times), sends it to its dock for the plan's charge stops, follows the task through the robot's
//! events, records actual times, outcomes and navigation legs in the KBase, aborts a task whose
//! booking was cancelled or abandoned, and notices a robot that goes silent — its liveliness
//! token vanishes or its state stops — whose task then fails with that reason (the scheduling
//! agent moves its future tasks to the other robots).
//!
//! [`core::ExecutingCore`] is the logic, with no I/O.

pub mod core;

pub use crate::core::{ExecSettings, ExecutingCore};

impl umr_agent::Settings for ExecSettings {
    fn check(&self) -> Result<(), String> {
        self.validate()
    }
}

/// The executing manager's core of `settings` (the config's `[agents.executing-manager]`
/// table) for `robots`, timing departures by the map's travel table.
pub fn build_core(
    settings: &toml::Table,
    travel: umr_travel::TravelTable,
    robots: &[String],
) -> anyhow::Result<ExecutingCore> {
    let settings: ExecSettings = umr_agent::settings::parse("executing-manager", settings, &[])?;
    Ok(ExecutingCore::new(travel, robots, settings))
}
