//! The planner's core driven with scripted navigation, people and battery.

use std::collections::BTreeMap;

use serde::Serialize;
use umr_agent::Output;

use super::*;

const R: &str = "cobot2";

fn site() -> Site {
    crate::site::fixture()
}

fn goto(room: &str) -> TaskSpec {
    TaskSpec::GoToRoom { room: room.into() }
}

fn transport(from: &str, to: &str) -> TaskSpec {
    TaskSpec::Transport {
        from: from.into(),
        to: to.into(),
        object: "a bottle of water".into(),
    }
}

/// The planner and a scripted world around it.
struct World {
    p: BehaviorPlanner,
    now: SimTime,
    out: Vec<Output>,
    timers: BTreeMap<u64, SimTime>,
    keys: Keys,
    x: f64,
}

impl World {
    fn new() -> Self {
        Self::with(PlannerConfig::new(R, "dock-7"))
    }

    fn with(cfg: PlannerConfig) -> Self {
        cfg.validate().unwrap();
        let mut w = World {
            p: BehaviorPlanner::new(cfg, site()),
            now: SimTime(1_000_000),
            out: vec![],
            timers: BTreeMap::new(),
            keys: Keys::new(R),
            x: 0.0,
        };
        w.input(Input::Start);
        w.drive(0.0);
        w
    }

    fn input(&mut self, input: Input) -> Outputs {
        let mut out = Outputs::new();
        self.p.handle(self.now, input, &mut out);
        for o in &out.0 {
            match o {
                Output::SetTimer { id, at } => {
                    self.timers.insert(*id, *at);
                }
                Output::CancelTimer { id } => {
                    self.timers.remove(id);
                }
                _ => {}
            }
        }
        self.out.extend(out.0.iter().cloned());
        out
    }

    fn send<T: Serialize>(&mut self, key: &str, msg: &T) -> Outputs {
        self.input(Input::Message {
            key: key.to_string(),
            payload: umr_msgs::encode(msg),
        })
    }

    /// Lets `secs` of simulated time pass, firing due timers in order.
    fn wait(&mut self, secs: f64) {
        let end = self.now.plus_secs(secs);
        while let Some((&id, &at)) = self
            .timers
            .iter()
            .filter(|(_, at)| **at <= end)
            .min_by_key(|(id, at)| (**at, **id))
        {
            self.timers.remove(&id);
            self.now = self.now.max(at);
            self.input(Input::Timer { id });
        }
        self.now = end;
    }

    fn start(&mut self, booking_id: u64, spec: TaskSpec, user: &str) -> Outputs {
        let cmd = TaskCommand::Start {
            booking_id,
            spec,
            user: user.into(),
            planned_start: self.now,
            planned_end: self.now.plus_secs(600.0),
        };
        let key = self.keys.command.clone();
        self.send(&key, &cmd)
    }

    fn abort(&mut self, booking_id: u64) -> Outputs {
        let key = self.keys.command.clone();
        self.send(
            &key,
            &TaskCommand::Abort {
                booking_id,
                reason: "cancelled by alice".into(),
            },
        )
    }

    fn published<T: serde::de::DeserializeOwned>(&self, key: &str) -> Vec<T> {
        Outputs(self.out.clone()).published(key)
    }

    fn events(&self) -> Vec<TaskEvent> {
        self.published(&self.keys.event)
    }

    fn shows(&self) -> Vec<UiShow> {
        self.published(&self.keys.ui_show)
    }

    fn texts(&self) -> Vec<String> {
        self.shows().into_iter().map(|s| s.text).collect()
    }

    fn nav(&self) -> Vec<NavCommand> {
        self.published(&self.keys.nav_goal)
    }

    /// The last goal sent: (id, target, speed cap).
    fn goal(&self) -> (u64, NavTarget, Option<f64>) {
        self.nav()
            .into_iter()
            .rev()
            .find_map(|c| match c {
                NavCommand::Go {
                    goal_id,
                    target,
                    max_speed,
                    ..
                } => Some((goal_id, target, max_speed)),
                NavCommand::Cancel { .. } => None,
            })
            .expect("a navigation goal")
    }

    fn goal_name(&self) -> String {
        match self.goal().1 {
            NavTarget::Location { name } => name,
            NavTarget::Pose { floor, pose } => format!("pose {floor} {} {}", pose.x, pose.y),
        }
    }

    fn nav_status(&mut self, state: NavState) -> Outputs {
        let status = NavStatus {
            goal_id: self.goal().0,
            stamp: self.now,
            state,
        };
        let key = self.keys.nav_status.clone();
        self.send(&key, &status)
    }

    /// Drives `metres` (odometry on the current floor) over `secs`, then arrives.
    fn drive_and_arrive(&mut self, metres: f64, secs: f64) -> Outputs {
        let steps = 10;
        for _ in 0..steps {
            self.wait(secs / f64::from(steps));
            self.drive(metres / f64::from(steps));
        }
        self.nav_status(NavState::Arrived)
    }

    /// Moves the robot `metres` along x and reports it by odometry.
    fn drive(&mut self, metres: f64) {
        {
            self.x += metres;
            let odom = Odometry {
                stamp: self.now,
                floor: self.p.floor(),
                pose: Pose {
                    x: self.x,
                    y: 0.0,
                    theta: 0.0,
                },
                velocity: Twist::default(),
            };
            let key = self.keys.odom.clone();
            self.send(&key, &odom);
        }
    }

