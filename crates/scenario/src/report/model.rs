//! What a report holds (each booking, each robot, collisions, legs, what followers saw and every
//! expectation with whether it held: the JSON of `report.json`), and what it is made of.

use std::collections::BTreeMap;

use serde::Serialize;
use umr_msgs::kbase::NavLeg;

use crate::file::Scenario;
use crate::follow::{FollowLog, FollowReport, Truth};
use crate::record::Recorder;

/// What a scenario booking got from `POST /api/bookings`.
#[derive(Debug, Clone, Serialize)]
pub struct BookResult {
    /// "fits", "does_not_fit", "refused" (400), or "error: …" (anything else).
    pub result: String,
    pub http_status: u16,
    pub booking_id: Option<u64>,
    pub detail: Option<String>,
    pub planned_robot: Option<String>,
    pub planned_start: Option<String>,
    pub planned_end: Option<String>,
    /// When the request was made (sim clock).
    pub requested_at: String,
}

/// A booking as `GET /api/bookings` shows it at the end.
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct FinalBooking {
    pub id: u64,
    pub user: String,
    pub status: String,
    #[serde(default)]
    pub outcome: Option<String>,
    #[serde(default)]
    pub robot: Option<String>,
    #[serde(default)]
    pub scheduled_start: Option<String>,
    #[serde(default)]
    pub scheduled_end: Option<String>,
    #[serde(default)]
    pub actual_start: Option<String>,
    #[serde(default)]
    pub actual_end: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct BookingReport {
    pub label: String,
    pub user: String,
    pub request: serde_json::Value,
    pub booked: Option<BookResult>,
    #[serde(rename = "final")]
    pub final_state: Option<FinalBooking>,
    /// Every status change seen on `umr/booking/event`: (status, when, detail).
    pub history: Vec<(String, String, Option<String>)>,
}

#[derive(Debug, Clone, Serialize)]
pub struct RobotReport {
    pub robot: String,
    pub distance_m: f64,
    pub min_battery: Option<f64>,
    /// The charge it last reported.
    pub last_battery: Option<f64>,
    pub collisions: usize,
    /// When it began charging (or going to charge), each time.
    pub charging_from: Vec<String>,
    /// How far its localization was from the truth while it moved.
    pub localization_error: Option<LocErrorReport>,
    /// Where it was at the end of the run (its true position).
    pub ended_at: Option<EndedAt>,
    /// The status of the last state its robot manager published, and when that came (a robot
    /// whose processes were stopped says nothing more).
    pub last_status: Option<umr_msgs::RobotStatus>,
    pub last_state_at: Option<String>,
}

/// A robot's true position at the end of a run, map frame.
#[derive(Debug, Clone, Serialize)]
pub struct EndedAt {
    pub floor: i32,
    pub x: f64,
    pub y: f64,
}

/// A robot's localization error while moving, against the sim's ground truth, metres.
#[derive(Debug, Clone, Serialize)]
pub struct LocErrorReport {
    pub samples: usize,
    pub p50_m: f64,
    pub p95_m: f64,
    pub p99_m: f64,
    pub max_m: f64,
    /// Share of the samples over 0.08 m, the gap the safety layer keeps to mapped things.
    pub over_8cm_share: f64,
}

impl LocErrorReport {
    pub fn of(errors: &[f32]) -> Option<LocErrorReport> {
        if errors.is_empty() {
            return None;
        }
        let mut e: Vec<f64> = errors.iter().map(|&v| v as f64).collect();
        e.sort_by(f64::total_cmp);
        let q = |p: f64| e[((e.len() - 1) as f64 * p).round() as usize];
        Some(LocErrorReport {
            samples: e.len(),
            p50_m: q(0.5),
            p95_m: q(0.95),
            p99_m: q(0.99),
            max_m: q(1.0),
            over_8cm_share: e.iter().filter(|&&v| v > 0.08).count() as f64 / e.len() as f64,
        })
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct CollisionReport {
    pub robot: String,
    /// The robot's own speed then, m/s (a person can walk into a robot standing still).
    pub robot_speed_mps: f64,
    /// Whether the robot was moving toward what it touched (counted by `max_collisions`).
    pub robots_doing: bool,
    pub at: String,
    pub floor: i32,
    pub x: f64,
    pub y: f64,
    pub with: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct ExpectResult {
    pub what: String,
    pub ok: bool,
    /// False when the run could not check it (`ok` is then true: it does not fail the run).
    pub checked: bool,
    pub detail: String,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    pub requested: usize,
    pub accepted: usize,
    pub not_accepted: usize,
    pub completed: usize,
    pub failed: usize,
    pub aborted: usize,
    pub cancelled: usize,
    pub not_final: usize,
    /// Why bookings did not succeed, with counts.
    pub outcomes: BTreeMap<String, usize>,
    /// Completed / accepted.
    pub success_rate: f64,
    pub km_driven: f64,
    /// Time spent in navigation legs, minutes.
    pub navigation_minutes: f64,
    pub legs: usize,
    pub collisions: usize,
    /// Of those, the robot's own doing (it drove into what it touched).
    pub collisions_own: usize,
    pub prompts_seen: u32,
    pub prompts_answered: u32,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub scenario: String,
    pub description: String,
    pub mode: String,
    /// The bus: "tcp" or "zenoh" (processes), "in-memory" (in process).
    pub bus: String,
    pub seed: Option<u64>,
    pub rtf: f64,
    pub start: String,
    pub sim_end: Option<String>,
    pub sim_minutes: f64,
    pub wall_s: f64,
    pub passed: bool,
    pub expectations: Vec<ExpectResult>,
    pub summary: Summary,
    pub bookings: Vec<BookingReport>,
    pub robots: Vec<RobotReport>,
    pub collisions: Vec<CollisionReport>,
    pub legs: Vec<NavLeg>,
    /// What the owners of the bookings followed live saw (`followed_live`).
    pub follows: Vec<FollowReport>,
    pub figures: Vec<String>,
    /// Why the run ended.
    pub ended: String,
    /// The robots' trajectories, for the figures (not in the JSON).
    #[serde(skip)]
    pub trajectory_data: Vec<(String, crate::record::Trajectory)>,
}

/// Everything the report is made of.
pub struct Inputs<'a> {
    pub scenario: &'a Scenario,
    pub mode: &'a str,
    pub wall_s: f64,
    /// Per scenario booking (same order), what it got, if it was made.
    pub booked: &'a [Option<BookResult>],
    pub finals: &'a BTreeMap<u64, FinalBooking>,
    /// Whether the final listing could be read at all.
    pub finals_read: bool,
    pub legs: &'a [NavLeg],
    pub record: &'a Recorder,
    pub prompts_seen: u32,
    pub prompts_answered: u32,
    /// What each user's live feed carried, by user.
    pub follows: &'a BTreeMap<String, FollowLog>,
    /// The robots' true trajectories with times (for `followed_live`).
    pub truth: Option<&'a Truth>,
}
