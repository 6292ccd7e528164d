//! What happened during a run, from what the bus carried: each robot's true trajectory (the
//! sim's ground truth) and distance, collisions, the lowest battery, and every booking change.

use std::collections::BTreeMap;

use serde::Serialize;
use umr_msgs::{BookingEvent, BookingStatus, Collision, Localization, Odometry, SimTime};

/// A robot's trajectory: polylines per floor (a floor change starts a new one).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Trajectory {
    pub segments: Vec<(i32, Vec<[f64; 2]>)>,
    pub distance_m: f64,
    last: Option<(i32, f64, f64)>,
}

/// Faster than this a robot counts as moving, m/s.
pub const MOVING_M_S: f64 = 0.05;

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

    /// The truth at t = 0 of a robot at (0, 0) on floor 7 facing north at `vx` m/s.
    fn north(vx: f64) -> Odometry {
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

    /// One sample on each watched key (and one on a key not watched): what the watch records,
    /// logs and tells the director, pinned.
    #[test]
    fn a_sample_on_each_watched_key_is_recorded_and_observed() {
        use umr_msgs::{encode, keys, ClockTick, RobotState, RobotStatus, UiShow};
        let sc = crate::file::test_scenario(
            "[[answer]]\nrobot = \"cobot1\"\nbutton = \"Done\"\nafter_s = 1\n",
        );
        let mut director = crate::director::Director::new(sc);
        let mut w = Watch {
            truth: Some(Default::default()),
            ..Watch::default()
        };
        let t0 = SimTime(1_797_273_000_000);
        let mut got = Vec::new();
        let mut put = |w: &mut Watch, key: &str, payload: Vec<u8>| {
            got.push(w.sample(t0, key, &payload, &mut director));
        };
        put(
            &mut w,
            keys::CLOCK,
            encode(&ClockTick {
                now: t0,
                rtf: 1.0,
                step: 1,
            }),
        );
        put(
            &mut w,
            keys::BOOKING_EVENTS,
            encode(&BookingEvent {
                booking_id: 3,
                user: "bob".into(),
                status: BookingStatus::Executing,
                robot: Some("cobot1".into()),
                planned_start: None,
                planned_end: None,
                detail: Some("on its way".into()),
                stamp: t0,
            }),
        );
        let mut odom = north(0.5);
        odom.stamp = t0;
        put(&mut w, &keys::robot_ground_truth("cobot1"), encode(&odom));
        put(
            &mut w,
            &keys::robot_localization("cobot1"),
            encode(&Localization {
                stamp: t0,
                floor: 7,
                pose: umr_msgs::Pose {
                    x: 0.1,
                    y: 0.0,
                    theta: 0.0,
                },
                std_xy_m: 0.0,
                std_theta_rad: 0.0,
                path: vec![],
            }),
        );
        put(
            &mut w,
            &keys::robot_collision("cobot1"),
            encode(&Collision {
                stamp: t0,
                floor: 7,
                x: 0.0,
                y: 0.3,
                with: "wall".into(),
            }),
        );
        put(
            &mut w,
            &keys::robot_state("cobot1"),
            encode(&RobotState {
                robot: "cobot1".into(),
                stamp: t0,
                floor: 7,
                pose: umr_msgs::Pose {
                    x: 0.0,
                    y: 0.0,
                    theta: 0.0,
                },
                battery: 0.4,
                status: RobotStatus::Charging,
                booking_id: Some(3),
                step: None,
                progress: None,
                path: vec![],
            }),
        );
        put(
            &mut w,
            &keys::robot_ui_show("cobot1"),
            encode(&UiShow {
                prompt_id: 9,
                text: "Please take the water".into(),
                speak: false,
                buttons: vec!["Done".into()],
            }),
        );
        put(&mut w, &keys::robot_odom("cobot1"), encode(&odom));
        put(&mut w, keys::SIM_STATS, b"{}".to_vec());
        assert_eq!(got[0], Some(t0));
        assert!(got[1..].iter().all(Option::is_none), "{got:?}");
        assert_eq!(director.prompts_seen, 1);
        let presses = director.poll(t0.plus_secs(2.0));
        let pinned = format!("{w:#?}\n{presses:#?}\n");
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/testdata/watch-samples.txt");
        if std::env::var_os("UMR_PIN_WRITE").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &pinned).unwrap();
        }
        let want = std::fs::read_to_string(&path).unwrap();
        assert!(pinned == want, "the watch changed; got:\n{pinned}");
        assert!(w.log.contains("collision cobot1 with wall"), "{}", w.log);
        assert_eq!(w.record.loc_errors["cobot1"].len(), 1);
        assert!(w.robots_at_rest(t0));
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

/// A localization is compared with a ground truth at most this far apart in time, seconds.
const TRUTH_FRESH_S: f64 = 0.25;

/// What a run watches on the bus, turned into records and the director's observations: one
/// place for both the process runner and the in-process one.
#[derive(Debug, Default)]
pub struct Watch {
    pub record: Recorder,
    /// Every action, prompt, booking change and collision, a line each.
    pub log: String,
    /// Per robot: whether its last state said it was at rest, and when that state came.
    rest: BTreeMap<String, (bool, SimTime)>,
    /// The robots' true trajectories with times, when something is checked against them
    /// (a booking followed live); `None` keeps nothing.
    pub truth: Option<crate::follow::Truth>,
}

/// A robot whose state stopped this long ago counts as at rest (it is offline).
const SILENT_S: f64 = 30.0;

