//! The scheduling agent (DESIGN §2, §5): answers `umr/scheduling/{quote,book,cancel}` for the
//! interface, keeps every accepted booking scheduled on the robots, and publishes each robot's
//! plan on `umr/schedule/{robot}`.
//!
//! - [`travel`]: the travel-time tables between named locations that the schedules are built
//!   on — the map's, and each robot's fitted to its recorded navigation legs;
//! - [`tasks`]: how a booking becomes a scheduling task (its window and its duration);
//! - [`core`]: the agent's logic, with no I/O.

pub mod core;
pub mod solve_clock;
pub mod tasks;
pub mod travel;

pub use crate::core::{BatteryModel, RobotSetup, SchedulingCore, Settings};
pub use tasks::Durations;
pub use travel::{Calibration, TravelTable};

/// The scheduling core a system config describes: its `[agents.scheduling]` settings, the
/// map's travel times and the config's robots at their docks.
pub fn core_from_config(system: &umr_config::SystemConfig) -> anyhow::Result<SchedulingCore> {
    let settings: Settings = toml_settings(&system.agent("scheduling").settings, "scheduling")?;
    settings
        .validate()
        .map_err(|e| anyhow::anyhow!("[agents.scheduling]: {e}"))?;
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

/// Decodes a bus message, or logs (warn) what was wrong with it, naming the key, and gives
/// `None`: a bad message from another agent is that agent's bug to see, never a crash here.
pub fn decode_or_log<T: serde::de::DeserializeOwned + umr_msgs::Validate>(
    key: &str,
    payload: &[u8],
    out: &mut umr_agent::Outputs,
) -> Option<T> {
    match umr_msgs::decode::<T>(key, payload) {
        Ok(m) => Some(m),
        Err(e) => {
            out.log(tracing::Level::WARN, format!("ignored a bad message: {e}"));
            None
        }
    }
}

/// Parses an agent's settings table (the config's `[agents.NAME]` minus `restart`/`disabled`).
pub fn toml_settings<T: serde::de::DeserializeOwned>(
    table: &toml::Table,
    agent: &str,
) -> anyhow::Result<T> {
    T::deserialize(toml::Value::Table(table.clone()))
        .map_err(|e| anyhow::anyhow!("[agents.{agent}]: {e}"))
}
