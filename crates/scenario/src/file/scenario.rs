//! A checked scenario and its parts: what the director, the runners and the report read. Every
//! time is resolved to the sim clock, every name checked against the config and the map.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use serde::Deserialize;
use umr_interface::timefmt::Zone;
use umr_msgs::{LaunchCommand, SimCommand, SimTime};

/// A scenario that could not be loaded: the file and every problem in it.
#[derive(Debug, thiserror::Error)]
#[error("{}: {}", file.display(), problems.join("; "))]
pub struct ScenarioError {
    pub file: PathBuf,
    pub problems: Vec<String>,
}

fn yes() -> bool {
    true
}

/// Expectations on the whole run.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpectAll {
    /// The most collisions of a robot driving into something allowed (default 0; a person
    /// walking into a robot that stands, or into its side or back, is reported, not counted).
    #[serde(default)]
    pub max_collisions: u32,
    /// Every accepted booking is still there at the end, with the last status it was seen in
    /// (default true).
    #[serde(default = "yes")]
    pub nothing_lost: bool,
    /// Every accepted booking is over by the end (default true).
    #[serde(default = "yes")]
    pub all_final: bool,
    /// At least this many bookings completed.
    #[serde(default)]
    pub min_completed: Option<u32>,
    /// At least this fraction of the accepted bookings completed.
    #[serde(default)]
    pub min_success_rate: Option<f64>,
    /// At least this many bookings ended without success for each reason named (matched in
    /// the outcome's reason, case-insensitive): `{ "low battery" = 1 }`.
    #[serde(default)]
    pub min_outcomes: BTreeMap<String, u32>,
}

impl Default for ExpectAll {
    fn default() -> Self {
        ExpectAll {
            max_collisions: 0,
            nothing_lost: true,
            all_final: true,
            min_completed: None,
            min_success_rate: None,
            min_outcomes: BTreeMap::new(),
        }
    }
}

/// When an event happens.
#[derive(Debug, Clone, PartialEq)]
pub enum When {
    At(SimTime),
    /// When the booking reaches the status, plus a delay.
    OnStatus {
        booking: String,
        status: umr_msgs::BookingStatus,
        delay_s: f64,
    },
    /// When the robot starts a task, the first time at `not_before` or later, plus a delay
    /// (whichever booking it is: a condition that arises on a robot at work).
    OnTask {
        robot: String,
        not_before: SimTime,
        delay_s: f64,
    },
}

/// What a booking's request is expected to get.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BookExpect {
    /// Accepted (201).
    Fits,
    /// Refused because it does not fit (409 `does_not_fit`).
    DoesNotFit,
    /// Refused as a bad request (400).
    Refused,
    /// Whatever it gets.
    Any,
}

#[derive(Debug, Clone)]
pub struct Booking {
    pub label: String,
    pub at: SimTime,
    pub user: String,
    /// The web API's body for `POST /api/bookings`.
    pub request: serde_json::Value,
    pub expect: BookExpect,
}

#[derive(Debug, Clone)]
pub struct Cancel {
    pub booking: String,
    pub when: When,
}

/// How people near the robots answer its asks: the first rule that matches a prompt decides.
#[derive(Debug, Clone, Default)]
pub struct AnswerRule {
    pub robot: Option<String>,
    /// (floor, x, y) of the named location; the robot must be within 4 m of it.
    pub near: Option<(String, i32, f64, f64)>,
    pub contains: Option<String>,
    pub booking: Option<String>,
    pub after_s: f64,
    pub button: Option<String>,
    pub ignore: bool,
}

#[derive(Debug, Clone)]
pub struct SimEvent {
    pub when: When,
    pub command: SimCommand,
}

#[derive(Debug, Clone)]
pub struct ProcessEvent {
    pub when: When,
    pub commands: Vec<LaunchCommand>,
}

#[derive(Debug, Clone)]
pub struct Expect {
    pub booking: String,
    pub status: Vec<umr_msgs::BookingStatus>,
    pub robot: Option<String>,
    pub outcome_contains: Option<String>,
    pub start_before: Option<SimTime>,
    pub end_before: Option<SimTime>,
    pub start_after: Option<SimTime>,
    /// While the booking was executing, its owner saw the robot live on the web's Monitor feed
    /// (`/api/events`): updates every few simulated seconds, on the robot's true trajectory,
    /// with the task's own text (see [`crate::follow`]). Checked in both modes.
    pub followed_live: bool,
}

/// A loaded, checked scenario; every time is resolved to the sim clock.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub source: PathBuf,
    pub name: String,
    pub description: String,
    pub config: PathBuf,
    pub start: SimTime,
    pub end: SimTime,
    pub zone: Zone,
    pub rtf: f64,
    pub seed: Option<u64>,
    pub people: Option<u32>,
    pub settle_s: f64,
    pub robot_battery: BTreeMap<String, f64>,
    /// Robots with a worn battery: the share of a new battery's capacity each holds (the
    /// config's `[[robot]] battery_capacity`).
    pub robot_battery_capacity: BTreeMap<String, f64>,
    pub bookings: Vec<Booking>,
    pub cancels: Vec<Cancel>,
    pub answers: Vec<AnswerRule>,
    pub sim: Vec<SimEvent>,
    pub processes: Vec<ProcessEvent>,
    pub expects: Vec<Expect>,
    pub expect_all: ExpectAll,
    /// The robots of the config.
    pub robots: Vec<String>,
    /// The users who book (logged in once each).
    pub users: BTreeSet<String>,
}

/// The processes of one robot.
pub fn robot_processes(robot: &str) -> Vec<String> {
    [
        "robot-manager",
        "navigation",
        "behavior-planner",
        "onboard-ui",
    ]
    .iter()
    .map(|a| format!("{a}/{robot}"))
    .collect()
}
