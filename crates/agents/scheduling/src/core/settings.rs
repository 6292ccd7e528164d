//! The scheduling agent's settings (`[agents.scheduling]` in the system config): lead times,
//! solve limits, proposal grid, refresh periods, task durations and the battery model, each
//! checked by `validate` before a core is built on them.

use serde::Deserialize;

use crate::tasks::Durations;

/// How the schedule keeps the robots' batteries above their reserve (`[agents.scheduling.
/// battery]`). Charges are fractions of a full battery, as the robots report them. The rates
/// default to the sim's battery (1e-4 per metre driven at 0.6 m/s plus 0.125 per hour of
/// electronics; 0.5 per hour on the dock, less that drain).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BatteryModel {
    /// Plan charge stops from the charge the robots report (off: batteries are left to the
    /// robots, which go to charge by themselves when low).
    pub enabled: bool,
    /// The charge a robot keeps at all times (at least the planner's `min_start_battery`).
    pub reserve: f64,
    /// What a charge stop charges to (the planner's `charged`).
    pub capacity: f64,
    /// Used per second of driving between tasks.
    pub drive_per_s: f64,
    /// Used per second of a task.
    pub task_per_s: f64,
    /// Gained per second on the dock.
    pub charge_per_s: f64,
    /// A robot's charge moving this far from the one its schedule was made with reschedules
    /// (checked with the overruns).
    pub replan_delta: f64,
}

impl Default for BatteryModel {
    fn default() -> Self {
        BatteryModel {
            enabled: true,
            reserve: 0.3,
            capacity: 0.95,
            drive_per_s: 1.0e-4,
            task_per_s: 5.0e-5,
            charge_per_s: 1.0e-4,
            replan_delta: 0.05,
        }
    }
}

impl BatteryModel {
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("reserve", self.reserve),
            ("capacity", self.capacity),
            ("drive_per_s", self.drive_per_s),
            ("task_per_s", self.task_per_s),
            ("charge_per_s", self.charge_per_s),
            ("replan_delta", self.replan_delta),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(format!("battery.{name} must be finite and >= 0, got {v}"));
            }
        }
        if !(self.reserve <= self.capacity && self.capacity <= 1.0) {
            return Err(format!(
                "battery: 0 <= reserve ({}) <= capacity ({}) <= 1 does not hold",
                self.reserve, self.capacity
            ));
        }
        if self.charge_per_s <= 0.0 {
            return Err("battery.charge_per_s must be > 0".into());
        }
        Ok(())
    }
}

/// The agent's settings (`[agents.scheduling]` in the system config).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// The soonest a task may start after it is booked, seconds.
    pub lead_s: i64,
    /// How far ahead "as soon as possible" may go, seconds.
    pub asap_horizon_s: i64,
    /// Time limit of one solve, seconds.
    pub solve_time_limit_s: f64,
    /// How many start times to propose when a request does not fit.
    pub proposals: usize,
    /// Proposed start times lie on this grid (the web's 10-minute steps), seconds.
    pub proposal_step_s: i64,
    /// How far ahead to look for proposals, seconds.
    pub proposal_horizon_s: i64,
    /// How often to look for overrunning tasks, seconds of sim time.
    pub overrun_check_s: i64,
    /// How often every plan is published again (for late subscribers), seconds of sim time.
    pub plan_republish_s: i64,
    /// How often to ask the KBase for new travel-time fits once robots have driven new legs,
    /// seconds of sim time.
    pub fit_refresh_s: i64,
    /// How long to wait for the KBase, ms.
    pub kbase_timeout_ms: u64,
    /// How long a robot that went offline keeps its tasks before they are moved, seconds.
    pub offline_grace_s: i64,
    pub durations: Durations,
    pub battery: BatteryModel,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            lead_s: 30,
            asap_horizon_s: 4 * 3600,
            solve_time_limit_s: 1.0,
            proposals: 3,
            proposal_step_s: 600,
            proposal_horizon_s: 8 * 3600,
            overrun_check_s: 30,
            plan_republish_s: 10,
            fit_refresh_s: 30,
            kbase_timeout_ms: 5_000,
            offline_grace_s: 60,
            durations: Durations::default(),
            battery: BatteryModel::default(),
        }
    }
}

impl Settings {
    /// Time budget of one solve of the whole schedule (and of the advice's), seconds.
    pub fn solve_limit_s(&self) -> f64 {
        self.solve_time_limit_s
    }

    /// Time budget of one proposal probe: a fifth of a solve's, at least 50 ms.
    pub fn probe_limit_s(&self) -> f64 {
        (self.solve_time_limit_s / 5.0).max(0.05)
    }

    /// Time budget of one solve of the fallback that abandons the newest bookings first: a
    /// quarter of a solve's, at least 50 ms.
    pub fn fallback_limit_s(&self) -> f64 {
        (self.solve_time_limit_s / 4.0).max(0.05)
    }

    pub fn validate(&self) -> Result<(), String> {
        self.battery.validate()?;
        if !(self.solve_time_limit_s.is_finite() && self.solve_time_limit_s > 0.0) {
            return Err(format!(
                "solve_time_limit_s must be > 0, got {}",
                self.solve_time_limit_s
            ));
        }
        for (name, v) in [
            ("overrun_check_s", self.overrun_check_s),
            ("plan_republish_s", self.plan_republish_s),
            ("fit_refresh_s", self.fit_refresh_s),
        ] {
            if v <= 0 {
                return Err(format!("{name} must be > 0, got {v}"));
            }
        }
        Ok(())
    }
}
