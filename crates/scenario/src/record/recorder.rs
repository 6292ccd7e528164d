//! Everything recorded of a run: trajectories, collisions (and whose doing each was),
//! localization errors against the ground truth, batteries, charging, robots' last statuses and
//! every booking change.

use std::collections::BTreeMap;

use umr_msgs::{BookingEvent, BookingStatus, Collision, Localization, Odometry, SimTime};

use super::trajectory::Trajectory;

/// Faster than this a robot counts as moving, m/s.
pub const MOVING_M_S: f64 = 0.05;

/// A localization is compared with a ground truth at most this far apart in time, seconds.
const TRUTH_FRESH_S: f64 = 0.25;

/// Everything recorded.
#[derive(Debug, Default)]
pub struct Recorder {
    pub trajectories: BTreeMap<String, Trajectory>,
    /// Each collision with the robot's speed then (m/s) and whether the robot was moving
    /// toward what it touched (its own doing).
    pub collisions: Vec<(String, Collision, f64, bool)>,
    /// Per robot: its last ground truth.
    truth: BTreeMap<String, Truth>,
    /// Per robot: how far its localization was from the truth, metres, each time it published
    /// one while moving.
    pub loc_errors: BTreeMap<String, Vec<f32>>,
    pub min_battery: BTreeMap<String, f64>,
    /// Per robot: the last charge its state reported.
    pub last_battery: BTreeMap<String, f64>,
    /// Per robot: the status of its last state, and when that came.
    pub last_status: BTreeMap<String, (umr_msgs::RobotStatus, SimTime)>,
    /// Per robot: when it began charging, each time (its state turned to charging).
    pub charging_from: BTreeMap<String, Vec<SimTime>>,
    /// Per robot: whether its last state said charging.
    charging: BTreeMap<String, bool>,
    /// Each booking's changes, in order (booking id → (status, stamp, detail)).
    pub booking_history: BTreeMap<u64, Vec<(BookingStatus, SimTime, Option<String>)>>,
    pub first: Option<SimTime>,
    pub last: Option<SimTime>,
    pub prompts: Vec<(SimTime, String, String)>,
}

/// A robot's true pose as the sim last published it: stamp, floor, position and velocity
/// (map frame).
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    pub stamp: SimTime,
    pub floor: i32,
    pub x: f64,
    pub y: f64,
    pub vx: f64,
    pub vy: f64,
}

impl Recorder {
    /// Robot `robot`'s last ground truth.
    pub fn truth(&self, robot: &str) -> Option<&Truth> {
        self.truth.get(robot)
    }

    pub fn clock(&mut self, now: SimTime) {
        self.first.get_or_insert(now);
        self.last = Some(now);
    }

    pub fn ground_truth(&mut self, robot: &str, odom: &Odometry) {
        // The twist is in the robot's frame.
        let (sin, cos) = odom.pose.theta.sin_cos();
        let (vx, vy) = (
            cos * odom.velocity.vx - sin * odom.velocity.vy,
            sin * odom.velocity.vx + cos * odom.velocity.vy,
        );
        self.truth.insert(
            robot.to_string(),
            Truth {
                stamp: odom.stamp,
                floor: odom.floor,
                x: odom.pose.x,
                y: odom.pose.y,
                vx,
                vy,
            },
        );
        self.trajectories.entry(robot.to_string()).or_default().add(
            odom.floor,
            odom.pose.x,
            odom.pose.y,
        );
    }

    /// A robot's localization: its error against the truth (moved on by the true velocity to
    /// the localization's stamp, at most `TRUTH_FRESH_S` apart), kept while the robot moves.
    pub fn localization(&mut self, robot: &str, loc: &Localization) {
        let Some(&Truth {
            stamp,
            floor,
            x,
            y,
            vx,
            vy,
        }) = self.truth.get(robot)
        else {
            return;
        };
        let dt = loc.stamp.secs_since(stamp);
        if floor != loc.floor || vx.hypot(vy) < MOVING_M_S || dt.abs() > TRUTH_FRESH_S {
            return;
        }
        let e = (loc.pose.x - (x + vx * dt)).hypot(loc.pose.y - (y + vy * dt));
        if e.is_finite() {
            self.loc_errors
                .entry(robot.to_string())
                .or_default()
                .push(e as f32);
        }
    }

    pub fn collision(&mut self, robot: &str, c: Collision) {
        let (x, y, vx, vy) = self
            .truth
            .get(robot)
            .map(|t| (t.x, t.y, t.vx, t.vy))
            .unwrap_or_default();
        let speed = vx.hypot(vy);
        let toward = (c.x - x) * vx + (c.y - y) * vy > 0.0;
        let own = speed > MOVING_M_S && toward;
        self.collisions.push((robot.to_string(), c, speed, own));
    }

