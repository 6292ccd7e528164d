//! What happened during a run, from what the bus carried: each robot's true trajectory (the
//! sim's ground truth) and distance, collisions, the lowest battery, and every booking change.

use std::collections::BTreeMap;

use serde::Serialize;
use umr_msgs::{BookingEvent, BookingStatus, Collision, Odometry, SimTime};

/// A robot's trajectory: polylines per floor (a floor change starts a new one).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Trajectory {
    pub segments: Vec<(i32, Vec<[f64; 2]>)>,
    pub distance_m: f64,
    last: Option<(i32, f64, f64)>,
}

/// Points closer than this to the last one are not kept (the distance still counts).
const KEEP_EVERY_M: f64 = 0.2;
/// A jump longer than this between two samples is not driving (an elevator ride, a reset).
const JUMP_M: f64 = 3.0;

impl Trajectory {
    pub fn add(&mut self, floor: i32, x: f64, y: f64) {
        match self.last {
            Some((f, lx, ly)) if f == floor => {
                let d = (x - lx).hypot(y - ly);
                if d > JUMP_M {
                    self.segments.push((floor, vec![[x, y]]));
                    self.last = Some((floor, x, y));
                } else if d >= KEEP_EVERY_M {
                    self.distance_m += d;
                    if let Some((_, seg)) = self.segments.last_mut() {
                        seg.push([x, y]);
                    }
                    self.last = Some((floor, x, y));
                }
            }
            _ => {
                self.segments.push((floor, vec![[x, y]]));
                self.last = Some((floor, x, y));
            }
        }
    }
}

/// Everything recorded.
#[derive(Debug, Default)]
pub struct Recorder {
    pub trajectories: BTreeMap<String, Trajectory>,
    pub collisions: Vec<(String, Collision)>,
    pub min_battery: BTreeMap<String, f64>,
    /// Each booking's changes, in order (booking id → (status, stamp, detail)).
    pub booking_history: BTreeMap<u64, Vec<(BookingStatus, SimTime, Option<String>)>>,
    pub first: Option<SimTime>,
    pub last: Option<SimTime>,
    pub prompts: Vec<(SimTime, String, String)>,
}

impl Recorder {
    pub fn clock(&mut self, now: SimTime) {
        self.first.get_or_insert(now);
        self.last = Some(now);
    }

    pub fn ground_truth(&mut self, robot: &str, odom: &Odometry) {
        self.trajectories.entry(robot.to_string()).or_default().add(
            odom.floor,
            odom.pose.x,
            odom.pose.y,
        );
    }

    pub fn collision(&mut self, robot: &str, c: Collision) {
        self.collisions.push((robot.to_string(), c));
    }

    pub fn battery(&mut self, robot: &str, charge: f64) {
        let e = self.min_battery.entry(robot.to_string()).or_insert(charge);
        *e = e.min(charge);
    }

    pub fn booking(&mut self, ev: &BookingEvent) {
        let h = self.booking_history.entry(ev.booking_id).or_default();
        if h.last().map(|(s, _, _)| *s) != Some(ev.status) {
            h.push((ev.status, ev.stamp, ev.detail.clone()));
        }
    }

    /// The last status seen for a booking.
    pub fn last_status(&self, id: u64) -> Option<BookingStatus> {
        self.booking_history
            .get(&id)
            .and_then(|h| h.last())
            .map(|(s, _, _)| *s)
    }

    pub fn total_distance_m(&self) -> f64 {
        self.trajectories.values().map(|t| t.distance_m).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectory_counts_driving_and_splits_at_floor_changes_and_jumps() {
        let mut t = Trajectory::default();
        for i in 0..=100 {
            t.add(7, i as f64 * 0.1, 0.0);
        }
        assert!((t.distance_m - 10.0).abs() < 0.11, "{}", t.distance_m);
        t.add(8, 10.0, 0.0);
        t.add(8, 10.5, 0.0);
        t.add(8, 30.0, 0.0); // a jump, not driving
        assert_eq!(t.segments.len(), 3);
        assert!((t.distance_m - 10.5).abs() < 0.11);
    }

    #[test]
    fn booking_history_keeps_changes_only() {
        let mut r = Recorder::default();
        let ev = |s| BookingEvent {
            booking_id: 1,
            user: "a".into(),
            status: s,
            robot: None,
            planned_start: None,
            planned_end: None,
            detail: None,
            stamp: SimTime(0),
        };
        r.booking(&ev(BookingStatus::Scheduled));
        r.booking(&ev(BookingStatus::Scheduled));
        r.booking(&ev(BookingStatus::Executing));
        assert_eq!(r.booking_history[&1].len(), 2);
        assert_eq!(r.last_status(1), Some(BookingStatus::Executing));
    }
}
