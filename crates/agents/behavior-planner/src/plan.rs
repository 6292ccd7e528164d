//! Plans: a task turned into a sequence of actions and interactions, each with its
//! preconditions and effects (the paper's Behavior Interaction Planner).
//!
//! - `say`: no precondition; the robot shows and speaks a text. Its effect is that people
//!   nearby know the robot's next goal ([`Fact::Announced`]).
//! - `navigate`: precondition — the goal was announced aloud, and the robot is on the goal's
//!   floor; effect — the robot is at the goal.
//! - `ask`: no precondition beyond where the robot is; the robot speaks and shows a text with
//!   buttons, and the effect is the human response (the object is on board, the call button is
//!   pressed, the user released the robot).
//! - `ride` (an ask on the elevator's floor button): the robot stands in the car; the effect
//!   is that it is on the other floor.
//! - `hand over`: a telepresence user drives the robot until the slot ends or they release it.
//!
//! Plans are built from templates per task kind ([`plan_task`]) and for trips home or to the
//! dock ([`plan_trip`]); a goal on another floor expands into the elevator interactions. Every
//! plan is checked ([`Plan::check`]) by running its effects forward from the start state and
//! testing each precondition, so a template that forgets an announcement does not build.

use umr_msgs::{NavTarget, TaskSpec};

use crate::site::{Site, SiteError};

/// A proposition about the robot and the people around it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fact {
    /// People nearby were told that the robot is going to this place.
    Announced(String),
    /// The robot is at this place (a location name, or `car:{elevator}`).
    At(String),
    /// The robot is on this floor.
    OnFloor(i32),
    /// Someone pressed this elevator's call button.
    Called(String),
    /// A person gave this response (e.g. "object on board").
    Responded(String),
}

/// One thing the robot does.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Say {
        text: String,
    },
    Navigate {
        /// The place's name (for reports), e.g. "7705" or "elevator A".
        place: String,
        target: NavTarget,
        /// Speed cap for the leg (escorts), m/s.
        max_speed: Option<f64>,
    },
    Ask {
        text: String,
        buttons: Vec<String>,
    },
    /// Ask for the floor button; the press requests the ride, whose end moves the robot.
    Ride {
        text: String,
        elevator: String,
        from_floor: i32,
        to_floor: i32,
    },
    HandOver {
        user: String,
        duration_s: u32,
    },
}

/// An action with its preconditions and effects.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub action: Action,
    pub pre: Vec<Fact>,
    pub add: Vec<Fact>,
    pub delete: Vec<Fact>,
}

impl Step {
    /// What the step is, for progress reports: "navigate to 7705", "ask: Please place …".
    pub fn describe(&self) -> String {
        match &self.action {
            Action::Say { text } => format!("say: {text}"),
            Action::Navigate { place, .. } => format!("navigate to {place}"),
            Action::Ask { text, .. } => format!("ask: {text}"),
            Action::Ride {
                elevator, to_floor, ..
            } => format!("ride elevator {elevator} to floor {to_floor}"),
            Action::HandOver { user, duration_s } => {
                format!(
                    "telepresence: {user} drives for up to {} min",
                    duration_s / 60
                )
            }
        }
    }
}

/// A plan and where it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub start: Vec<Fact>,
    pub steps: Vec<Step>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Site(#[from] SiteError),
    #[error("step {index} ({step}) needs {missing:?}, which no earlier step provides")]
    Unmet {
        index: usize,
        step: String,
        missing: Fact,
    },
}

/// The button every ask of ours offers.
pub const DONE: &str = "Done";

/// Facts of which the robot holds exactly one at a time.
fn same_family(a: &Fact, b: &Fact) -> bool {
    matches!(
        (a, b),
        (Fact::At(_), Fact::At(_)) | (Fact::OnFloor(_), Fact::OnFloor(_))
    )
}

impl Plan {
    /// Runs the effects forward from the start state, checking every precondition.
    pub fn check(&self) -> Result<(), PlanError> {
        let mut state = self.start.clone();
        for (index, step) in self.steps.iter().enumerate() {
            if let Some(missing) = step.pre.iter().find(|f| !state.contains(f)) {
                return Err(PlanError::Unmet {
                    index,
                    step: step.describe(),
                    missing: missing.clone(),
                });
            }
            state.retain(|f| !step.delete.contains(f));
            for f in &step.add {
                state.retain(|g| !same_family(f, g));
                state.push(f.clone());
            }
        }
        Ok(())
    }
}

