//! The executing manager's settings (`[agents.executing-manager]` in the system config): how
//! early tasks are sent, when a silent robot counts as gone, and the KBase's timeouts.

use serde::Deserialize;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExecSettings {
    /// Send a task this much earlier than the drive alone needs, seconds.
    pub dispatch_margin_s: f64,
    /// A robot that sends no state for this long is treated as gone, seconds of sim time.
    pub silence_s: f64,
    /// A task the robot has not accepted this long after it was sent fails, seconds.
    pub accept_timeout_s: f64,
    /// How long to wait for the KBase, ms.
    pub kbase_timeout_ms: u64,
    /// How often to ask the KBase for new travel-time fits once legs came in, seconds.
    pub fit_refresh_s: f64,
    /// A charge stop the robot has not begun (it was busy going home, say) is sent again after
    /// this long, seconds.
    pub charge_retry_s: f64,
}

impl ExecSettings {
    pub fn validate(&self) -> Result<(), String> {
        for (name, v, positive) in [
            ("dispatch_margin_s", self.dispatch_margin_s, false),
            ("silence_s", self.silence_s, true),
            ("accept_timeout_s", self.accept_timeout_s, true),
            ("fit_refresh_s", self.fit_refresh_s, true),
            ("charge_retry_s", self.charge_retry_s, true),
        ] {
            if !v.is_finite() || v < 0.0 || (positive && v == 0.0) {
                let want = if positive { "> 0" } else { ">= 0" };
                return Err(format!("{name} must be finite and {want}, got {v}"));
            }
        }
        Ok(())
    }
}

impl Default for ExecSettings {
    fn default() -> Self {
        ExecSettings {
            dispatch_margin_s: 30.0,
            silence_s: 15.0,
            accept_timeout_s: 60.0,
            kbase_timeout_ms: 5_000,
            fit_refresh_s: 30.0,
            charge_retry_s: 30.0,
        }
    }
}
