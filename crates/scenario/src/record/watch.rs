//! What a run watches on the bus, and how each sample is taken in: recorded, logged, and told to
//! the director as an observation. One place for both the process runner and the in-process
//! one.

use std::collections::BTreeMap;

use umr_msgs::{
    decode, keys, BookingEvent, ClockTick, Collision, Localization, Odometry, RobotState,
    RobotStatus, SimTime, UiShow,
};

use super::recorder::Recorder;
use crate::director::{Director, Observation};
use crate::follow::TruthPoint;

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
    keys::CLOCK,
    keys::ALL_GROUND_TRUTHS,
    keys::ALL_LOCALIZATIONS,
    keys::ALL_COLLISIONS,
    keys::ALL_ROBOT_STATES,
    keys::ALL_UI_SHOWS,
    keys::BOOKING_EVENTS,
];

/// Which of a robot's watched keys a sample came on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RobotTopic {
    GroundTruth,
    Localization,
    Collision,
    State,
    UiShow,
}

impl RobotTopic {
    /// The robot and the topic of a key of [`WATCHED`]; `None` for any other key.
    pub(crate) fn of(key: &str) -> Option<(&str, RobotTopic)> {
        let robot = keys::robot_id_of(key)?;
        let topic = [
            (keys::robot_ground_truth(robot), RobotTopic::GroundTruth),
            (keys::robot_localization(robot), RobotTopic::Localization),
            (keys::robot_collision(robot), RobotTopic::Collision),
            (keys::robot_state(robot), RobotTopic::State),
            (keys::robot_ui_show(robot), RobotTopic::UiShow),
        ]
        .into_iter()
        .find(|(k, _)| k == key)?
        .1;
        Some((robot, topic))
    }
}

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
        director: &mut Director,
    ) -> Option<SimTime> {
        if key == keys::CLOCK {
            let t = decode::<ClockTick>(key, payload).ok()?;
            self.record.clock(t.now);
            return Some(t.now);
        }
        if key == keys::BOOKING_EVENTS {
            if let Ok(ev) = decode::<BookingEvent>(key, payload) {
                self.booking_event(now, ev, director);
            }
            return None;
        }
        let (robot, topic) = RobotTopic::of(key)?;
        let robot = robot.to_string();
        match topic {
            RobotTopic::GroundTruth => {
                if let Ok(o) = decode::<Odometry>(key, payload) {
                    self.ground_truth(now, robot, &o, director);
                }
            }
            RobotTopic::Localization => {
                if let Ok(l) = decode::<Localization>(key, payload) {
                    self.record.localization(&robot, &l);
                }
            }
            RobotTopic::Collision => {
                if let Ok(c) = decode::<Collision>(key, payload) {
                    self.collision(now, &robot, c);
                }
            }
            RobotTopic::State => {
                if let Ok(st) = decode::<RobotState>(key, payload) {
                    self.robot_state(now, st, director);
                }
            }
            RobotTopic::UiShow => {
                if let Ok(show) = decode::<UiShow>(key, payload) {
                    self.prompt(now, robot, show, director);
                }
            }
        }
        None
    }

    /// A booking changed.
    fn booking_event(&mut self, now: SimTime, ev: BookingEvent, director: &mut Director) {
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

    /// Where `robot` truly is: recorded, kept with its time if followers are checked, and told
    /// to the director (people answer near a place).
    fn ground_truth(&mut self, now: SimTime, robot: String, o: &Odometry, director: &mut Director) {
        self.record.ground_truth(&robot, o);
        if let Some(truth) = &mut self.truth {
            truth.add(
                &robot,
                TruthPoint {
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

    fn collision(&mut self, now: SimTime, robot: &str, c: Collision) {
        self.log += &format!(
            "{} collision {robot} with {} at ({:.1}, {:.1})\n",
            fmt(now),
            c.with,
            c.x,
            c.y
        );
        self.record.collision(robot, c);
    }

    /// A robot manager's state: its battery, status and charging, whether it is at rest, and
    /// which booking it carries out.
    fn robot_state(&mut self, now: SimTime, st: RobotState, director: &mut Director) {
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
                robot: st.robot,
                booking_id: st.booking_id,
            },
        );
    }

    /// What a robot's screen shows (and asks).
    fn prompt(&mut self, now: SimTime, robot: String, show: UiShow, director: &mut Director) {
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

    /// Whether every robot is at rest: idle with nothing to do, charging, offline, or silent.
    pub fn robots_at_rest(&self, now: SimTime) -> bool {
        self.rest
            .values()
            .all(|(rest, at)| *rest || now.secs_since(*at) > SILENT_S)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One sample on each watched key at `t0`, then two on keys not watched (a robot's odometry,
    /// the sim's counters): (key, payload).
    fn one_of_each(t0: SimTime) -> Vec<(String, Vec<u8>)> {
        use umr_msgs::{encode, BookingStatus};
        let mut samples = Vec::new();
        let mut put = |key: &str, payload: Vec<u8>| samples.push((key.to_string(), payload));
        put(
            keys::CLOCK,
            encode(&ClockTick {
                now: t0,
                rtf: 1.0,
                step: 1,
            }),
        );
        put(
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
        let mut odom = super::super::recorder::tests::north(0.5);
        odom.stamp = t0;
        put(&keys::robot_ground_truth("cobot1"), encode(&odom));
        put(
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
            &keys::robot_ui_show("cobot1"),
            encode(&UiShow {
                prompt_id: 9,
                text: "Please take the water".into(),
                speak: false,
                buttons: vec!["Done".into()],
            }),
        );
        put(&keys::robot_odom("cobot1"), encode(&odom));
        put(keys::SIM_STATS, b"{}".to_vec());
        samples
    }

    /// One sample on each watched key (and one on a key not watched): what the watch records,
    /// logs and tells the director, pinned.
    #[test]
    fn a_sample_on_each_watched_key_is_recorded_and_observed() {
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
        for (key, payload) in one_of_each(t0) {
            got.push(w.sample(t0, &key, &payload, &mut director));
        }
        assert_eq!(got[0], Some(t0));
        assert!(got[1..].iter().all(Option::is_none), "{got:?}");
        assert_eq!(director.prompts_seen, 1);
        let presses = director.poll(t0.plus_secs(2.0));
        let pinned = format!("{w:#?}\n{presses:#?}\n");
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("src/record/testdata/watch-samples.txt");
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
    fn a_robot_topic_is_told_from_its_key() {
        assert_eq!(
            RobotTopic::of(&keys::robot_ui_show("cobot2")),
            Some(("cobot2", RobotTopic::UiShow))
        );
        assert_eq!(
            RobotTopic::of("umr/robot/cobot2/state"),
            Some(("cobot2", RobotTopic::State))
        );
        for other in [
            keys::robot_odom("cobot2"),
            keys::robot_plan_status("cobot2"),
            keys::schedule("cobot2"),
            keys::CLOCK.to_string(),
        ] {
            assert_eq!(RobotTopic::of(&other), None, "{other}");
        }
    }
}