    /// Collisions of the robot's own doing: it was moving (faster than 5 cm/s) toward what it
    /// touched. A person walking into a robot that stands, or into its side or back, is
    /// recorded but not counted.
    pub fn own_collisions(&self) -> usize {
        self.collisions.iter().filter(|c| c.3).count()
    }

    pub fn battery(&mut self, robot: &str, charge: f64) {
        let e = self.min_battery.entry(robot.to_string()).or_insert(charge);
        *e = e.min(charge);
        self.last_battery.insert(robot.to_string(), charge);
    }

    /// A robot's state said it is (or is not) charging, at `now`.
    pub fn charging(&mut self, robot: &str, charging: bool, now: SimTime) {
        let was = self.charging.insert(robot.to_string(), charging);
        if charging && was != Some(true) {
            self.charging_from
                .entry(robot.to_string())
                .or_default()
                .push(now);
        }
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
pub(super) mod tests {
    use super::*;

    /// The truth at t = 0 of a robot at (0, 0) on floor 7 facing north at `vx` m/s.
    pub(in crate::record) fn north(vx: f64) -> Odometry {
        Odometry {
            stamp: SimTime(0),
            floor: 7,
            pose: umr_msgs::Pose {
                x: 0.0,
                y: 0.0,
                theta: std::f64::consts::FRAC_PI_2,
            },
            velocity: umr_msgs::Twist {
                vx,
                vy: 0.0,
                omega: 0.0,
            },
        }
    }

    #[test]
    fn a_collision_is_the_robots_own_only_when_it_drives_into_it() {
        let mut r = Recorder::default();
        let hit = |x: f64, y: f64| Collision {
            stamp: SimTime(0),
            floor: 7,
            x,
            y,
            with: "person:p1".into(),
        };
        // Facing north at 0.5 m/s: a contact to the north is its own, to the south is not.
        r.ground_truth("r", &north(0.5));
        r.collision("r", hit(0.0, 0.3));
        r.collision("r", hit(0.0, -0.3));
        // Standing: never its own.
        r.ground_truth("r", &north(0.0));
        r.collision("r", hit(0.0, 0.3));
        assert_eq!(r.collisions.len(), 3);
        assert_eq!(r.own_collisions(), 1);
    }

    #[test]
    fn localization_error_is_taken_against_the_truth_at_its_stamp_while_moving() {
        let mut r = Recorder::default();
        // Truth at t = 0: (0, 0), facing north, 0.5 m/s.
        let loc = |ms: i64, x: f64, y: f64, floor: i32| Localization {
            stamp: SimTime(ms),
            floor,
            pose: umr_msgs::Pose { x, y, theta: 0.0 },
            std_xy_m: 0.0,
            std_theta_rad: 0.0,
            path: vec![],
        };
        r.ground_truth("r", &north(0.5));
        // 0.1 s later the truth is 0.05 m further north: an estimate there is exact; one 0.1 m
        // east of it is 0.1 m off.
        r.localization("r", &loc(100, 0.0, 0.05, 7));
        r.localization("r", &loc(100, 0.1, 0.05, 7));
        // Another floor, or a truth too old: not compared.
        r.localization("r", &loc(100, 0.0, 0.05, 6));
        r.localization("r", &loc(1000, 0.0, 0.5, 7));
        // Standing still: not compared.
        r.ground_truth("r", &north(0.0));
        r.localization("r", &loc(0, 1.0, 0.0, 7));
        let e = &r.loc_errors["r"];
        assert_eq!(e.len(), 2, "{e:?}");
        assert!(e[0].abs() < 1e-6 && (e[1] - 0.1).abs() < 1e-6, "{e:?}");
        let rep = crate::report::LocErrorReport::of(e).unwrap();
        assert_eq!(rep.samples, 2);
        assert!((rep.max_m - 0.1).abs() < 1e-6 && (rep.over_8cm_share - 0.5).abs() < 1e-9);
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
        // Charging: each start once.
        r.charging("c", false, SimTime(1));
        r.charging("c", true, SimTime(2));
        r.charging("c", true, SimTime(3));
        r.charging("c", false, SimTime(4));
        r.charging("c", true, SimTime(5));
        assert_eq!(r.charging_from["c"], vec![SimTime(2), SimTime(5)]);
        assert_eq!(r.last_status(1), Some(BookingStatus::Executing));
    }
}