    fn prompt(&self) -> UiShow {
        self.shows()
            .into_iter()
            .rev()
            .find(|s| !s.buttons.is_empty())
            .expect("a prompt with buttons")
    }

    fn press(&mut self, button: &str) -> Outputs {
        let press = UiPress {
            prompt_id: self.prompt().prompt_id,
            button: button.into(),
        };
        let key = self.keys.ui_press.clone();
        self.send(&key, &press)
    }

    /// Presses Done on prompt `prompt_id`.
    fn press_prompt(&mut self, prompt_id: u64) -> Outputs {
        let press = UiPress {
            prompt_id,
            button: "Done".into(),
        };
        let key = self.keys.ui_press.clone();
        self.send(&key, &press)
    }

    fn battery(&mut self, charge: f64, charging: bool) -> Outputs {
        let key = self.keys.battery.clone();
        let b = BatteryState {
            stamp: self.now,
            charge,
            charging,
        };
        self.send(&key, &b)
    }

    fn arrive_floor(&mut self, floor: i32) -> Outputs {
        let key = self.keys.elevator.clone();
        self.send(
            &key,
            &ElevatorRide::Arrived {
                elevator: "A".into(),
                floor,
            },
        )
    }

    fn teleop(&mut self, user: &str, command: Teleop) -> Outputs {
        let key = self.keys.teleop.clone();
        self.send(
            &key,
            &TeleopRequest {
                user: user.into(),
                command,
            },
        )
    }

    fn status(&self) -> PlanStatus {
        self.p.status(self.now)
    }

    fn wait_kind(&self) -> &'static str {
        match &self.p.phase {
            Phase::Idle => "idle",
            Phase::Charging => "charging",
            Phase::Run(run) => match run.wait {
                Wait::Nothing => "nothing",
                Wait::Nav { .. } => "nav",
                Wait::Ask { .. } => "ask",
                Wait::Ride { .. } => "ride",
                Wait::HandOver { .. } => "handover",
                Wait::Help { .. } => "help",
            },
        }
    }

    /// Answers whatever the robot waits for the way a helpful world would.
    fn respond(&mut self) {
        match self.wait_kind() {
            "nav" => {
                self.drive_and_arrive(10.0, 20.0);
            }
            "ask" | "help" => {
                self.press("Done");
            }
            "ride" => {
                let to = match &self.p.phase {
                    Phase::Run(run) => match run.wait {
                        Wait::Ride { to_floor, .. } => to_floor,
                        _ => unreachable!(),
                    },
                    _ => unreachable!(),
                };
                self.arrive_floor(to);
            }
            "handover" => {
                self.teleop("alice", Teleop::Release);
            }
            other => panic!("nothing to respond to: {other}"),
        }
    }

    /// Responds until the robot is idle again, at most `n` times.
    fn run_to_idle(&mut self, n: usize) {
        for _ in 0..n {
            if matches!(self.wait_kind(), "idle" | "charging") {
                return;
            }
            self.respond();
        }
        panic!("still {} after {n} responses", self.wait_kind());
    }

    fn failure(&self) -> Option<(u64, FailureReason, String)> {
        self.events().into_iter().find_map(|e| match e {
            TaskEvent::Failed {
                booking_id,
                reason,
                detail,
                ..
            } => Some((booking_id, reason, detail)),
            _ => None,
        })
    }

    /// Whether each navigation leg reported so far arrived.
    fn legs(&self) -> Vec<bool> {
        self.events()
            .into_iter()
            .filter_map(|e| match e {
                TaskEvent::Leg { arrived, .. } => Some(arrived),
                _ => None,
            })
            .collect()
    }

    fn done(&self) -> Option<(u64, f64)> {
        self.events().into_iter().find_map(|e| match e {
            TaskEvent::Done {
                booking_id,
                distance_m,
                ..
            } => Some((booking_id, distance_m)),
            _ => None,
        })
    }
}

