//! The navigation agent, one per robot (DESIGN §2): it takes a goal from the behaviour
//! planner, plans the global path on the map, drives it by publishing `cmd_vel` and reports
//! progress and the outcome; it localizes against the vector map from the depth scan and
//! odometry; every velocity — its own or a telepresence user's — passes a safety layer that
//! keeps clear of what the depth camera sees.
//!
//! Modules: [`pose`] (SE(2) arithmetic), [`localize`] (likelihood field and particle filter),
//! [`safety`] (obstacle memory and the dynamic-window safety layer), [`follow`] (path
//! following and progress), [`site`] (the map as navigation uses it), [`core`] (the
//! [`umr_agent::Core`] that ties them together), [`config`]. The sim-in-the-loop harness and
//! `umr nav bench` are the `umr-navsim` crate: this one never links the simulator.

pub mod config;
pub mod core;
pub mod follow;
pub mod localize;
pub mod pose;
pub mod safety;
pub mod site;

pub use crate::config::{NavConfig, SensorChoice};
pub use crate::core::{NavCore, StepInfo};
pub use crate::site::Site;

impl umr_agent::Settings for NavConfig {
    fn check(&self) -> Result<(), String> {
        NavConfig::check(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<NavConfig, umr_agent::SettingsError> {
        umr_agent::settings::parse("navigation", &toml::from_str(text).unwrap(), &[])
    }

    #[test]
    fn settings_are_read_and_checked() {
        let c = parse("sensor = \"laser\"\n[blocked]\ngive_up_s = 5.0").unwrap();
        assert_eq!(c.blocked.give_up_s, 5.0);
        let e = parse("[blocked]\ngive_up_s = -1.0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("blocked.give_up_s"), "{e}");
        assert!(parse("speed = 1.0").is_err());
    }
}
