//! The director: what the scenario does when, as a core with no I/O. The runtime tells it the
//! sim time and what it sees on the bus (prompts on the robots' screens, where the robots are,
//! booking changes, what its own bookings got); it answers with [`Action`]s to carry out.

use std::collections::{BTreeMap, HashMap};

use umr_msgs::{BookingEvent, BookingStatus, LaunchCommand, SimCommand, SimTime, UiPress, UiShow};

use crate::file::{Scenario, When};

/// Something the runtime must do now.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Make booking `i` of the scenario (through the web API).
    Book(usize),
    /// Cancel the booking labelled so (through the web API, as its owner `user`);
    /// `booking_id` is `None` when it was never accepted.
    Cancel {
        label: String,
        user: String,
        booking_id: Option<u64>,
    },
    /// A person presses a button on a robot's screen.
    Press { robot: String, press: UiPress },
    /// A command to the sim.
    Sim(SimCommand),
    /// A command to the launcher.
    Process(LaunchCommand),
}

/// What the runtime saw.
#[derive(Debug, Clone, PartialEq)]
pub enum Observation {
    /// A prompt on a robot's screen.
    Prompt { robot: String, show: UiShow },
    /// Where a robot truly is.
    Pose {
        robot: String,
        floor: i32,
        x: f64,
        y: f64,
    },
    /// Which booking a robot is carrying out.
    RobotBooking {
        robot: String,
        booking_id: Option<u64>,
    },
    /// A booking changed.
    Booking(BookingEvent),
    /// Booking `i` of the scenario was accepted with this id.
    Booked { index: usize, booking_id: u64 },
}

#[derive(Debug, Clone)]
enum Ev {
    Book(usize),
    Cancel(String),
    Sim(SimCommand),
    Process(Vec<LaunchCommand>),
}

/// The timeline and the people.
#[derive(Debug)]
pub struct Director {
    scenario: Scenario,
    /// Events with a known time, sorted; `next` is the first not yet done.
    timed: Vec<(SimTime, Ev)>,
    next: usize,
    /// Events waiting for a booking to reach a status.
    waiting: Vec<(String, BookingStatus, f64, Ev)>,
    /// Events waiting for a robot to start a task: (robot, not before, delay, event).
    on_task: Vec<(String, SimTime, f64, Ev)>,
    /// Button presses people will make.
    presses: Vec<(SimTime, String, UiPress)>,
    poses: HashMap<String, (i32, f64, f64)>,
    robot_booking: HashMap<String, Option<u64>>,
    ids: BTreeMap<u64, String>,
    /// The label → booking id of every accepted booking.
    pub accepted: BTreeMap<String, u64>,
    /// Prompts seen, to log which were answered.
    pub prompts_seen: u32,
    pub prompts_answered: u32,
}