#[test]
fn running_example_step_by_step() {
    let mut w = World::new();
    w.start(7, transport("7705", "7005"), "alice");
    // 3. It navigates to 7705 while showing and speaking the goal.
    assert!(matches!(
        w.events()[0],
        TaskEvent::Accepted { booking_id: 7, .. }
    ));
    let first = &w.shows()[0];
    assert_eq!(
        first.text,
        "Going to 7705 to pick up a bottle of water and bring it to 7005"
    );
    assert!(first.speak && first.buttons.is_empty());
    assert_eq!(w.goal_name(), "7705");
    let s = w.status();
    assert_eq!((s.mode, s.booking_id), (PlanMode::Executing, Some(7)));
    assert_eq!(s.step.as_deref(), Some("navigate to 7705"));
    assert_eq!(
        s.progress.as_deref(),
        Some("Going to 7705 to pick up a bottle of water and bring it to 7005")
    );
    // 4. On arrival it shows and speaks the ask, with a Done button, and waits.
    w.drive_and_arrive(30.0, 60.0);
    let ask = w.prompt();
    assert_eq!(ask.text, "Please place a bottle of water on me to deliver");
    assert_eq!(ask.buttons, ["Done"]);
    assert!(ask.speak);
    let goals_before = w.nav().len();
    w.wait(30.0);
    assert_eq!(w.nav().len(), goals_before, "it waits for the press");
    // 5. Once Done is pressed, it navigates to 7005.
    w.press("Done");
    assert_eq!(w.goal_name(), "7005");
    // 6. On arrival: the release ask.
    w.drive_and_arrive(20.0, 40.0);
    let ask = w.prompt();
    assert_eq!(ask.text, "Please press 'Done' to release me from my task");
    assert_eq!(ask.buttons, ["Done"]);
    assert!(w.done().is_none());
    // 7. The press completes the task; the robot goes home.
    w.press("Done");
    let (booking, distance) = w.done().expect("done");
    assert_eq!(booking, 7);
    assert!((distance - 50.0).abs() < 1e-9, "{distance}");
    assert_eq!(w.goal_name(), "dock-7");
    assert_eq!(w.status().mode, PlanMode::Homing);
    assert_eq!(w.texts().last().unwrap(), "Going home");
    w.drive_and_arrive(5.0, 10.0);
    assert_eq!(w.status().mode, PlanMode::Idle);

    // Every step was reported, in order, with its description.
    let steps: Vec<String> = w
        .events()
        .into_iter()
        .filter_map(|e| match e {
            TaskEvent::Step {
                description,
                index,
                total,
                ..
            } => {
                assert_eq!(total, 6);
                Some(format!("{index} {description}"))
            }
            _ => None,
        })
        .collect();
    assert_eq!(
        steps,
        [
            "0 say: Going to 7705 to pick up a bottle of water and bring it to 7005",
            "1 navigate to 7705",
            "2 ask: Please place a bottle of water on me to deliver",
            "3 say: Going to 7005 to deliver a bottle of water",
            "4 navigate to 7005",
            "5 ask: Please press 'Done' to release me from my task",
        ]
    );
    // One leg event per navigation leg of the task, with its distance and time.
    let legs: Vec<(f64, f64, bool)> = w
        .events()
        .into_iter()
        .filter_map(|e| match e {
            TaskEvent::Leg {
                distance_m,
                duration_s,
                arrived,
                ..
            } => Some((distance_m, duration_s, arrived)),
            _ => None,
        })
        .collect();
    assert_eq!(legs.len(), 2);
    assert!((legs[0].0 - 30.0).abs() < 1e-9 && (legs[0].1 - 60.0).abs() < 1e-6 && legs[0].2);
    assert!((legs[1].0 - 20.0).abs() < 1e-9 && (legs[1].1 - 40.0).abs() < 1e-6 && legs[1].2);
}

#[test]
fn go_to_room() {
    let mut w = World::new();
    w.start(1, goto("7412"), "bob");
    assert_eq!(w.texts(), ["Going to 7412"]);
    assert_eq!(w.goal_name(), "7412");
    w.drive_and_arrive(12.0, 20.0);
    assert_eq!(w.texts()[1], "I have arrived at 7412");
    assert_eq!(w.done().map(|d| d.0), Some(1));
    assert_eq!(w.goal_name(), "dock-7");
}

#[test]
fn deliver_message_speaks_it_and_waits_for_acknowledgement() {
    let mut w = World::new();
    let message = "The seminar moved to 4 PM.";
    let spec = TaskSpec::DeliverMessage {
        room: "7412".into(),
        message: message.into(),
    };
    w.start(2, spec, "bob");
    assert_eq!(w.texts()[0], "Going to 7412 to deliver a message");
    w.drive_and_arrive(12.0, 20.0);
    let ask = w.prompt();
    assert_eq!(
        ask.text,
        "I have a message for you: The seminar moved to 4 PM. Please press 'Done' to confirm you got it"
    );
    assert!(ask.speak);
    assert!(ask.text.contains(message));
    assert!(w.done().is_none());
    w.press("Done");
    assert_eq!(w.done().map(|d| d.0), Some(2));
}

#[test]
fn escort_walks_at_the_visitors_pace() {
    let mut w = World::new();
    let spec = TaskSpec::Escort {
        from: "7705".into(),
        to: "7005".into(),
    };
    w.start(3, spec, "bob");
    assert_eq!(
        w.goal().2,
        None,
        "the robot drives to the visitor at full speed"
    );
    w.drive_and_arrive(10.0, 15.0);
    assert!(w.prompt().text.contains("follow me"));
    w.press("Done");
    assert_eq!(w.texts().last().unwrap(), "Please follow me to 7005");
    let (_, target, speed) = w.goal();
    assert_eq!(
        target,
        NavTarget::Location {
            name: "7005".into()
        }
    );
    assert_eq!(speed, Some(0.5));
    w.drive_and_arrive(20.0, 40.0);
    assert_eq!(w.texts().last().unwrap(), "Going home");
    assert!(w.texts().contains(&"We have arrived at 7005".to_string()));
    assert_eq!(w.done().map(|d| d.0), Some(3));
}

fn telepresence() -> (World, u64) {
    let mut w = World::new();
    let spec = TaskSpec::Telepresence {
        room: "7705".into(),
        duration_s: 600,
    };
    w.start(4, spec, "alice");
    w.drive_and_arrive(10.0, 20.0);
    assert_eq!(w.status().mode, PlanMode::Teleop);
    assert_eq!(
        w.texts().last().unwrap(),
        "alice is now driving me by telepresence"
    );
    let goals = w.nav().len() as u64;
    (w, goals)
}

