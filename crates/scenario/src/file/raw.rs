//! The scenario file's shape as written: what serde reads from the TOML, before any check.
//! Every table refuses unknown fields, so a misspelt entry is reported, not ignored.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;

use super::scenario::ExpectAll;

fn default_rtf() -> f64 {
    10.0
}
fn default_settle() -> f64 {
    20.0
}
fn default_answer_after() -> f64 {
    5.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Raw {
    pub(super) name: String,
    #[serde(default)]
    pub(super) description: String,
    pub(super) config: PathBuf,
    pub(super) start: String,
    #[serde(default = "default_rtf")]
    pub(super) rtf: f64,
    #[serde(default)]
    pub(super) seed: Option<u64>,
    #[serde(default)]
    pub(super) people: Option<u32>,
    /// The latest clock time the run goes on to (it ends earlier once everything is over).
    pub(super) end: String,
    #[serde(default = "default_settle")]
    pub(super) settle_s: f64,
    #[serde(default)]
    pub(super) robots: BTreeMap<String, RawRobot>,
    #[serde(default)]
    pub(super) book: Vec<RawBook>,
    #[serde(default)]
    pub(super) random_bookings: Vec<RawRandom>,
    #[serde(default)]
    pub(super) cancel: Vec<RawCancel>,
    #[serde(default)]
    pub(super) answer: Vec<RawAnswer>,
    #[serde(default)]
    pub(super) sim: Vec<RawSim>,
    #[serde(default)]
    pub(super) process: Vec<RawProcess>,
    #[serde(default)]
    pub(super) expect: Vec<RawExpect>,
    #[serde(default)]
    pub(super) expect_all: ExpectAll,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRobot {
    #[serde(default)]
    pub(super) battery: Option<f64>,
    /// A worn battery: the share of a new battery's capacity it still holds.
    #[serde(default)]
    pub(super) battery_capacity: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBook {
    pub(super) label: String,
    #[serde(default)]
    pub(super) at: Option<String>,
    #[serde(default)]
    pub(super) after_s: Option<f64>,
    pub(super) user: String,
    pub(super) request: toml::Table,
    #[serde(default)]
    pub(super) expect: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRandom {
    pub(super) count: usize,
    pub(super) kind: String,
    pub(super) users: Vec<String>,
    #[serde(default)]
    pub(super) floor: Option<i32>,
    #[serde(default)]
    pub(super) location_kind: Option<String>,
    pub(super) from: String,
    pub(super) until: String,
    #[serde(default)]
    pub(super) object: Option<String>,
    /// "asap" (default) or a window of this many minutes starting at the booking time.
    #[serde(default)]
    pub(super) window_min: Option<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCancel {
    pub(super) booking: String,
    #[serde(default)]
    pub(super) at: Option<String>,
    #[serde(default)]
    pub(super) after_s: Option<f64>,
    /// Cancel when the booking reaches this status ("executing"), `after_s` later.
    #[serde(default)]
    pub(super) on: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAnswer {
    #[serde(default)]
    pub(super) robot: Option<String>,
    #[serde(default)]
    pub(super) near: Option<String>,
    #[serde(default)]
    pub(super) contains: Option<String>,
    #[serde(default)]
    pub(super) booking: Option<String>,
    #[serde(default = "default_answer_after")]
    pub(super) after_s: f64,
    #[serde(default)]
    pub(super) button: Option<String>,
    #[serde(default)]
    pub(super) ignore: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSim {
    #[serde(default)]
    pub(super) at: Option<String>,
    #[serde(default)]
    pub(super) after_s: Option<f64>,
    /// When this robot starts a task (at `not_before` or later), plus `after_s`.
    #[serde(default)]
    pub(super) on_task_of: Option<String>,
    #[serde(default)]
    pub(super) not_before: Option<String>,
    pub(super) command: toml::Table,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawProcess {
    #[serde(default)]
    pub(super) at: Option<String>,
    #[serde(default)]
    pub(super) after_s: Option<f64>,
    /// "kill" (a crash: the restart policy applies), "stop" (stays down) or "start".
    pub(super) action: String,
    #[serde(default)]
    pub(super) process: Option<String>,
    /// Shorthand for every process of one robot (robot manager, navigation, behaviour
    /// planner, onboard UI).
    #[serde(default)]
    pub(super) robot: Option<String>,
    /// Wait for the booking to reach this status first ("executing"), then `after_s`.
    #[serde(default)]
    pub(super) on: Option<String>,
    #[serde(default)]
    pub(super) booking: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawExpect {
    /// A booking's label, or `*` for every booking.
    pub(super) booking: String,
    #[serde(default)]
    pub(super) status: Vec<String>,
    #[serde(default)]
    pub(super) robot: Option<String>,
    #[serde(default)]
    pub(super) outcome_contains: Option<String>,
    #[serde(default)]
    pub(super) start_before: Option<String>,
    #[serde(default)]
    pub(super) end_before: Option<String>,
    #[serde(default)]
    pub(super) start_after: Option<String>,
    /// The booking's owner follows the robot live on the web's Monitor feed while it executes.
    #[serde(default)]
    pub(super) followed_live: bool,
}