/// Builds plans for one robot's site.
struct Builder<'a> {
    site: &'a Site,
    floor: i32,
    at: Option<String>,
    steps: Vec<Step>,
}

impl<'a> Builder<'a> {
    fn say(&mut self, text: impl Into<String>, announces: Option<&str>) {
        self.steps.push(Step {
            action: Action::Say { text: text.into() },
            pre: vec![],
            add: announces
                .map(|p| vec![Fact::Announced(p.to_string())])
                .unwrap_or_default(),
            delete: vec![],
        });
    }

    fn navigate(&mut self, place: &str, target: NavTarget, max_speed: Option<f64>) {
        let mut pre = vec![
            Fact::Announced(place.to_string()),
            Fact::OnFloor(self.floor),
        ];
        if let Some(need) = self.carrying() {
            pre.push(need);
        }
        self.steps.push(Step {
            action: Action::Navigate {
                place: place.to_string(),
                target,
                max_speed,
            },
            pre,
            add: vec![Fact::At(place.to_string())],
            delete: vec![Fact::Announced(place.to_string())],
        });
        self.at = Some(place.to_string());
    }

    /// Objects on board stay on board while driving (a precondition of every later leg).
    fn carrying(&self) -> Option<Fact> {
        self.steps.iter().rev().find_map(|s| {
            s.add.iter().find_map(|f| match f {
                Fact::Responded(r) if r == "object on board" => Some(f.clone()),
                _ => None,
            })
        })
    }

    fn ask(&mut self, text: impl Into<String>, response: &str) {
        let pre = self.at.iter().map(|p| Fact::At(p.clone())).collect();
        self.steps.push(Step {
            action: Action::Ask {
                text: text.into(),
                buttons: vec![DONE.to_string()],
            },
            pre,
            add: vec![Fact::Responded(response.to_string())],
            delete: vec![],
        });
    }

    /// Drives to `place`, through an elevator when it is on another floor. `announce` is said
    /// first (the goal's announcement), unless it was said already.
    fn travel(
        &mut self,
        place: &str,
        announce: Option<String>,
        max_speed: Option<f64>,
    ) -> Result<(), PlanError> {
        let goal_floor = self.site.floor_of(place)?;
        if let Some(text) = announce {
            self.say(text, Some(place));
        }
        if goal_floor != self.floor {
            let ride = self.site.ride(self.floor, goal_floor)?;
            let (elevator, from, to) = (
                ride.elevator.to_string(),
                ride.from.clone(),
                ride.to.clone(),
            );
            let car = format!("car:{elevator}");
            self.say(
                format!("Going to the elevator to get to floor {goal_floor}"),
                Some(&from.lobby),
            );
            self.navigate(
                &from.lobby,
                NavTarget::Location {
                    name: from.lobby.clone(),
                },
                max_speed,
            );
            let direction = if goal_floor > self.floor {
                "up"
            } else {
                "down"
            };
            self.steps.push(Step {
                action: Action::Ask {
                    text: format!(
                        "Please press the {direction} button of the elevator for me, then press 'Done'"
                    ),
                    buttons: vec![DONE.to_string()],
                },
                pre: vec![Fact::At(from.lobby.clone())],
                add: vec![Fact::Called(elevator.clone())],
                delete: vec![],
            });
            self.say("Going into the elevator", Some(&car));
            let mut into = Step {
                action: Action::Navigate {
                    place: format!("elevator {elevator}"),
                    target: match from.car {
                        Some(pose) => NavTarget::Pose {
                            floor: self.floor,
                            pose,
                        },
                        None => NavTarget::Location {
                            name: from.lobby.clone(),
                        },
                    },
                    max_speed,
                },
                pre: vec![
                    Fact::Announced(car.clone()),
                    Fact::Called(elevator.clone()),
                    Fact::OnFloor(self.floor),
                ],
                add: vec![Fact::At(car.clone())],
                delete: vec![Fact::Announced(car.clone()), Fact::Called(elevator.clone())],
            };
            into.pre.extend(self.carrying());
            self.steps.push(into);
            self.steps.push(Step {
                action: Action::Ride {
                    text: format!(
                        "Please press the button for floor {goal_floor} for me, and press 'Done' when we are on floor {goal_floor}"
                    ),
                    elevator: elevator.clone(),
                    from_floor: self.floor,
                    to_floor: goal_floor,
                },
                pre: vec![Fact::At(car.clone()), Fact::OnFloor(self.floor)],
                add: vec![Fact::OnFloor(goal_floor)],
                delete: vec![],
            });
            self.floor = goal_floor;
            self.say("Going out of the elevator", Some(&to.lobby));
            self.navigate(
                &to.lobby,
                NavTarget::Location {
                    name: to.lobby.clone(),
                },
                max_speed,
            );
        }
        self.navigate(
            place,
            NavTarget::Location {
                name: place.to_string(),
            },
            max_speed,
        );
        Ok(())
    }