#[test]
fn telepresence_passes_the_owners_commands_through_until_release() {
    let (mut w, _) = telepresence();
    let drive = Twist {
        vx: 0.3,
        vy: 0.0,
        omega: 0.1,
    };
    let out = w.teleop("alice", Teleop::Drive { twist: drive });
    let drives: Vec<TeleopDrive> = out.published(&w.keys.nav_teleop);
    assert_eq!(drives.len(), 1);
    assert_eq!(drives[0].twist, drive);
    assert_eq!(drives[0].hold_s, 0.5);

    w.teleop(
        "alice",
        Teleop::GoTo {
            floor: 7,
            x: 3.0,
            y: 4.0,
        },
    );
    assert_eq!(w.goal_name(), "pose 7 3 4");
    // Driving by hand cancels the click goal.
    let goal = w.goal().0;
    let out = w.teleop("alice", Teleop::Drive { twist: drive });
    assert!(out
        .published::<NavCommand>(&w.keys.nav_goal)
        .contains(&NavCommand::Cancel { goal_id: goal }));
    // A point on another floor is refused on the screen.
    let goals = w.nav().len();
    w.teleop(
        "alice",
        Teleop::GoTo {
            floor: 5,
            x: 1.0,
            y: 1.0,
        },
    );
    assert_eq!(w.nav().len(), goals);

    let out = w.teleop(
        "alice",
        Teleop::Say {
            text: "Hello from afar".into(),
        },
    );
    let shown: Vec<UiShow> = out.published(&w.keys.ui_show);
    assert_eq!(shown[0].text, "Hello from afar");
    assert!(shown[0].speak);
    assert!(w.done().is_none());

    w.teleop("alice", Teleop::Release);
    assert_eq!(w.done().map(|d| d.0), Some(4));
    assert_eq!(w.goal_name(), "dock-7");
    assert_eq!(w.status().mode, PlanMode::Homing);
}

#[test]
fn telepresence_ends_when_the_slot_does() {
    let (mut w, _) = telepresence();
    w.wait(599.0);
    assert!(w.done().is_none());
    w.wait(2.0);
    assert_eq!(w.done().map(|d| d.0), Some(4));
    assert!(w
        .texts()
        .contains(&"The telepresence session is over".to_string()));
    assert_eq!(w.goal_name(), "dock-7");
}

#[test]
fn teleop_from_anyone_else_is_ignored() {
    let (mut w, goals) = telepresence();
    let drive = Twist {
        vx: 1.0,
        vy: 0.0,
        omega: 0.0,
    };
    for cmd in [
        Teleop::Drive { twist: drive },
        Teleop::GoTo {
            floor: 7,
            x: 1.0,
            y: 1.0,
        },
        Teleop::Say {
            text: "I am not alice".into(),
        },
        Teleop::Release,
    ] {
        let out = w.teleop("mallory", cmd);
        assert!(out.published::<TeleopDrive>(&w.keys.nav_teleop).is_empty());
        assert!(out.published::<NavCommand>(&w.keys.nav_goal).is_empty());
        assert!(out.published::<UiShow>(&w.keys.ui_show).is_empty());
    }
    assert_eq!(w.nav().len() as u64, goals);
    assert_eq!(w.status().mode, PlanMode::Teleop);
    // And outside a session even the owner cannot drive.
    let mut w = World::new();
    let out = w.teleop("alice", Teleop::Drive { twist: drive });
    assert!(out.published::<TeleopDrive>(&w.keys.nav_teleop).is_empty());
}

#[test]
fn two_floor_transport_rides_the_elevator() {
    let mut w = World::new();
    w.start(9, transport("7705", "5101"), "alice");
    w.drive_and_arrive(10.0, 20.0);
    w.press("Done"); // the object is on board
    assert_eq!(w.goal_name(), "lobby-A-7");
    w.drive_and_arrive(10.0, 20.0);
    let ask = w.prompt();
    assert_eq!(
        ask.text,
        "Please press the down button of the elevator for me, then press 'Done'"
    );
    w.press("Done");
    assert_eq!(w.goal_name(), "pose 7 10 2", "into the car");
    w.drive_and_arrive(2.0, 5.0);
    assert_eq!(
        w.prompt().text,
        "Please press the button for floor 5 for me, and press 'Done' when we are on floor 5"
    );
    let out = w.press("Done");
    let rides: Vec<ElevatorRide> = out.published(&w.keys.elevator);
    assert_eq!(
        rides,
        [ElevatorRide::Request {
            elevator: "A".into(),
            from_floor: 7,
            to_floor: 5
        }]
    );
    // A wrong floor does not move it on.
    w.arrive_floor(6);
    assert_eq!(w.wait_kind(), "ride");
    w.arrive_floor(5);
    assert_eq!(w.p.floor(), 5);
    assert_eq!(w.goal_name(), "lobby-A-5", "out of the car");
    w.drive_and_arrive(2.0, 5.0);
    assert_eq!(w.goal_name(), "5101");
    w.drive_and_arrive(15.0, 30.0);
    w.press("Done");
    assert_eq!(w.done().map(|d| d.0), Some(9));
    // Home is on floor 7: back through the elevator, going up.
    assert_eq!(w.goal_name(), "lobby-A-5");
    w.drive_and_arrive(15.0, 30.0);
    assert!(w.prompt().text.contains("up button"));
    w.run_to_idle(20);
    assert_eq!(w.p.floor(), 7);
    assert_eq!(
        w.nav()
            .into_iter()
            .filter(|c| matches!(c, NavCommand::Go { .. }))
            .count(),
        9
    );
    let texts = w.texts();
    for expected in [
        "Going to the elevator to get to floor 5",
        "Going into the elevator",
        "Riding elevator A to floor 5",
        "Going out of the elevator",
        "Going to 5101 to deliver a bottle of water",
        "Going to the elevator to get to floor 7",
    ] {
        assert!(
            texts.contains(&expected.to_string()),
            "missing {expected:?} in {texts:#?}"
        );
    }
}

