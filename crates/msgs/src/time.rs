//! Time on the bus: the sim owns the clock and publishes it; every agent follows it.
//!
//! Times are milliseconds since the Unix epoch in the simulated world ([`SimTime`]), so a
//! scenario can start "at 6:35 PM" and bookings carry ordinary wall-clock times.

use serde::{Deserialize, Serialize};

use crate::Validate;

/// A point in simulated (or, on real robots, wall-clock) time: ms since the Unix epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SimTime(pub i64);

impl SimTime {
    pub fn from_secs_f64(s: f64) -> Self {
        SimTime((s * 1000.0).round() as i64)
    }
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 / 1000.0
    }
    pub fn plus_secs(self, s: f64) -> Self {
        SimTime(self.0 + (s * 1000.0).round() as i64)
    }
    /// Seconds from `earlier` to `self` (negative when `earlier` is later).
    pub fn secs_since(self, earlier: SimTime) -> f64 {
        (self.0 - earlier.0) as f64 / 1000.0
    }
}

/// `umr/clock`: published by the sim after each batch of physics steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClockTick {
    /// The simulated time now.
    pub now: SimTime,
    /// The real-time factor the sim is running at (0 = as fast as possible, or: the clock
    /// stands while the sim waits for a robot's controller; either way a follower does not
    /// run its time on past this tick).
    pub rtf: f64,
    /// Physics steps since the sim started.
    pub step: u64,
}

impl Validate for ClockTick {
    fn validate(&self) -> Result<(), String> {
        crate::finite("rtf", self.rtf)?;
        if self.rtf < 0.0 {
            return Err(format!("rtf must be >= 0, got {}", self.rtf));
        }
        Ok(())
    }
}
