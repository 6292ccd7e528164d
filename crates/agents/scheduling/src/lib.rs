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

/// The travel tables the schedules are built on (the `umr-travel` crate).
pub use umr_travel as travel;

pub use crate::core::{BatteryModel, RobotSetup, SchedulingCore, Settings};
pub use tasks::Durations;
pub use travel::{Calibration, TravelTable};
pub use umr_agent::decode_or_log;

impl umr_agent::Settings for Settings {
    fn check(&self) -> Result<(), String> {
        self.validate()
    }
}

/// The scheduling core of `settings` (the config's `[agents.scheduling]` table) on the map's
/// travel times, with `robots` at their docks.
pub fn build_core(
    settings: &toml::Table,
    travel: TravelTable,
    robots: &[RobotSetup],
) -> anyhow::Result<SchedulingCore> {
    let settings: Settings = umr_agent::settings::parse("scheduling", settings, &[])?;
    for r in robots {
        anyhow::ensure!(
            travel.index(&r.dock).is_some(),
            "robot {}: dock {:?} is not a location of the map",
            r.id,
            r.dock
        );
    }
    Ok(SchedulingCore::new(travel, robots, settings))
}