#[test]
fn an_unanswered_ask_fails_with_no_response_and_goes_home() {
    let mut w = World::new();
    w.start(5, transport("7705", "7005"), "alice");
    w.drive_and_arrive(10.0, 20.0);
    w.wait(119.0);
    assert!(w.failure().is_none());
    w.wait(2.0);
    let (b, reason, detail) = w.failure().unwrap();
    assert_eq!((b, reason), (5, FailureReason::NoResponse));
    assert!(detail.contains("120 s"), "{detail}");
    assert_eq!(w.goal_name(), "dock-7");
    assert_eq!(
        w.texts().last().unwrap(),
        "Nobody answered, so I am stopping this task. Going home"
    );
    // A late press of the old prompt does nothing.
    let late = w.press("Done");
    assert!(late.published::<NavCommand>(&w.keys.nav_goal).is_empty());
    w.drive_and_arrive(10.0, 20.0);
    assert_eq!(w.status().mode, PlanMode::Idle);
}

#[test]
fn a_blocked_path_fails_and_goes_home() {
    let mut w = World::new();
    w.start(6, transport("7705", "7005"), "alice");
    w.drive_and_arrive(10.0, 20.0);
    w.press("Done");
    w.wait(10.0);
    w.nav_status(NavState::Blocked {
        floor: 7,
        x: 4.0,
        y: 5.0,
        detail: "corridor closed".into(),
        too_near: false,
    });
    let (b, reason, detail) = w.failure().unwrap();
    assert_eq!((b, reason), (6, FailureReason::BlockedPath));
    assert!(detail.contains("corridor closed"), "{detail}");
    assert_eq!(w.legs(), [true, false]);
    assert_eq!(w.goal_name(), "dock-7");
}

/// Navigation ends a leg blocked by something too near to measure (`too_near`).
fn blocked_too_near(w: &mut World) -> Outputs {
    w.nav_status(NavState::Blocked {
        floor: 7,
        x: 4.0,
        y: 5.0,
        detail: "no way through".into(),
        too_near: true,
    })
}

/// Transport 7705 → 7005 up to the leg to 7005, which navigation ends `too_near`.
fn hemmed_in_on_the_way_to_7005(cfg: PlannerConfig) -> World {
    let mut w = World::with(cfg);
    w.start(6, transport("7705", "7005"), "alice");
    w.drive_and_arrive(10.0, 20.0);
    w.press("Done");
    w.wait(10.0);
    assert_eq!(w.goal_name(), "7005");
    blocked_too_near(&mut w);
    w
}

fn cleared_flags(w: &World) -> Vec<bool> {
    w.nav()
        .into_iter()
        .filter_map(|c| match c {
            NavCommand::Go { cleared, .. } => Some(cleared),
            NavCommand::Cancel { .. } => None,
        })
        .collect()
}

#[test]
fn something_too_near_to_measure_is_cleared_by_a_person_and_the_leg_goes_on() {
    let mut w = hemmed_in_on_the_way_to_7005(PlannerConfig::new(R, "dock-7"));
    let blocked_goal = w.goal().0;
    assert!(w.failure().is_none(), "{:?}", w.failure());
    let ask = w.prompt();
    assert_eq!(ask.text, HELP_TEXT);
    assert_eq!(ask.buttons, ["Done"]);
    assert!(ask.speak);
    assert_eq!(w.wait_kind(), "help");
    assert_eq!(
        w.status().progress.as_deref(),
        Some(format!("Waiting for a person: {HELP_TEXT}").as_str())
    );
    assert_eq!(w.status().booking_id, Some(6));
    // A press of another prompt's id, or another button, is not an answer.
    let key = w.keys.ui_press.clone();
    w.send(
        &key,
        &UiPress {
            prompt_id: ask.prompt_id + 100,
            button: "Done".into(),
        },
    );
    w.send(
        &key,
        &UiPress {
            prompt_id: ask.prompt_id,
            button: "Yes".into(),
        },
    );
    assert_eq!(w.wait_kind(), "help");
    w.wait(30.0);
    w.press("Done");
    // The same leg is driven again, as a new goal that tells navigation the way is clear.
    let (goal, target, _) = w.goal();
    assert_ne!(goal, blocked_goal);
    assert_eq!(
        target,
        NavTarget::Location {
            name: "7005".into()
        }
    );
    assert_eq!(cleared_flags(&w), [false, false, true]);
    assert_eq!(w.wait_kind(), "nav");
    assert!(!w.status().progress.unwrap().starts_with("Waiting"));
    w.run_to_idle(10);
    assert!(w.failure().is_none(), "{:?}", w.failure());
    assert_eq!(w.done().map(|d| d.0), Some(6));
    // The legs: to 7705, to 7005 until blocked, to 7005 again.
    assert_eq!(w.legs(), [true, false, true]);
}