    fn finish(self, start_floor: i32) -> Result<Plan, PlanError> {
        let plan = Plan {
            start: vec![Fact::OnFloor(start_floor)],
            steps: self.steps,
        };
        plan.check()?;
        Ok(plan)
    }
}

/// How to carry out a task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskOptions {
    /// Speed cap while escorting a visitor, m/s.
    pub escort_speed_mps: f64,
}

/// The plan for `spec`, booked by `user`, for a robot now on floor `floor`.
pub fn plan_task(
    spec: &TaskSpec,
    user: &str,
    floor: i32,
    site: &Site,
    opts: TaskOptions,
) -> Result<Plan, PlanError> {
    let mut b = Builder {
        site,
        floor,
        at: None,
        steps: vec![],
    };
    match spec {
        TaskSpec::GoToRoom { room } => {
            b.travel(room, Some(format!("Going to {room}")), None)?;
            b.say(format!("I have arrived at {room}"), None);
        }
        TaskSpec::Transport { from, to, object } => {
            // Checked up front so that an unknown drop-off is refused before the robot moves.
            site.floor_of(to)?;
            b.travel(
                from,
                Some(format!(
                    "Going to {from} to pick up {object} and bring it to {to}"
                )),
                None,
            )?;
            b.ask(
                format!("Please place {object} on me to deliver"),
                "object on board",
            );
            b.travel(to, Some(format!("Going to {to} to deliver {object}")), None)?;
            b.ask("Please press 'Done' to release me from my task", "released");
        }
        TaskSpec::DeliverMessage { room, message } => {
            b.travel(
                room,
                Some(format!("Going to {room} to deliver a message")),
                None,
            )?;
            let message = message.trim();
            let stop = if message.ends_with(['.', '!', '?']) {
                ""
            } else {
                "."
            };
            b.ask(
                format!(
                    "I have a message for you: {message}{stop} Please press 'Done' to confirm you got it"
                ),
                "message acknowledged",
            );
        }
        TaskSpec::Escort { from, to } => {
            site.floor_of(to)?;
            b.travel(
                from,
                Some(format!(
                    "Going to {from} to meet a visitor and guide them to {to}"
                )),
                None,
            )?;
            b.ask(
                format!("Hello! I will guide you to {to}. Please press 'Done' and follow me"),
                "visitor follows",
            );
            b.travel(
                to,
                Some(format!("Please follow me to {to}")),
                Some(opts.escort_speed_mps),
            )?;
            b.say(format!("We have arrived at {to}"), None);
        }
        TaskSpec::Telepresence { room, duration_s } => {
            b.travel(
                room,
                Some(format!(
                    "Going to {room} for a telepresence session with {user}"
                )),
                None,
            )?;
            b.say(format!("{user} is now driving me by telepresence"), None);
            b.steps.push(Step {
                action: Action::HandOver {
                    user: user.to_string(),
                    duration_s: *duration_s,
                },
                pre: vec![Fact::At(room.clone())],
                add: vec![Fact::Responded("session over".into())],
                delete: vec![],
            });
            b.say("The telepresence session is over", None);
        }
    }
    b.finish(floor)
}

/// A trip to `place` (home, or the dock to charge), announced with `announce`.
pub fn plan_trip(place: &str, announce: &str, floor: i32, site: &Site) -> Result<Plan, PlanError> {
    let mut b = Builder {
        site,
        floor,
        at: None,
        steps: vec![],
    };
    b.travel(place, Some(announce.to_string()), None)?;
    b.finish(floor)
}

#[cfg(test)]
mod tests {
    use super::*;
    use umr_msgs::Pose;

