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

/// The executing manager's core a system config describes.
pub fn core_from_config(system: &umr_config::SystemConfig) -> anyhow::Result<ExecutingCore> {
    let settings: ExecSettings = umr_scheduling::toml_settings(
        &system.agent("executing-manager").settings,
        "executing-manager",
    )?;
    settings
        .validate()
        .map_err(|e| anyhow::anyhow!("[agents.executing-manager]: {e}"))?;
    let travel = umr_scheduling::TravelTable::from_map(&system.map_path())?;
    let robots: Vec<String> = system.robots.iter().map(|r| r.id.clone()).collect();
    Ok(ExecutingCore::new(travel, &robots, settings))
}

/// Runs the executing manager on the bus as the system config says, following the sim clock, until
/// `stop`.
pub async fn run_from_config(
    system: &umr_config::SystemConfig,
    session: umr_bus::Session,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    let core = core_from_config(system)?;
    umr_agent::runtime::run(
        core,
        session,
        umr_agent::runtime::ClockMode::FollowSim,
        stop,
    )
    .await
}