#[test]
fn help_nobody_gives_fails_the_task_as_a_blocked_path() {
    let mut w = hemmed_in_on_the_way_to_7005(PlannerConfig::new(R, "dock-7"));
    w.wait(119.0);
    assert!(w.failure().is_none());
    w.wait(2.0);
    let (b, reason, detail) = w.failure().unwrap();
    assert_eq!((b, reason), (6, FailureReason::BlockedPath));
    assert!(detail.contains("no way through"), "{detail}");
    assert!(
        detail.contains("nobody cleared the way within 120 s"),
        "{detail}"
    );
    assert_eq!(w.goal_name(), "dock-7");
    // A late press of the old prompt does nothing.
    let late = w.press_prompt(
        w.shows()
            .iter()
            .rev()
            .find(|s| s.text == HELP_TEXT)
            .unwrap()
            .prompt_id,
    );
    assert!(late.published::<NavCommand>(&w.keys.nav_goal).is_empty());
}

#[test]
fn help_is_asked_at_most_helps_per_leg_times() {
    let mut w = hemmed_in_on_the_way_to_7005(PlannerConfig::new(R, "dock-7"));
    w.press("Done");
    blocked_too_near(&mut w);
    assert_eq!(w.wait_kind(), "help");
    w.press("Done");
    assert_eq!(cleared_flags(&w), [false, false, true, true]);
    blocked_too_near(&mut w);
    let (_, reason, detail) = w.failure().expect("the third block fails the task");
    assert_eq!(reason, FailureReason::BlockedPath);
    assert!(detail.contains("no way through"), "{detail}");
    assert_eq!(w.goal_name(), "dock-7");

    // With no asks allowed, the first such block fails the task at once.
    let mut cfg = PlannerConfig::new(R, "dock-7");
    cfg.helps_per_leg = 0;
    let w = hemmed_in_on_the_way_to_7005(cfg);
    assert_eq!(w.failure().map(|f| f.1), Some(FailureReason::BlockedPath));
    assert!(w.shows().iter().all(|s| s.text != HELP_TEXT));
}

#[test]
fn a_leg_that_never_ends_times_out() {
    let mut w = World::new();
    w.start(6, goto("7412"), "bob");
    let goal = w.goal().0;
    w.wait(901.0);
    let (_, reason, _) = w.failure().unwrap();
    assert_eq!(reason, FailureReason::BlockedPath);
    assert!(w.nav().contains(&NavCommand::Cancel { goal_id: goal }));
    assert_eq!(w.goal_name(), "dock-7");
}

#[test]
fn an_elevator_that_never_arrives_times_out() {
    let mut w = World::new();
    w.start(8, goto("5101"), "bob");
    for _ in 0..4 {
        w.respond(); // lobby, call button, into the car, floor button
    }
    assert_eq!(w.wait_kind(), "ride");
    w.wait(181.0);
    let (_, reason, detail) = w.failure().unwrap();
    assert_eq!(reason, FailureReason::NoResponse);
    assert!(detail.contains("elevator"), "{detail}");
    // Still on floor 7: home is reached directly.
    assert_eq!(w.goal_name(), "dock-7");
}

#[test]
fn low_battery_abandons_the_task_and_charges() {
    let mut w = World::new();
    w.battery(0.8, false);
    w.start(10, transport("7705", "7005"), "alice");
    let goal = w.goal().0;
    // Just under the 15 % reserve: said as 14 %, not as "15 % is below the 15 %".
    w.battery(0.1497, false);
    let (b, reason, detail) = w.failure().unwrap();
    assert_eq!((b, reason), (10, FailureReason::LowBattery));
    assert_eq!(detail, "battery at 14% is below the 15% reserve");
    assert!(w.nav().contains(&NavCommand::Cancel { goal_id: goal }));
    assert_eq!(w.goal_name(), "dock-7");
    assert_eq!(w.status().mode, PlanMode::Charging);
    assert!(w.texts().last().unwrap().ends_with("Going to charge"));
    // Further low readings on the way do not restart anything.
    let n = w.nav().len();
    w.battery(0.13, false);
    assert_eq!(w.nav().len(), n);
    w.drive_and_arrive(10.0, 20.0);
    assert_eq!(w.status().mode, PlanMode::Charging);
    // A task now is refused: not enough charge.
    w.start(11, goto("7412"), "bob");
    let refused = w.events().into_iter().any(|e| {
        matches!(
            e,
            TaskEvent::Failed {
                booking_id: 11,
                reason: FailureReason::Refused,
                ..
            }
        )
    });
    assert!(refused);
    w.battery(0.5, true);
    assert_eq!(w.status().mode, PlanMode::Charging);
    w.battery(0.96, true);
    assert_eq!(w.status().mode, PlanMode::Idle);
}