    fn site() -> Site {
        crate::site::fixture()
    }

    const OPTS: TaskOptions = TaskOptions {
        escort_speed_mps: 0.5,
    };

    fn descriptions(plan: &Plan) -> Vec<String> {
        plan.steps.iter().map(Step::describe).collect()
    }

    #[test]
    fn transport_is_the_papers_sequence() {
        let spec = TaskSpec::Transport {
            from: "7705".into(),
            to: "7005".into(),
            object: "a bottle of water".into(),
        };
        let plan = plan_task(&spec, "alice", 7, &site(), OPTS).unwrap();
        assert_eq!(
            descriptions(&plan),
            [
                "say: Going to 7705 to pick up a bottle of water and bring it to 7005",
                "navigate to 7705",
                "ask: Please place a bottle of water on me to deliver",
                "say: Going to 7005 to deliver a bottle of water",
                "navigate to 7005",
                "ask: Please press 'Done' to release me from my task",
            ]
        );
        // The drop-off leg needs the object on board.
        assert!(plan.steps[4]
            .pre
            .contains(&Fact::Responded("object on board".into())));
    }

    #[test]
    fn another_floor_goes_through_the_elevator() {
        let spec = TaskSpec::GoToRoom {
            room: "5101".into(),
        };
        let plan = plan_task(&spec, "bob", 7, &site(), OPTS).unwrap();
        assert_eq!(
            descriptions(&plan),
            [
                "say: Going to 5101",
                "say: Going to the elevator to get to floor 5",
                "navigate to lobby-A-7",
                "ask: Please press the down button of the elevator for me, then press 'Done'",
                "say: Going into the elevator",
                "navigate to elevator A",
                "ride elevator A to floor 5",
                "say: Going out of the elevator",
                "navigate to lobby-A-5",
                "navigate to 5101",
                "say: I have arrived at 5101",
            ]
        );
        match &plan.steps[5].action {
            Action::Navigate { target, .. } => assert_eq!(
                target,
                &NavTarget::Pose {
                    floor: 7,
                    pose: Pose {
                        x: 10.0,
                        y: 2.0,
                        theta: 0.0
                    }
                }
            ),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn unknown_places_and_missing_elevators_are_refused() {
        let spec = TaskSpec::Transport {
            from: "7705".into(),
            to: "9999".into(),
            object: "x".into(),
        };
        let err = plan_task(&spec, "a", 7, &site(), OPTS).unwrap_err();
        assert_eq!(
            err.to_string(),
            "unknown location `9999`: it is not on the building map"
        );
        let site = site().with_place("3001", 3);
        let err = plan_trip("3001", "Going", 7, &site).unwrap_err();
        assert_eq!(
            err,
            PlanError::Site(SiteError::NoElevator { from: 7, to: 3 })
        );
    }

    #[test]
    fn check_catches_a_missing_announcement() {
        let mut plan = plan_trip("7005", "Going home", 7, &site()).unwrap();
        plan.steps.remove(0);
        let err = plan.check().unwrap_err();
        assert!(
            matches!(&err, PlanError::Unmet { index: 0, missing: Fact::Announced(p), .. } if p == "7005"),
            "{err:?}"
        );
    }

    #[test]
    fn every_kind_plans_and_checks() {
        let specs = [
            TaskSpec::GoToRoom {
                room: "7005".into(),
            },
            TaskSpec::DeliverMessage {
                room: "5101".into(),
                message: "Lunch is ready.".into(),
            },
            TaskSpec::Escort {
                from: "7705".into(),
                to: "5101".into(),
            },
            TaskSpec::Telepresence {
                room: "7705".into(),
                duration_s: 600,
            },
        ];
        for spec in &specs {
            let plan = plan_task(spec, "carol", 7, &site(), OPTS).unwrap();
            plan.check().unwrap();
        }
        // Escort legs after meeting the visitor are capped.
        let plan = plan_task(&specs[2], "carol", 7, &site(), OPTS).unwrap();
        let speeds: Vec<_> = plan
            .steps
            .iter()
            .filter_map(|s| match &s.action {
                Action::Navigate { max_speed, .. } => Some(*max_speed),
                _ => None,
            })
            .collect();
        assert_eq!(speeds[0], None);
        assert!(speeds[1..].iter().all(|s| *s == Some(0.5)), "{speeds:?}");
    }
}