/// The keys a run watches.
pub const WATCHED: [&str; 7] = [
    umr_msgs::keys::CLOCK,
    "umr/robot/*/ground_truth",
    "umr/robot/*/localization",
    "umr/robot/*/collision",
    umr_msgs::keys::ALL_ROBOT_STATES,
    "umr/robot/*/ui/show",
    umr_msgs::keys::BOOKING_EVENTS,
];

fn fmt(t: SimTime) -> String {
    umr_interface::timefmt::format_rfc3339(t)
}

impl Watch {
    /// One sample on a watched key. Returns the sim time if it was a clock tick.
    pub fn sample(
        &mut self,
        now: SimTime,
        key: &str,
        payload: &[u8],
        director: &mut crate::director::Director,
    ) -> Option<SimTime> {
        use crate::director::Observation;
        use umr_msgs::{decode, keys, ClockTick, RobotStatus, UiShow};
        let robot = key
            .strip_prefix("umr/robot/")
            .and_then(|k| k.split('/').next())
            .map(String::from);
        if key == keys::CLOCK {
            let t = decode::<ClockTick>(key, payload).ok()?;
            self.record.clock(t.now);
            return Some(t.now);
        }
        if key == keys::BOOKING_EVENTS {
            if let Ok(ev) = decode::<BookingEvent>(key, payload) {
                self.log += &format!(
                    "{} booking #{} {:?} {}{}\n",
                    fmt(now),
                    ev.booking_id,
                    ev.status,
                    ev.robot.as_deref().unwrap_or(""),
                    ev.detail
                        .as_ref()
                        .map(|d| format!(" ({d})"))
                        .unwrap_or_default()
                );
                self.record.booking(&ev);
                director.observe(now, Observation::Booking(ev));
            }
            return None;
        }
        let robot = robot?;
        if key.ends_with("/ground_truth") {
            if let Ok(o) = decode::<Odometry>(key, payload) {
                self.record.ground_truth(&robot, &o);
                if let Some(truth) = &mut self.truth {
                    truth.add(
                        &robot,
                        crate::follow::TruthPoint {
                            t: o.stamp,
                            floor: o.floor,
                            x: o.pose.x,
                            y: o.pose.y,
                        },
                    );
                }
                director.observe(
                    now,
                    Observation::Pose {
                        robot,
                        floor: o.floor,
                        x: o.pose.x,
                        y: o.pose.y,
                    },
                );
            }
        } else if key.ends_with("/localization") {
            if let Ok(l) = decode::<Localization>(key, payload) {
                self.record.localization(&robot, &l);
            }
        } else if key.ends_with("/collision") {
            if let Ok(c) = decode::<Collision>(key, payload) {
                self.log += &format!(
                    "{} collision {robot} with {} at ({:.1}, {:.1})\n",
                    fmt(now),
                    c.with,
                    c.x,
                    c.y
                );
                self.record.collision(&robot, c);
            }
        } else if key.ends_with("/state") {
            if let Ok(st) = decode::<umr_msgs::RobotState>(key, payload) {
                self.record.battery(&st.robot, st.battery);
                self.record
                    .last_status
                    .insert(st.robot.clone(), (st.status, now));
                self.record
                    .charging(&st.robot, st.status == RobotStatus::Charging, now);
                let rest = match st.status {
                    RobotStatus::Executing => false,
                    RobotStatus::Idle => st.step.is_none(),
                    RobotStatus::Charging | RobotStatus::Offline => true,
                };
                self.rest.insert(st.robot.clone(), (rest, now));
                director.observe(
                    now,
                    Observation::RobotBooking {
                        robot: st.robot.clone(),
                        booking_id: st.booking_id,
                    },
                );
            }
        } else if key.ends_with("/ui/show") {
            if let Ok(show) = decode::<UiShow>(key, payload) {
                self.log += &format!(
                    "{} {robot} shows {:?} {:?}\n",
                    fmt(now),
                    show.text,
                    show.buttons
                );
                self.record
                    .prompts
                    .push((now, robot.clone(), show.text.clone()));
                director.observe(now, Observation::Prompt { robot, show });
            }
        }
        None
    }

    /// Whether every robot is at rest: idle with nothing to do, charging, offline, or silent.
    pub fn robots_at_rest(&self, now: SimTime) -> bool {
        self.rest
            .values()
            .all(|(rest, at)| *rest || now.secs_since(*at) > SILENT_S)
    }
}

/// When a run is over: the end time, or everything done and settled.
#[derive(Debug, Default)]
pub struct Ending {
    settled_at: Option<SimTime>,
}

impl Ending {
    /// `Some(why)` once the run should end.
    pub fn check(
        &mut self,
        now: SimTime,
        sc: &crate::file::Scenario,
        director: &crate::director::Director,
        watch: &Watch,
    ) -> Option<String> {
        if now >= sc.end {
            return Some(format!("reached the end time {}", fmt(sc.end)));
        }
        let all_over = director.timeline_done()
            && director
                .accepted
                .values()
                .all(|id| watch.record.last_status(*id).is_some_and(|s| s.is_final()))
            && watch.robots_at_rest(now);
        if all_over {
            let t = *self.settled_at.get_or_insert(now);
            if now.secs_since(t) >= sc.settle_s {
                return Some("every booking is over and the robots are at rest".into());
            }
        } else {
            self.settled_at = None;
        }
        None
    }
}
