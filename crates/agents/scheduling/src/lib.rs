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

/// The scheduling core a system config describes: its `[agents.scheduling]` settings, the
/// map's travel times and the config's robots at their docks.
pub fn core_from_config(system: &umr_config::SystemConfig) -> anyhow::Result<SchedulingCore> {
    let settings: Settings = toml_settings(&system.agent("scheduling").settings, "scheduling")?;
    let travel = TravelTable::from_map(&system.map_path())?;
    let robots: Vec<RobotSetup> = system
        .robots
        .iter()
        .map(|r| RobotSetup {
            id: r.id.clone(),
            dock: r.dock.clone(),
        })
        .collect();
    for r in &robots {
        anyhow::ensure!(
            travel.index(&r.dock).is_some(),
            "robot {}: dock {:?} is not a location of the map",
            r.id,
            r.dock
        );
    }
    Ok(SchedulingCore::new(travel, &robots, settings))
}

/// Runs the scheduling agent on the bus as the system config says, following the sim clock, until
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

/// Parses an agent's settings table (the config's `[agents.NAME]` minus `restart`/`disabled`).
pub fn toml_settings<T: serde::de::DeserializeOwned>(
    table: &toml::Table,
    agent: &str,
) -> anyhow::Result<T> {
    T::deserialize(toml::Value::Table(table.clone()))
        .map_err(|e| anyhow::anyhow!("[agents.{agent}]: {e}"))
}