#[test]
fn a_charge_stop_of_the_schedule_charges_between_tasks_only() {
    let mut w = World::new();
    w.battery(0.5, false);
    let charge = |w: &mut World| {
        let key = w.keys.command.clone();
        w.send(
            &key,
            &TaskCommand::Charge {
                reason: "a charge stop before booking #12".into(),
            },
        )
    };
    // During a task it is ignored: the task goes on.
    w.start(10, goto("7412"), "alice");
    let n = w.nav().len();
    charge(&mut w);
    assert_eq!(w.nav().len(), n);
    assert_eq!(w.status().mode, PlanMode::Executing);
    w.drive_and_arrive(10.0, 20.0);
    assert!(matches!(w.events().last(), Some(TaskEvent::Done { .. })));
    // On the way home it turns into a trip to the dock, where it charges.
    charge(&mut w);
    assert_eq!(w.status().mode, PlanMode::Charging);
    assert_eq!(w.goal_name(), "dock-7");
    assert!(w.texts().last().unwrap().ends_with("Going to charge"));
    w.drive_and_arrive(10.0, 20.0);
    assert_eq!(w.wait_kind(), "charging");
    // Another one while charging changes nothing; the next task cuts the charge short.
    let n = w.nav().len();
    charge(&mut w);
    assert_eq!(w.nav().len(), n);
    w.battery(0.7, true);
    assert_eq!(w.status().mode, PlanMode::Charging);
    w.start(12, goto("7705"), "bob");
    assert_eq!(w.status().mode, PlanMode::Executing);
    assert_eq!(w.goal_name(), "7705");
    // A full battery needs no stop: nothing moves, nothing is said.
    w.drive_and_arrive(10.0, 20.0);
    w.battery(0.96, false);
    let (n, said) = (w.nav().len(), w.texts().len());
    charge(&mut w);
    assert_eq!(w.nav().len(), n);
    assert_eq!(w.texts().len(), said);
    assert_ne!(w.status().mode, PlanMode::Charging);
}

#[test]
fn low_battery_while_idle_goes_to_charge_and_retries_later() {
    let mut w = World::new();
    w.battery(0.1, false);
    assert_eq!(w.status().mode, PlanMode::Charging);
    assert_eq!(w.goal_name(), "dock-7");
    w.nav_status(NavState::Blocked {
        floor: 7,
        x: 0.0,
        y: 0.0,
        detail: "door shut".into(),
        too_near: false,
    });
    assert_eq!(w.status().mode, PlanMode::Idle);
    assert!(w.status().progress.unwrap().contains("door shut"));
    let n = w.nav().len();
    w.battery(0.1, false);
    assert_eq!(w.nav().len(), n, "no retry before charge_retry_s");
    w.wait(61.0);
    w.battery(0.1, false);
    assert_eq!(w.nav().len(), n + 1);
    assert_eq!(w.status().mode, PlanMode::Charging);
}

#[test]
fn abort_in_the_middle_of_every_step_stops_and_goes_home() {
    // The two-floor transport has every kind of wait: legs, asks, the ride.
    let mut waits = 0;
    {
        let mut w = World::new();
        w.start(12, transport("7705", "5101"), "alice");
        while w.done().is_none() {
            waits += 1;
            w.respond();
        }
    }
    assert!(waits >= 10, "{waits}");
    for k in 0..waits {
        let mut w = World::new();
        w.start(12, transport("7705", "5101"), "alice");
        for _ in 0..k {
            w.respond();
        }
        let kind = w.wait_kind();
        let before_goal = w.goal().0;
        let floor = w.p.floor();
        let out = w.abort(12);
        let (b, reason, detail) = w
            .failure()
            .unwrap_or_else(|| panic!("no failure at wait {k}"));
        assert_eq!((b, reason), (12, FailureReason::Aborted));
        assert_eq!(detail, "cancelled by alice");
        let cmds: Vec<NavCommand> = out.published(&w.keys.nav_goal);
        if kind == "nav" {
            assert_eq!(
                cmds[0],
                NavCommand::Cancel {
                    goal_id: before_goal
                },
                "wait {k}"
            );
        }
        let said: Vec<UiShow> = out.published(&w.keys.ui_show);
        assert!(
            said[0]
                .text
                .starts_with("This task was aborted: cancelled by alice."),
            "{said:?}"
        );
        let expected = if floor == 7 { "dock-7" } else { "lobby-A-5" };
        assert_eq!(
            w.goal_name(),
            expected,
            "wait {k} ({kind}) on floor {floor}"
        );
        assert_eq!(w.status().mode, PlanMode::Homing);
        w.run_to_idle(20);
        assert_eq!(w.p.floor(), 7);
        assert_eq!(w.status().mode, PlanMode::Idle);
        // Nothing of the old task keeps running: its timers are gone.
        w.wait(1000.0);
        let failures = w
            .events()
            .iter()
            .filter(|e| matches!(e, TaskEvent::Failed { .. }))
            .count();
        assert_eq!(failures, 1);
        assert_eq!(w.status().mode, PlanMode::Idle);
    }
}

#[test]
fn abort_during_telepresence_stops_driving() {
    let (mut w, _) = telepresence();
    w.teleop(
        "alice",
        Teleop::GoTo {
            floor: 7,
            x: 3.0,
            y: 4.0,
        },
    );
    let goal = w.goal().0;
    let out = w.abort(4);
    assert!(out
        .published::<NavCommand>(&w.keys.nav_goal)
        .contains(&NavCommand::Cancel { goal_id: goal }));
    let stops: Vec<TeleopDrive> = out.published(&w.keys.nav_teleop);
    assert_eq!(stops.last().unwrap().twist, Twist::default());
    assert_eq!(w.failure().unwrap().1, FailureReason::Aborted);
    // The owner's commands no longer pass.
    let out = w.teleop("alice", Teleop::Release);
    assert!(out.published::<TeleopDrive>(&w.keys.nav_teleop).is_empty());
}

