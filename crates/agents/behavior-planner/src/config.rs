//! The planner's settings (a `[robots.behavior]`-style table of the launch config).

use serde::{Deserialize, Serialize};

/// Settings of one robot's behaviour planner. Times in seconds of simulated time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// The robot's id (a key chunk).
    pub robot: String,
    /// Where the robot waits between tasks.
    pub home: String,
    /// Where it charges (its home, unless said otherwise).
    #[serde(default)]
    pub dock: Option<String>,
    /// How long an ask waits for a press before the task fails with `no_response`.
    #[serde(default = "d_ask")]
    pub ask_timeout_s: f64,
    /// The longest one navigation leg may take before the task fails with `blocked_path`.
    #[serde(default = "d_nav")]
    pub nav_timeout_s: f64,
    /// The longest an elevator ride may take once the floor button is pressed.
    #[serde(default = "d_ride")]
    pub ride_timeout_s: f64,
    /// Walking pace when escorting a visitor, m/s.
    #[serde(default = "d_escort")]
    pub escort_speed_mps: f64,
    /// Below this charge (0..1) the robot abandons its task and goes to charge.
    #[serde(default = "d_low")]
    pub low_battery: f64,
    /// A task is refused when the charge is below this.
    #[serde(default = "d_min_start")]
    pub min_start_battery: f64,
    /// Charging ends (the robot becomes idle at the dock) at this charge.
    #[serde(default = "d_charged")]
    pub charged: f64,
    /// How long one teleop drive command holds, seconds.
    #[serde(default = "d_hold")]
    pub teleop_hold_s: f64,
    /// How often the planner repeats its status when nothing changes.
    #[serde(default = "d_status")]
    pub status_period_s: f64,
    /// After a failed trip to the dock, wait this long before trying again.
    #[serde(default = "d_retry")]
    pub charge_retry_s: f64,
    /// How many times one navigation leg may ask the people around the robot to clear its
    /// way, when something too near for its sensors to measure blocks it (0: never ask; the
    /// task then fails at once as a blocked path). Each ask waits `ask_timeout_s`.
    #[serde(default = "d_helps")]
    pub helps_per_leg: u32,
}

fn d_ask() -> f64 {
    120.0
}
fn d_nav() -> f64 {
    900.0
}
fn d_ride() -> f64 {
    180.0
}
fn d_escort() -> f64 {
    0.5
}
fn d_low() -> f64 {
    0.15
}
fn d_min_start() -> f64 {
    0.25
}
fn d_charged() -> f64 {
    0.95
}
fn d_hold() -> f64 {
    0.5
}
fn d_status() -> f64 {
    1.0
}
fn d_retry() -> f64 {
    60.0
}
fn d_helps() -> u32 {
    2
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("behaviour planner config: {0}")]
pub struct ConfigError(pub String);

impl umr_agent::Settings for PlannerConfig {
    fn check(&self) -> Result<(), String> {
        self.validate().map_err(|e| e.0)
    }
}

impl PlannerConfig {
    /// Defaults for robot `robot` living at `home`.
    pub fn new(robot: &str, home: &str) -> Self {
        Self {
            robot: robot.to_string(),
            home: home.to_string(),
            dock: None,
            ask_timeout_s: d_ask(),
            nav_timeout_s: d_nav(),
            ride_timeout_s: d_ride(),
            escort_speed_mps: d_escort(),
            low_battery: d_low(),
            min_start_battery: d_min_start(),
            charged: d_charged(),
            teleop_hold_s: d_hold(),
            status_period_s: d_status(),
            charge_retry_s: d_retry(),
            helps_per_leg: d_helps(),
        }
    }

    /// The config of robot `robot` with home (and dock) `home`, tuned by the
    /// `[agents.behavior-planner]` settings of the launch config (any field but `robot` and
    /// `home`; unknown keys are refused by name).
    /// Checks that the home and the dock are places of `site`.
    pub fn check_places(&self, site: &crate::Site) -> Result<(), ConfigError> {
        for (what, place) in [("home", self.home.as_str()), ("dock", self.dock())] {
            site.floor_of(place)
                .map_err(|e| ConfigError(format!("robot {}: {what}: {e}", self.robot)))?;
        }
        Ok(())
    }

    pub fn dock(&self) -> &str {
        self.dock.as_deref().unwrap_or(&self.home)
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |s: String| Err(ConfigError(s));
        if !umr_msgs::keys::valid_id(&self.robot) {
            return err(format!(
                "robot id `{}` is not a valid key chunk",
                self.robot
            ));
        }
        for (what, v) in [
            ("ask_timeout_s", self.ask_timeout_s),
            ("nav_timeout_s", self.nav_timeout_s),
            ("ride_timeout_s", self.ride_timeout_s),
            ("escort_speed_mps", self.escort_speed_mps),
            ("teleop_hold_s", self.teleop_hold_s),
            ("status_period_s", self.status_period_s),
            ("charge_retry_s", self.charge_retry_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(format!("{what} must be a positive number, got {v}"));
            }
        }
        if self.teleop_hold_s > 5.0 {
            return err(format!(
                "teleop_hold_s must be at most 5, got {}",
                self.teleop_hold_s
            ));
        }
        let ordered = 0.0 <= self.low_battery
            && self.low_battery <= self.min_start_battery
            && self.min_start_battery <= self.charged
            && self.charged <= 1.0;
        if !ordered {
            return err(format!(
                "battery thresholds must satisfy 0 <= low_battery ({}) <= min_start_battery ({}) <= charged ({}) <= 1",
                self.low_battery, self.min_start_battery, self.charged
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        PlannerConfig::new("cobot2", "dock-7").validate().unwrap();
        let mut c = PlannerConfig::new("cobot2", "dock-7");
        c.ask_timeout_s = -1.0;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("ask_timeout_s"));
        let mut c = PlannerConfig::new("cobot2", "dock-7");
        c.low_battery = 0.5;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("low_battery"));
        assert!(PlannerConfig::new("a/b", "x").validate().is_err());
        let parsed: PlannerConfig =
            toml::from_str("robot = \"cobot2\"\nhome = \"dock-7\"\nask_timeout_s = 60\n").unwrap();
        assert_eq!(parsed.ask_timeout_s, 60.0);
        assert_eq!(parsed.dock(), "dock-7");
        assert!(
            toml::from_str::<PlannerConfig>("robot = \"r\"\nhome = \"h\"\nbogus = 1\n").is_err()
        );
    }
}
