//! Where the scheduling core's solve deadlines come from.
//!
//! The core reads no clock: every solve gets a time budget from its settings
//! (`solve_time_limit_s` and the fractions of it that probes and fallbacks get), and the
//! advice solvers of `umr_schedule`, which take a deadline rather than a budget, get one from
//! the [`SolveClock`] the core was given — the wall clock ([`WallClock`]) unless whoever
//! builds the core gives it another ([`crate::SchedulingCore::with_solve_clock`]).

use std::time::{Duration, Instant};

/// Turns a solve's time budget into the deadline the solver stops at.
pub trait SolveClock: Send {
    /// When a solve allowed `budget` from now must stop.
    fn deadline(&self, budget: Duration) -> Instant;
}

/// The machine's monotonic clock: a solve stops `budget` after it starts.
#[derive(Debug, Clone, Copy, Default)]
pub struct WallClock;

impl SolveClock for WallClock {
    fn deadline(&self, budget: Duration) -> Instant {
        Instant::now() + budget
    }
}