#[test]
fn refuses_while_busy_or_for_unknown_places_and_ignores_stale_aborts() {
    let mut w = World::new();
    w.start(20, goto("7412"), "bob");
    w.start(21, goto("7005"), "carol");
    w.start(20, goto("7412"), "bob"); // a repeat: ignored
    let failed: Vec<(u64, FailureReason)> = w
        .events()
        .into_iter()
        .filter_map(|e| match e {
            TaskEvent::Failed {
                booking_id, reason, ..
            } => Some((booking_id, reason)),
            _ => None,
        })
        .collect();
    assert_eq!(failed, [(21, FailureReason::Refused)]);
    assert_eq!(w.status().booking_id, Some(20));
    w.abort(99);
    assert_eq!(w.status().booking_id, Some(20));

    let mut w = World::new();
    w.start(22, transport("7705", "nowhere"), "bob");
    let (_, reason, detail) = w.failure().unwrap();
    assert_eq!(reason, FailureReason::Refused);
    assert!(detail.contains("nowhere"), "{detail}");
    assert!(w.nav().is_empty(), "a refused task does not move the robot");
}

#[test]
fn a_task_preempts_the_trip_home() {
    let mut w = World::new();
    w.start(30, goto("7412"), "bob");
    w.drive_and_arrive(10.0, 20.0);
    assert_eq!(w.goal_name(), "dock-7");
    let home = w.goal().0;
    w.start(31, goto("7005"), "bob");
    assert!(w.nav().contains(&NavCommand::Cancel { goal_id: home }));
    assert_eq!(w.goal_name(), "7005");
    assert_eq!(w.status().booking_id, Some(31));
}

#[test]
fn bad_payloads_are_logged_not_fatal() {
    let mut w = World::new();
    let key = w.keys.command.clone();
    let out = w.input(Input::Message {
        key: key.clone(),
        payload: b"{\"command\":\"start\"}".to_vec(),
    });
    let logs: Vec<&Output> = out
        .0
        .iter()
        .filter(|o| matches!(o, Output::Log { level, text } if *level == Level::WARN && text.contains(&key)))
        .collect();
    assert_eq!(logs.len(), 1, "{out:?}");
    w.input(Input::Message {
        key: w.keys.ui_press.clone(),
        payload: b"\xff".to_vec(),
    });
    assert_eq!(w.status().mode, PlanMode::Idle);
}

#[test]
fn status_is_repeated_and_published_on_change() {
    let mut w = World::new();
    let n = w.published::<PlanStatus>(&w.keys.status).len();
    assert_eq!(n, 1);
    w.wait(3.5);
    assert_eq!(w.published::<PlanStatus>(&w.keys.status).len(), 4);
    w.start(40, goto("7412"), "bob");
    let last = w.published::<PlanStatus>(&w.keys.status).pop().unwrap();
    assert_eq!(last.mode, PlanMode::Executing);
    assert_eq!(last.booking_id, Some(40));
}

/// A robot on floor 5 after a task, riding the elevator home to floor 7.
fn riding_home() -> World {
    let mut w = World::new();
    w.start(50, goto("5101"), "bob");
    while w.done().is_none() {
        w.respond();
    }
    assert_eq!(w.p.floor(), 5);
    while w.wait_kind() != "ride" {
        w.respond();
    }
    w
}

#[test]
fn a_task_booked_during_the_ride_home_starts_when_the_ride_ends() {
    let mut w = riding_home();
    let goals = w.nav().len();
    w.start(51, goto("7412"), "carol");
    assert!(w
        .events()
        .iter()
        .any(|e| matches!(e, TaskEvent::Accepted { booking_id: 51, .. })));
    assert_eq!(w.nav().len(), goals, "nothing moves during the ride");
    let s = w.status();
    assert_eq!((s.mode, s.booking_id), (PlanMode::Executing, Some(51)));
    // Another booking meanwhile is refused, a repeat ignored.
    w.start(52, goto("7005"), "dan");
    w.start(51, goto("7412"), "carol");
    let refused: Vec<u64> = w
        .events()
        .iter()
        .filter_map(|e| match e {
            TaskEvent::Failed {
                booking_id,
                reason: FailureReason::Refused,
                ..
            } => Some(*booking_id),
            _ => None,
        })
        .collect();
    assert_eq!(refused, [52]);
    // The ride ends on floor 7: the task starts there, straight to 7412.
    w.arrive_floor(7);
    assert_eq!(w.goal_name(), "7412");
    assert_eq!(w.texts().last().unwrap(), "Going to 7412");
    w.drive_and_arrive(5.0, 10.0);
    assert_eq!(
        w.done().map(|d| d.0),
        Some(50),
        "the first task's Done is still first"
    );
    assert!(w
        .events()
        .iter()
        .any(|e| matches!(e, TaskEvent::Done { booking_id: 51, .. })));
}

#[test]
fn a_deferred_task_can_be_aborted_and_survives_a_stuck_elevator() {
    let mut w = riding_home();
    w.start(53, goto("7412"), "carol");
    w.abort(53);
    assert!(w.events().iter().any(|e| matches!(
        e,
        TaskEvent::Failed {
            booking_id: 53,
            reason: FailureReason::Aborted,
            ..
        }
    )));
    w.arrive_floor(7);
    assert_eq!(w.goal_name(), "lobby-A-7", "the trip home goes on");

    let mut w = riding_home();
    w.start(54, goto("5101"), "carol");
    w.wait(181.0); // the elevator never arrives: still on floor 5
    assert_eq!(w.p.floor(), 5);
    assert_eq!(w.goal_name(), "5101", "the task starts where the robot is");
    assert_eq!(w.status().booking_id, Some(54));
}