impl Director {
    pub fn new(scenario: Scenario) -> Director {
        let mut timed = Vec::new();
        let mut waiting = Vec::new();
        let mut on_task = Vec::new();
        let mut put = |when: &When, ev: Ev| match when {
            When::At(t) => timed.push((*t, ev)),
            When::OnStatus {
                booking,
                status,
                delay_s,
            } => waiting.push((booking.clone(), *status, *delay_s, ev)),
            When::OnTask {
                robot,
                not_before,
                delay_s,
            } => on_task.push((robot.clone(), *not_before, *delay_s, ev)),
        };
        for (i, b) in scenario.bookings.iter().enumerate() {
            put(&When::At(b.at), Ev::Book(i));
        }
        for c in &scenario.cancels {
            put(&c.when, Ev::Cancel(c.booking.clone()));
        }
        for s in &scenario.sim {
            put(&s.when, Ev::Sim(s.command.clone()));
        }
        for p in &scenario.processes {
            put(&p.when, Ev::Process(p.commands.clone()));
        }
        // Stable: events at the same time keep the file's order (bookings first).
        timed.sort_by_key(|(t, _)| *t);
        Director {
            scenario,
            timed,
            next: 0,
            waiting,
            on_task,
            presses: Vec::new(),
            poses: HashMap::new(),
            robot_booking: HashMap::new(),
            ids: BTreeMap::new(),
            accepted: BTreeMap::new(),
            prompts_seen: 0,
            prompts_answered: 0,
        }
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    pub fn observe(&mut self, now: SimTime, obs: Observation) {
        match obs {
            Observation::Pose { robot, floor, x, y } => {
                self.poses.insert(robot, (floor, x, y));
            }
            Observation::RobotBooking { robot, booking_id } => {
                let before = self.robot_booking.insert(robot.clone(), booking_id);
                let started = booking_id.is_some() && before.flatten() != booking_id;
                if started {
                    let ready = take_ready(&mut self.on_task, |r, not_before| {
                        r == robot && now >= *not_before
                    });
                    self.schedule(now, ready);
                }
            }
            Observation::Booked { index, booking_id } => {
                let label = self.scenario.bookings[index].label.clone();
                self.ids.insert(booking_id, label.clone());
                self.accepted.insert(label, booking_id);
            }
            Observation::Booking(ev) => {
                let Some(label) = self.ids.get(&ev.booking_id).cloned() else {
                    return;
                };
                let ready = take_ready(&mut self.waiting, |b, status| {
                    b == label && *status == ev.status
                });
                self.schedule(now, ready);
            }
            Observation::Prompt { robot, show } => self.on_prompt(now, robot, show),
        }
    }

    /// Events that became due at `now`, each after its delay.
    fn schedule(&mut self, now: SimTime, ready: Vec<(f64, Ev)>) {
        for (delay, e) in ready {
            self.insert_timed(now.plus_secs(delay), e);
        }
    }

    /// A prompt with buttons: the first rule that matches it says whether and how a person
    /// answers.
    fn on_prompt(&mut self, now: SimTime, robot: String, show: UiShow) {
        if show.buttons.is_empty() {
            return;
        }
        self.prompts_seen += 1;
        let Some(rule) = self.rule_for(&robot, &show) else {
            return;
        };
        if rule.ignore {
            return;
        }
        let button = rule
            .button
            .clone()
            .filter(|b| show.buttons.contains(b))
            .unwrap_or_else(|| show.buttons[0].clone());
        let at = now.plus_secs(rule.after_s);
        self.presses.push((
            at,
            robot,
            UiPress {
                prompt_id: show.prompt_id,
                button,
            },
        ));
    }

    fn insert_timed(&mut self, at: SimTime, ev: Ev) {
        let pos = self.next
            + self.timed[self.next..]
                .iter()
                .position(|(t, _)| *t > at)
                .unwrap_or(self.timed.len() - self.next);
        self.timed.insert(pos, (at, ev));
    }

    /// The first answer rule that matches this prompt on this robot.
    fn rule_for(&self, robot: &str, show: &UiShow) -> Option<&crate::file::AnswerRule> {
        self.scenario.answers.iter().find(|r| {
            if r.robot.as_deref().is_some_and(|x| x != robot) {
                return false;
            }
            if let Some(c) = &r.contains {
                if !show.text.to_lowercase().contains(&c.to_lowercase()) {
                    return false;
                }
            }
            if let Some(label) = &r.booking {
                let id = self.accepted.get(label);
                let current = self.robot_booking.get(robot).copied().flatten();
                if id.is_none() || current != id.copied() {
                    return false;
                }
            }
            if let Some((_, floor, x, y)) = &r.near {
                match self.poses.get(robot) {
                    Some((f, rx, ry)) if f == floor && (rx - x).hypot(ry - y) <= 4.0 => {}
                    _ => return false,
                }
            }
            true
        })
    }

    /// What booking `index`'s request got: its id when it was accepted.
    pub fn booked(&mut self, now: SimTime, index: usize, booking_id: Option<u64>) {
        if let Some(booking_id) = booking_id {
            self.observe(now, Observation::Booked { index, booking_id });
        }
    }

    /// What is due at `now`.
    pub fn poll(&mut self, now: SimTime) -> Vec<Action> {
        let mut out = Vec::new();
        while self.next < self.timed.len() && self.timed[self.next].0 <= now {
            match self.timed[self.next].1.clone() {
                Ev::Book(i) => out.push(Action::Book(i)),
                Ev::Cancel(label) => {
                    let user = self
                        .scenario
                        .bookings
                        .iter()
                        .find(|b| b.label == label)
                        .map(|b| b.user.clone())
                        .unwrap_or_default();
                    let booking_id = self.accepted.get(&label).copied();
                    out.push(Action::Cancel {
                        label,
                        user,
                        booking_id,
                    })
                }
                Ev::Sim(c) => out.push(Action::Sim(c)),
                Ev::Process(cs) => out.extend(cs.into_iter().map(Action::Process)),
            }
            self.next += 1;
        }
        let (due, later): (Vec<_>, Vec<_>) = std::mem::take(&mut self.presses)
            .into_iter()
            .partition(|(t, _, _)| *t <= now);
        self.presses = later;
        for (_, robot, press) in due {
            self.prompts_answered += 1;
            out.push(Action::Press { robot, press });
        }
        out
    }

    /// Whether every timed event has happened (waiting ones whose booking can no longer reach
    /// their status do not count).
    pub fn timeline_done(&self) -> bool {
        self.next >= self.timed.len()
    }

    /// The label of a booking id the scenario made.
    pub fn label_of(&self, id: u64) -> Option<&str> {
        self.ids.get(&id).map(String::as_str)
    }
}

/// Takes out of `waiting` (who, condition, delay, event) every event whose condition `ready`
/// says holds, in order: (delay, event).
fn take_ready<C>(
    waiting: &mut Vec<(String, C, f64, Ev)>,
    ready: impl Fn(&str, &C) -> bool,
) -> Vec<(f64, Ev)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < waiting.len() {
        let (who, condition, _, _) = &waiting[i];
        if ready(who, condition) {
            let (_, _, delay, e) = waiting.remove(i);
            out.push((delay, e));
        } else {
            i += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::file::test_scenario as scenario;

    const WATER: &str = r#"
[[book]]
label = "water"
at = "18:36"
user = "alice"
request = { kind = "transport", from = "7705", to = "7005", object = "a bottle of water", when = { asap = true } }

[[cancel]]
booking = "water"
on = "executing"
after_s = 30

[[answer]]
near = "7705"
after_s = 10

[[answer]]
ignore = true
"#;

    fn t(s: &str) -> SimTime {
        umr_interface::timefmt::parse_rfc3339(s).unwrap()
    }

    #[test]
    fn bookings_fire_at_their_time_and_cancels_follow_the_status() {
        let mut d = Director::new(scenario(WATER));
        assert!(d.poll(t("2026-12-14T18:35:30Z")).is_empty());
        assert_eq!(d.poll(t("2026-12-14T18:36:00Z")), vec![Action::Book(0)]);
        assert!(d.timeline_done());
        d.observe(
            t("2026-12-14T18:36:01Z"),
            Observation::Booked {
                index: 0,
                booking_id: 7,
            },
        );
        let ev = |status| BookingEvent {
            booking_id: 7,
            user: "alice".into(),
            status,
            robot: Some("cobot1".into()),
            planned_start: None,
            planned_end: None,
            detail: None,
            stamp: t("2026-12-14T18:40:00Z"),
        };
        d.observe(
            t("2026-12-14T18:37:00Z"),
            Observation::Booking(ev(BookingStatus::Scheduled)),
        );
        assert!(d.poll(t("2026-12-14T18:39:00Z")).is_empty());
        d.observe(
            t("2026-12-14T18:40:00Z"),
            Observation::Booking(ev(BookingStatus::Executing)),
        );
        assert!(!d.timeline_done());
        assert!(d.poll(t("2026-12-14T18:40:29Z")).is_empty());
        assert_eq!(
            d.poll(t("2026-12-14T18:40:30Z")),
            vec![Action::Cancel {
                label: "water".into(),
                user: "alice".into(),
                booking_id: Some(7),
            }]
        );
    }

    #[test]
    fn people_answer_near_the_place_and_ignore_elsewhere() {
        let mut d = Director::new(scenario(WATER));
        let b = umr_msgs::Pose::default();
        let _ = b;
        let show = UiShow {
            prompt_id: 3,
            text: "Please put a bottle of water on me and press Done".into(),
            speak: true,
            buttons: vec!["Done".into()],
        };
        // Far from 7705: the catch-all rule ignores it.
        d.observe(
            t("2026-12-14T18:40:00Z"),
            Observation::Pose {
                robot: "cobot1".into(),
                floor: 7,
                x: 0.0,
                y: 0.0,
            },
        );
        d.observe(
            t("2026-12-14T18:40:00Z"),
            Observation::Prompt {
                robot: "cobot1".into(),
                show: show.clone(),
            },
        );
        assert!(d
            .poll(t("2026-12-14T18:45:00Z"))
            .iter()
            .all(|a| !matches!(a, Action::Press { .. })));
        // At 7705: pressed 10 s later.
        let sc = d.scenario().clone();
        let (_, floor, x, y) = sc.answers[0].near.clone().unwrap();
        d.observe(
            t("2026-12-14T18:46:00Z"),
            Observation::Pose {
                robot: "cobot1".into(),
                floor,
                x,
                y,
            },
        );
        d.observe(
            t("2026-12-14T18:46:00Z"),
            Observation::Prompt {
                robot: "cobot1".into(),
                show,
            },
        );
        assert!(d.poll(t("2026-12-14T18:46:09Z")).is_empty());
        assert_eq!(
            d.poll(t("2026-12-14T18:46:10Z")),
            vec![Action::Press {
                robot: "cobot1".into(),
                press: UiPress {
                    prompt_id: 3,
                    button: "Done".into()
                }
            }]
        );
        assert_eq!(d.prompts_seen, 2);
        assert_eq!(d.prompts_answered, 1);
    }

    #[test]
    fn announcements_without_buttons_are_not_answered() {
        let mut d = Director::new(scenario("[[answer]]\nafter_s = 1\n"));
        d.observe(
            t("2026-12-14T18:40:00Z"),
            Observation::Prompt {
                robot: "cobot1".into(),
                show: UiShow {
                    prompt_id: 1,
                    text: "Going to 7705".into(),
                    speak: true,
                    buttons: vec![],
                },
            },
        );
        assert!(d.poll(t("2026-12-14T18:50:00Z")).is_empty());
    }

    #[test]
    fn an_event_on_a_robots_task_fires_once_at_its_first_task_after_the_time() {
        let mut d = Director::new(scenario(
            "[[sim]]\non_task_of = \"cobot2\"\nnot_before = \"18:40\"\nafter_s = 30\n\
             command = { command = \"set_battery\", robot = \"cobot2\", charge = 0.12 }\n",
        ));
        let busy = |d: &mut Director, at: &str, robot: &str, id: Option<u64>| {
            d.observe(
                t(at),
                Observation::RobotBooking {
                    robot: robot.into(),
                    booking_id: id,
                },
            )
        };
        // A task before the time, and another robot's task after it, do not count.
        busy(&mut d, "2026-12-14T18:38:00Z", "cobot2", Some(1));
        busy(&mut d, "2026-12-14T18:41:00Z", "cobot1", Some(2));
        // Still on the task begun before the time: not a new task.
        busy(&mut d, "2026-12-14T18:41:00Z", "cobot2", Some(1));
        assert!(d.poll(t("2026-12-14T18:50:00Z")).is_empty());
        busy(&mut d, "2026-12-14T18:51:00Z", "cobot2", None);
        busy(&mut d, "2026-12-14T18:52:00Z", "cobot2", Some(3));
        assert!(d.poll(t("2026-12-14T18:52:29Z")).is_empty());
        let set = Action::Sim(SimCommand::SetBattery {
            robot: "cobot2".into(),
            charge: 0.12,
        });
        assert_eq!(d.poll(t("2026-12-14T18:52:30Z")), vec![set]);
        // Once only.
        busy(&mut d, "2026-12-14T18:55:00Z", "cobot2", None);
        busy(&mut d, "2026-12-14T18:56:00Z", "cobot2", Some(4));
        assert!(d.poll(t("2026-12-14T19:00:00Z")).is_empty());
    }
}
