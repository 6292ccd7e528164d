//! Time for agents: the sim owns the clock and publishes `umr/clock`; an agent follows it.
//!
//! Between two ticks the followed clock runs on at the announced real-time factor, but never
//! further than [`FollowedClock::MAX_AHEAD_WALL`] of wall time past the last tick: a paused or
//! dead sim stops time instead of letting it run away. It never goes backwards.

use std::collections::{BTreeSet, HashMap};
use std::time::{Duration, Instant};

use umr_msgs::{ClockTick, SimTime};

#[derive(Debug, Clone)]
pub struct FollowedClock {
    last: Option<Anchor>,
    /// The latest time handed out, so that extrapolation never goes backwards.
    high_water: SimTime,
}

#[derive(Debug, Clone, Copy)]
struct Anchor {
    sim: SimTime,
    wall: Instant,
    rtf: f64,
}

impl Default for FollowedClock {
    fn default() -> Self {
        Self::new()
    }
}

impl FollowedClock {
    /// How far past the last tick (in wall time) the clock may extrapolate.
    pub const MAX_AHEAD_WALL: Duration = Duration::from_millis(500);

    pub fn new() -> Self {
        FollowedClock {
            last: None,
            high_water: SimTime(i64::MIN),
        }
    }

    /// Whether a tick has been seen yet.
    pub fn is_synced(&self) -> bool {
        self.last.is_some()
    }

    pub fn on_tick(&mut self, tick: &ClockTick, wall: Instant) {
        self.last = Some(Anchor {
            sim: tick.now,
            wall,
            rtf: tick.rtf,
        });
    }

    /// The simulated time now, or `None` before the first tick.
    pub fn now(&mut self, wall: Instant) -> Option<SimTime> {
        let a = self.last?;
        let ahead = wall
            .saturating_duration_since(a.wall)
            .min(Self::MAX_AHEAD_WALL);
        // rtf 0 means "as fast as possible": the sim ticks often enough that we don't guess.
        let t = a.sim.plus_secs(ahead.as_secs_f64() * a.rtf);
        self.high_water = self.high_water.max(t);
        Some(self.high_water)
    }

    /// How long to sleep (wall time) until the clock should reach `at`; `None` before the first
    /// tick. The answer is only an estimate: callers re-check on every tick.
    pub fn wall_until(&self, at: SimTime, wall: Instant) -> Option<Duration> {
        let a = self.last?;
        let elapsed = wall.saturating_duration_since(a.wall);
        if a.rtf <= 0.0 {
            return Some(Duration::from_millis(5));
        }
        let sim_left = at.secs_since(a.sim);
        let wall_needed = Duration::from_secs_f64((sim_left / a.rtf).max(0.0));
        Some(wall_needed.saturating_sub(elapsed))
    }
}

/// A core's timers, in simulated time. Setting an id again moves its timer.
#[derive(Debug, Default, Clone)]
pub struct Timers {
    by_time: BTreeSet<(SimTime, u64)>,
    by_id: HashMap<u64, SimTime>,
}

impl Timers {
    pub fn set(&mut self, id: u64, at: SimTime) {
        self.cancel(id);
        self.by_time.insert((at, id));
        self.by_id.insert(id, at);
    }

    pub fn cancel(&mut self, id: u64) {
        if let Some(at) = self.by_id.remove(&id) {
            self.by_time.remove(&(at, id));
        }
    }

    /// The earliest pending timer.
    pub fn next(&self) -> Option<SimTime> {
        self.by_time.first().map(|(t, _)| *t)
    }

    /// Removes and returns the ids of every timer due at or before `now`, earliest first.
    pub fn due(&mut self, now: SimTime) -> Vec<u64> {
        let mut ids = Vec::new();
        while let Some(&(t, id)) = self.by_time.first() {
            if t > now {
                break;
            }
            self.by_time.pop_first();
            self.by_id.remove(&id);
            ids.push(id);
        }
        ids
    }

    pub fn len(&self) -> usize {
        self.by_id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_id.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(ms: i64, rtf: f64) -> ClockTick {
        ClockTick {
            now: SimTime(ms),
            rtf,
            step: 0,
        }
    }

    #[test]
    fn follows_ticks_and_extrapolates_at_rtf() {
        let mut c = FollowedClock::new();
        let w0 = Instant::now();
        assert_eq!(c.now(w0), None);
        c.on_tick(&tick(10_000, 50.0), w0);
        assert_eq!(c.now(w0), Some(SimTime(10_000)));
        // 100 ms of wall at 50× is 5 s of sim.
        assert_eq!(
            c.now(w0 + Duration::from_millis(100)),
            Some(SimTime(15_000))
        );
        // Never further than MAX_AHEAD_WALL past the tick.
        assert_eq!(c.now(w0 + Duration::from_secs(10)), Some(SimTime(35_000)));
    }

    #[test]
    fn never_goes_backwards() {
        let mut c = FollowedClock::new();
        let w0 = Instant::now();
        c.on_tick(&tick(0, 10.0), w0);
        let a = c.now(w0 + Duration::from_millis(400)).unwrap();
        // A tick that lags behind our extrapolation must not move time back.
        c.on_tick(&tick(1_000, 10.0), w0 + Duration::from_millis(400));
        let b = c.now(w0 + Duration::from_millis(400)).unwrap();
        assert!(b >= a, "{b:?} < {a:?}");
    }

    #[test]
    fn wall_until_scales_by_rtf() {
        let mut c = FollowedClock::new();
        let w0 = Instant::now();
        c.on_tick(&tick(0, 100.0), w0);
        assert_eq!(
            c.wall_until(SimTime(10_000), w0),
            Some(Duration::from_millis(100))
        );
        assert_eq!(
            c.wall_until(SimTime(10_000), w0 + Duration::from_millis(40)),
            Some(Duration::from_millis(60))
        );
        assert_eq!(c.wall_until(SimTime(-5), w0), Some(Duration::ZERO));
    }

    #[test]
    fn timers_fire_in_order_and_move_when_set_again() {
        let mut t = Timers::default();
        t.set(1, SimTime(300));
        t.set(2, SimTime(100));
        t.set(3, SimTime(200));
        t.set(1, SimTime(50)); // moved earlier
        t.cancel(3);
        assert_eq!(t.next(), Some(SimTime(50)));
        assert_eq!(t.due(SimTime(99)), vec![1]);
        assert_eq!(t.due(SimTime(1_000)), vec![2]);
        assert!(t.is_empty());
    }
}
