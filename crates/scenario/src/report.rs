//! The report of a run: each booking with its request, what it got, its final status and
//! scheduled and actual times; each robot's distance; collisions; navigation legs; and every
//! expectation with whether it held. Built from what was recorded, with no I/O.

use std::collections::BTreeMap;

use serde::Serialize;
use umr_interface::timefmt;
use umr_msgs::kbase::NavLeg;
use umr_msgs::{BookingStatus, SimTime};

use crate::file::{BookExpect, Scenario};
use crate::follow::{FollowLog, FollowReport, Followed, Truth};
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

fn status_name(s: BookingStatus) -> String {
    serde_json::to_value(s)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

fn rank(status: &str) -> u8 {
    match status {
        "requested" => 0,
        "scheduled" => 1,
        "executing" => 2,
        _ => 3,
    }
}

fn is_final(status: &str) -> bool {
    rank(status) == 3
}

fn fmt(t: SimTime) -> String {
    timefmt::format_rfc3339(t)
}

fn parse_t(s: &Option<String>) -> Option<SimTime> {
    s.as_deref().and_then(|s| timefmt::parse_rfc3339(s).ok())
}

/// Builds the report and checks every expectation.
pub fn build(i: Inputs<'_>) -> Report {
    let sc = i.scenario;
    let mut bookings = Vec::new();
    let mut exps = Vec::new();
    let mut summary = Summary {
        requested: sc.bookings.len(),
        prompts_seen: i.prompts_seen,
        prompts_answered: i.prompts_answered,
        ..Summary::default()
    };
    for (n, b) in sc.bookings.iter().enumerate() {
        let booked = i.booked.get(n).cloned().flatten();
        let id = booked.as_ref().and_then(|r| r.booking_id);
        let final_state = id.and_then(|id| i.finals.get(&id).cloned());
        let history = id
            .and_then(|id| i.record.booking_history.get(&id))
            .map(|h| {
                h.iter()
                    .map(|(s, t, d)| (status_name(*s), fmt(*t), d.clone()))
                    .collect()
            })
            .unwrap_or_default();
        // The request's own expectation.
        let got = booked
            .as_ref()
            .map(|r| r.result.as_str())
            .unwrap_or("not made");
        let want = match b.expect {
            BookExpect::Fits => Some("fits"),
            BookExpect::DoesNotFit => Some("does_not_fit"),
            BookExpect::Refused => Some("refused"),
            BookExpect::Any => None,
        };
        if let Some(want) = want {
            exps.push(ExpectResult {
                checked: true,
                what: format!("booking {:?} is answered {want}", b.label),
                ok: got == want,
                detail: match &booked {
                    Some(r) => format!(
                        "got {got} (HTTP {}){}",
                        r.http_status,
                        r.detail
                            .as_ref()
                            .map(|d| format!(": {d}"))
                            .unwrap_or_default()
                    ),
                    None => "the booking was never made (the run ended first)".into(),
                },
            });
        }
        if id.is_some() {
            summary.accepted += 1;
            match final_state.as_ref().map(|f| f.status.as_str()) {
                Some("completed") => summary.completed += 1,
                Some("failed") => summary.failed += 1,
                Some("aborted") => summary.aborted += 1,
                Some("cancelled") => summary.cancelled += 1,
                _ => summary.not_final += 1,
            }
            if let Some(f) = &final_state {
                if f.status != "completed" && is_final(&f.status) {
                    let why = f.outcome.clone().unwrap_or_else(|| f.status.clone());
                    // "blocked path: at (x, y)" → "blocked path".
                    let why = why.split(':').next().unwrap_or("").trim().to_string();
                    *summary.outcomes.entry(why).or_default() += 1;
                }
            }
        } else if booked.is_some() {
            summary.not_accepted += 1;
        }
        bookings.push(BookingReport {
            label: b.label.clone(),
            user: b.user.clone(),
            request: b.request.clone(),
            booked,
            final_state,
            history,
        });
    }
    summary.success_rate = if summary.accepted > 0 {
        summary.completed as f64 / summary.accepted as f64
    } else {
        0.0
    };
    summary.km_driven = i.record.total_distance_m() / 1000.0;
    summary.legs = i.legs.len();
    summary.navigation_minutes = i.legs.iter().map(|l| l.duration_s).sum::<f64>() / 60.0;
    summary.collisions = i.record.collisions.len();
    summary.collisions_own = i.record.own_collisions();

    // Per-booking expectations.
    let mut follows = Vec::new();
    for x in &sc.expects {
        let targets: Vec<&BookingReport> = bookings
            .iter()
            .filter(|b| {
                (x.booking == "*" && b.booked.as_ref().is_some_and(|r| r.booking_id.is_some()))
                    || b.label == x.booking
            })
            .collect();
        for b in targets {
            let f = b.final_state.as_ref();
            let status = f.map(|f| f.status.clone());
            if !x.status.is_empty() {
                let want: Vec<String> = x.status.iter().map(|s| status_name(*s)).collect();
                exps.push(ExpectResult {
                    checked: true,
                    what: format!("booking {:?} ends {}", b.label, want.join(" or ")),
                    ok: status.as_ref().is_some_and(|s| want.contains(s)),
                    detail: format!(
                        "status {}{}",
                        status
                            .as_deref()
                            .unwrap_or("unknown (never accepted or not found)"),
                        f.and_then(|f| f.outcome.as_ref())
                            .map(|o| format!(", outcome {o}"))
                            .unwrap_or_default()
                    ),
                });
            }
            if let Some(r) = &x.robot {
                let got = f.and_then(|f| f.robot.clone());
                exps.push(ExpectResult {
                    checked: true,
                    what: format!("booking {:?} is done by {r}", b.label),
                    ok: got.as_deref() == Some(r.as_str()),
                    detail: format!("robot {}", got.as_deref().unwrap_or("none")),
                });
            }
            if let Some(c) = &x.outcome_contains {
                let got = f.and_then(|f| f.outcome.clone()).unwrap_or_default();
                exps.push(ExpectResult {
                    checked: true,
                    what: format!("booking {:?}'s outcome mentions {c:?}", b.label),
                    ok: got.to_lowercase().contains(&c.to_lowercase()),
                    detail: format!("outcome {got:?}"),
                });
            }
            let actual_start = f.and_then(|f| parse_t(&f.actual_start));
            let actual_end = f.and_then(|f| parse_t(&f.actual_end));
            for (what, bound, got, before) in [
                ("starts before", x.start_before, actual_start, true),
                ("ends before", x.end_before, actual_end, true),
                ("starts after", x.start_after, actual_start, false),
            ] {
                let Some(bound) = bound else { continue };
                exps.push(ExpectResult {
                    checked: true,
                    what: format!("booking {:?} {what} {}", b.label, fmt(bound)),
                    ok: got.is_some_and(|g| if before { g <= bound } else { g >= bound }),
                    detail: match got {
                        Some(g) => format!("actually {}", fmt(g)),
                        None => "it has no such time".into(),
                    },
                });
            }
            if x.followed_live {
                let what = format!(
                    "{} followed booking {:?}'s robot live on the Monitor feed",
                    b.user, b.label
                );
                let logs = i.follows;
                let id = b.booked.as_ref().and_then(|r| r.booking_id);
                let robot = f.and_then(|f| f.robot.clone());
                let (ok, detail) = match (id, robot, actual_start, actual_end) {
                    (Some(id), Some(robot), Some(start), Some(end)) => {
                        let empty = FollowLog::new(&b.user);
                        let log = logs.get(&b.user).unwrap_or(&empty);
                        let text = crate::follow::task_text(&b.request);
                        let fr = crate::follow::check(
                            log,
                            i.truth.unwrap_or(&Truth::default()),
                            &Followed {
                                label: &b.label,
                                booking_id: id,
                                robot: &robot,
                                start,
                                end,
                                task_text: &text,
                            },
                            &crate::follow::Limits::default(),
                        );
                        let r = (fr.problems.is_empty(), fr.summary());
                        follows.push(fr);
                        r
                    }
                    _ => (
                        false,
                        "the booking was never carried out by a robot (no actual start and end)"
                            .into(),
                    ),
                };
                exps.push(ExpectResult {
                    what,
                    ok,
                    checked: true,
                    detail,
                });
            }
        }
    }

    // Whole-run expectations.
    let ea = &sc.expect_all;
    let own = i.record.own_collisions();
    exps.push(ExpectResult {
        checked: true,
        what: format!(
            "at most {} collisions of a robot driving into something",
            ea.max_collisions
        ),
        ok: own <= ea.max_collisions as usize,
        detail: if i.record.collisions.is_empty() {
            "none".into()
        } else {
            format!(
                "{own} driving into something, {} something running into it: {}",
                i.record.collisions.len() - own,
                i.record
                    .collisions
                    .iter()
                    .take(6)
                    .map(|(r, c, v, o)| {
                        format!(
                            "{r} ({v:.2} m/s{}) and {} at ({:.1}, {:.1})",
                            if *o { ", its doing" } else { "" },
                            c.with,
                            c.x,
                            c.y
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            )
        },
    });
    let accepted: Vec<&BookingReport> = bookings
        .iter()
        .filter(|b| b.booked.as_ref().is_some_and(|r| r.booking_id.is_some()))
        .collect();
    if ea.nothing_lost {
        let mut lost = Vec::new();
        for b in &accepted {
            let id = b.booked.as_ref().and_then(|r| r.booking_id).unwrap_or(0);
            match &b.final_state {
                None => lost.push(format!("{} (#{id}) is gone", b.label)),
                Some(f) => {
                    if let Some(seen) = i.record.last_status(id) {
                        let seen = status_name(seen);
                        let regressed = if is_final(&seen) {
                            f.status != seen
                        } else {
                            rank(&f.status) < rank(&seen)
                        };
                        if regressed {
                            lost.push(format!(
                                "{} (#{id}) was {seen} and is now {}",
                                b.label, f.status
                            ));
                        }
                    }
                }
            }
        }
        exps.push(ExpectResult {
            checked: true,
            what: "nothing confirmed is lost".into(),
            ok: i.finals_read && lost.is_empty(),
            detail: if !i.finals_read {
                "the bookings could not be read at the end".into()
            } else if lost.is_empty() {
                format!("all {} accepted bookings are there", accepted.len())
            } else {
                lost.join("; ")
            },
        });
    }
    if ea.all_final {
        let open: Vec<String> = accepted
            .iter()
            .filter(|b| !b.final_state.as_ref().is_some_and(|f| is_final(&f.status)))
            .map(|b| {
                format!(
                    "{} ({})",
                    b.label,
                    b.final_state
                        .as_ref()
                        .map(|f| f.status.as_str())
                        .unwrap_or("unknown")
                )
            })
            .collect();
        exps.push(ExpectResult {
            checked: true,
            what: "every accepted booking is over by the end".into(),
            ok: open.is_empty(),
            detail: if open.is_empty() {
                "yes".into()
            } else {
                format!("still open: {}", open.join(", "))
            },
        });
    }
    if let Some(n) = ea.min_completed {
        exps.push(ExpectResult {
            checked: true,
            what: format!("at least {n} bookings completed"),
            ok: summary.completed >= n as usize,
            detail: format!("{} completed", summary.completed),
        });
    }
    for (what, n) in &ea.min_outcomes {
        let got: usize = summary
            .outcomes
            .iter()
            .filter(|(k, _)| k.to_lowercase().contains(&what.to_lowercase()))
            .map(|(_, v)| *v)
            .sum();
        exps.push(ExpectResult {
            checked: true,
            what: format!("at least {n} bookings not completed because of {what:?}"),
            ok: got >= *n as usize,
            detail: format!(
                "{got}; not completed: {}",
                if summary.outcomes.is_empty() {
                    "none".to_string()
                } else {
                    summary
                        .outcomes
                        .iter()
                        .map(|(k, v)| format!("{k}: {v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                }
            ),
        });
    }
    if let Some(r) = ea.min_success_rate {
        exps.push(ExpectResult {
            checked: true,
            what: format!("at least {:.0}% of accepted bookings completed", r * 100.0),
            ok: summary.success_rate + 1e-9 >= r,
            detail: format!(
                "{} of {} ({:.0}%)",
                summary.completed,
                summary.accepted,
                summary.success_rate * 100.0
            ),
        });
    }

    let robots = sc
        .robots
        .iter()
        .map(|r| RobotReport {
            robot: r.clone(),
            distance_m: i
                .record
                .trajectories
                .get(r)
                .map(|t| t.distance_m)
                .unwrap_or(0.0),
            min_battery: i.record.min_battery.get(r).copied(),
            last_battery: i.record.last_battery.get(r).copied(),
            collisions: i.record.collisions.iter().filter(|c| &c.0 == r).count(),
            charging_from: i
                .record
                .charging_from
                .get(r)
                .map(|v| v.iter().map(|t| fmt(*t)).collect())
                .unwrap_or_default(),
            localization_error: i
                .record
                .loc_errors
                .get(r)
                .and_then(|e| LocErrorReport::of(e)),
            ended_at: i.record.truth(r).map(|t| EndedAt {
                floor: t.floor,
                x: t.x,
                y: t.y,
            }),
            last_status: i.record.last_status.get(r).map(|s| s.0),
            last_state_at: i.record.last_status.get(r).map(|s| fmt(s.1)),
        })
        .collect();
    let collisions = i
        .record
        .collisions
        .iter()
        .map(|(r, c, v, own)| CollisionReport {
            robot: r.clone(),
            robot_speed_mps: *v,
            robots_doing: *own,
            at: fmt(c.stamp),
            floor: c.floor,
            x: c.x,
            y: c.y,
            with: c.with.clone(),
        })
        .collect();
    let sim_minutes = match (i.record.first, i.record.last) {
        (Some(a), Some(b)) => b.secs_since(a) / 60.0,
        _ => 0.0,
    };
    Report {
        scenario: sc.name.clone(),
        description: sc.description.clone(),
        mode: i.mode.to_string(),
        bus: String::new(),
        seed: sc.seed,
        rtf: sc.rtf,
        start: fmt(sc.start),
        sim_end: i.record.last.map(fmt),
        sim_minutes,
        wall_s: i.wall_s,
        passed: exps.iter().all(|e| e.ok),
        expectations: exps,
        summary,
        bookings,
        robots,
        collisions,
        legs: i.legs.to_vec(),
        follows,
        figures: Vec::new(),
        ended: String::new(),
        trajectory_data: Vec::new(),
    }
}

impl Report {
    /// A human-readable summary for the terminal.
    pub fn text(&self) -> String {
        let s = &self.summary;
        let mut o = format!(
            "scenario {} ({}, {} bus): {} in {:.0} s wall, {:.1} simulated minutes at rtf {}\n",
            self.scenario,
            self.mode,
            self.bus,
            if self.passed { "PASSED" } else { "FAILED" },
            self.wall_s,
            self.sim_minutes,
            self.rtf
        );
        o += &format!(
            "bookings: {} requested, {} accepted: {} completed, {} failed, {} aborted, {} \
             cancelled, {} not over\n",
            s.requested, s.accepted, s.completed, s.failed, s.aborted, s.cancelled, s.not_final
        );
        if !s.outcomes.is_empty() {
            let why: Vec<String> = s
                .outcomes
                .iter()
                .map(|(k, v)| format!("{k}: {v}"))
                .collect();
            o += &format!("not successful: {}\n", why.join(", "));
        }
        o += &format!(
            "driven {:.2} km; {} navigation legs, {:.1} minutes navigating; {} collisions; {} \
             prompts, {} answered\n",
            s.km_driven,
            s.legs,
            s.navigation_minutes,
            s.collisions,
            s.prompts_seen,
            s.prompts_answered
        );
        for r in &self.robots {
            if let Some(l) = &r.localization_error {
                o += &format!(
                    "{}: localization error while moving p50 {:.3} m, p95 {:.3} m, p99 {:.3} m, \
                     max {:.3} m, {:.2}% over 0.08 m ({} samples)\n",
                    r.robot,
                    l.p50_m,
                    l.p95_m,
                    l.p99_m,
                    l.max_m,
                    l.over_8cm_share * 100.0,
                    l.samples
                );
            }
        }
        for b in &self.bookings {
            let f = b.final_state.as_ref();
            o += &format!(
                "  {:<16} {:<6} {:<13} {:<8} {}\n",
                b.label,
                b.user,
                b.booked
                    .as_ref()
                    .map(|r| r.result.as_str())
                    .unwrap_or("not made"),
                f.map(|f| f.status.as_str()).unwrap_or("-"),
                f.and_then(|f| f.outcome.as_deref()).unwrap_or("")
            );
        }
        for e in &self.expectations {
            o += &format!(
                "  [{}] {} — {}\n",
                if !e.checked {
                    "--"
                } else if e.ok {
                    "ok"
                } else {
                    "FAIL"
                },
                e.what,
                e.detail
            );
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::file::test_scenario as scenario;
    use umr_msgs::BookingEvent;

    const WATER: &str = r#"
[[book]]
label = "water"
at = "18:36"
user = "alice"
request = { kind = "transport", from = "7705", to = "7005", object = "a bottle of water", when = { asap = true } }

[[expect]]
booking = "water"
status = ["completed"]
followed_live = true
"#;

    fn t(s: &str) -> SimTime {
        timefmt::parse_rfc3339(s).unwrap()
    }

    /// The booking made and completed by cobot1 from 18:40 to 18:41.
    fn inputs_for<'a>(
        sc: &'a Scenario,
        booked: &'a [Option<BookResult>],
        finals: &'a BTreeMap<u64, FinalBooking>,
        record: &'a Recorder,
        follows: &'a BTreeMap<String, FollowLog>,
        truth: Option<&'a Truth>,
    ) -> Inputs<'a> {
        Inputs {
            scenario: sc,
            mode: "test",
            wall_s: 1.0,
            booked,
            finals,
            finals_read: true,
            legs: &[],
            record,
            prompts_seen: 0,
            prompts_answered: 0,
            follows,
            truth,
        }
    }

    fn made() -> (Vec<Option<BookResult>>, BTreeMap<u64, FinalBooking>) {
        let booked = vec![Some(BookResult {
            result: "fits".into(),
            http_status: 201,
            booking_id: Some(12),
            detail: None,
            planned_robot: Some("cobot1".into()),
            planned_start: None,
            planned_end: None,
            requested_at: "2026-12-14T18:36:00Z".into(),
        })];
        let finals = BTreeMap::from([(
            12,
            FinalBooking {
                id: 12,
                user: "alice".into(),
                status: "completed".into(),
                outcome: Some("success".into()),
                robot: Some("cobot1".into()),
                actual_start: Some("2026-12-14T18:40:00Z".into()),
                actual_end: Some("2026-12-14T18:41:00Z".into()),
                ..FinalBooking::default()
            },
        )]);
        (booked, finals)
    }

    #[test]
    fn followed_live_fails_when_she_saw_nothing_and_passes_on_a_live_feed() {
        let sc = scenario(WATER);
        let (booked, finals) = made();
        let record = Recorder::default();
        let mut truth = Truth::default();
        let mut log = FollowLog::new("alice");
        let t0 = t("2026-12-14T18:40:00Z");
        for i in 0..=600 {
            let at = t0.plus_secs(i as f64 * 0.1);
            let x = 20.0 + 0.05 * i as f64;
            truth.add(
                "cobot1",
                crate::follow::TruthPoint {
                    t: at,
                    floor: 7,
                    x,
                    y: 44.0,
                },
            );
            if i % 5 == 0 {
                let data = serde_json::json!({"state": {
                    "robot": "cobot1", "stamp": at.0, "floor": 7,
                    "pose": {"x": x, "y": 44.0, "theta": 0.0}, "battery": 0.9,
                    "status": "executing", "booking_id": 12, "step": null,
                    "progress": "Going to 7705 to pick up a bottle of water", "path": []}});
                log.event(at, "robot", &data.to_string());
            }
        }
        let empty = BTreeMap::from([("alice".to_string(), FollowLog::new("alice"))]);
        let r = build(inputs_for(
            &sc,
            &booked,
            &finals,
            &record,
            &empty,
            Some(&truth),
        ));
        let e = r
            .expectations
            .iter()
            .find(|e| e.what.contains("followed"))
            .unwrap();
        assert!(!e.ok && e.checked, "{e:?}");
        assert!(
            e.detail.contains("no update of cobot1 reached alice"),
            "{e:?}"
        );
        assert!(!r.passed);

        let logs = BTreeMap::from([("alice".to_string(), log)]);
        let r = build(inputs_for(
            &sc,
            &booked,
            &finals,
            &record,
            &logs,
            Some(&truth),
        ));
        assert!(r.passed, "{:?}", r.expectations);
        assert_eq!(r.follows.len(), 1);
        assert_eq!(r.follows[0].updates, 121);
        assert!(r.follows[0].task_text_seen);
    }

    /// Four bookings (one completed, one failed for a low battery, one refused that was to
    /// fit, one never made), a collision of each kind, a robot that charged, and every kind of
    /// expectation: the whole report, pinned.
    const RICH: &str = r#"
[[book]]
label = "water"
at = "18:36"
user = "alice"
request = { kind = "transport", from = "7705", to = "7005", object = "a bottle of water", when = { asap = true } }
[[book]]
label = "visit"
at = "18:37"
user = "bob"
request = { kind = "goto", room = "7024", when = { asap = true } }
[[book]]
label = "crowded"
at = "18:38"
user = "bob"
request = { kind = "goto", room = "7024", when = { asap = true } }
[[book]]
label = "late"
at = "19:20"
user = "alice"
request = { kind = "goto", room = "7024", when = { asap = true } }
expect = "does_not_fit"
[[book]]
label = "lost"
at = "18:39"
user = "alice"
request = { kind = "goto", room = "7024", when = { asap = true } }
expect = "any"
[[expect]]
booking = "water"
status = ["completed"]
robot = "cobot1"
outcome_contains = "SUCC"
start_before = "18:45"
end_before = "18:41"
start_after = "18:39"
[[expect]]
booking = "*"
status = ["completed", "aborted"]
robot = "cobot2"
[[expect]]
booking = "crowded"
start_before = "18:50"
[[expect]]
booking = "visit"
outcome_contains = "reserve"
followed_live = true
[expect_all]
max_collisions = 0
min_completed = 2
min_success_rate = 0.5
min_outcomes = { "low battery" = 1, "blocked" = 1 }
"#;

    fn rich_report() -> Report {
        let sc = scenario(RICH);
        let res = |id: Option<u64>, result: &str, status: u16, robot: Option<&str>| {
            Some(BookResult {
                result: result.into(),
                http_status: status,
                booking_id: id,
                detail: (status != 201).then(|| "no robot is free then".into()),
                planned_robot: robot.map(String::from),
                planned_start: robot.map(|_| "2026-12-14T18:40:00Z".into()),
                planned_end: None,
                requested_at: "2026-12-14T18:36:00Z".into(),
            })
        };
        let booked = vec![
            res(Some(12), "fits", 201, Some("cobot1")),
            res(Some(13), "fits", 201, Some("cobot2")),
            res(None, "does_not_fit", 409, None),
            None,
            res(Some(14), "fits", 201, Some("cobot2")),
        ];
        let fin =
            |id: u64, user: &str, status: &str, outcome: Option<&str>, robot: &str| FinalBooking {
                id,
                user: user.into(),
                status: status.into(),
                outcome: outcome.map(String::from),
                robot: Some(robot.into()),
                actual_start: Some("2026-12-14T18:40:00Z".into()),
                actual_end: Some("2026-12-14T18:41:00Z".into()),
                ..FinalBooking::default()
            };
        let finals = BTreeMap::from([
            (12, fin(12, "alice", "completed", Some("success"), "cobot1")),
            (
                13,
                fin(
                    13,
                    "bob",
                    "failed",
                    Some("low battery: battery at 14% is below the 15% reserve"),
                    "cobot2",
                ),
            ),
        ]);
        let mut record = Recorder::default();
        record.clock(t("2026-12-14T18:35:00Z"));
        record.clock(t("2026-12-14T18:50:30Z"));
        let odom = |x: f64, vx: f64| umr_msgs::Odometry {
            stamp: t("2026-12-14T18:40:00Z"),
            floor: 7,
            pose: umr_msgs::Pose {
                x,
                y: 44.0,
                theta: 0.0,
            },
            velocity: umr_msgs::Twist {
                vx,
                vy: 0.0,
                omega: 0.0,
            },
        };
        for k in 0..=20 {
            record.ground_truth("cobot1", &odom(20.0 + k as f64 * 0.5, 0.5));
        }
        let hit = |x: f64, with: &str| umr_msgs::Collision {
            stamp: t("2026-12-14T18:41:00Z"),
            floor: 7,
            x,
            y: 44.0,
            with: with.into(),
        };
        record.collision("cobot1", hit(30.5, "wall"));
        record.collision("cobot1", hit(29.5, "person:p1"));
        record.battery("cobot2", 0.5);
        record.battery("cobot2", 0.14);
        record.battery("cobot2", 0.2);
        record.charging("cobot2", true, t("2026-12-14T18:45:00Z"));
        record.last_status.insert(
            "cobot2".into(),
            (umr_msgs::RobotStatus::Charging, t("2026-12-14T18:50:00Z")),
        );
        record
            .loc_errors
            .insert("cobot1".into(), vec![0.01, 0.02, 0.1]);
        let ev = |id: u64, status, at: &str| BookingEvent {
            booking_id: id,
            user: "bob".into(),
            status,
            robot: None,
            planned_start: None,
            planned_end: None,
            detail: Some("why".into()),
            stamp: t(at),
        };
        record.booking(&ev(13, BookingStatus::Scheduled, "2026-12-14T18:37:00Z"));
        record.booking(&ev(13, BookingStatus::Executing, "2026-12-14T18:40:00Z"));
        record.booking(&ev(13, BookingStatus::Failed, "2026-12-14T18:41:00Z"));
        record.booking(&ev(14, BookingStatus::Completed, "2026-12-14T18:44:00Z"));
        let legs = vec![NavLeg {
            robot: "cobot1".into(),
            booking_id: Some(12),
            stamp: t("2026-12-14T18:41:00Z"),
            distance_m: 30.0,
            duration_s: 90.0,
            arrived: true,
        }];
        let follows = BTreeMap::new();
        let mut i = inputs_for(&sc, &booked, &finals, &record, &follows, None);
        i.legs = &legs;
        i.prompts_seen = 3;
        i.prompts_answered = 2;
        build(i)
    }

    #[test]
    fn the_whole_report_is_pinned() {
        let r = rich_report();
        let got = format!(
            "{}\n{}",
            serde_json::to_string_pretty(&r).unwrap(),
            r.text()
        );
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("src/report/testdata/rich-report.txt");
        if std::env::var_os("UMR_PIN_WRITE").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &got).unwrap();
        }
        let want = std::fs::read_to_string(&path).unwrap();
        assert!(got == want, "the report changed; got:\n{got}");
    }

    #[test]
    fn min_outcomes_counts_the_reasons_of_failures() {
        let sc = scenario(
            "[[book]]\nlabel = \"v\"\nat = \"18:36\"\nuser = \"bob\"\n\
             request = { kind = \"goto\", room = \"7024\", when = { asap = true } }\n\
             [expect_all]\nmin_outcomes = { \"low battery\" = 1 }\n",
        );
        let (booked, mut finals) = made();
        let record = Recorder::default();
        let ok = |finals: &BTreeMap<u64, FinalBooking>| {
            let r = build(inputs_for(
                &sc,
                &booked,
                finals,
                &record,
                &BTreeMap::new(),
                None,
            ));
            let e = r
                .expectations
                .iter()
                .find(|e| e.what.contains("low battery"))
                .unwrap()
                .clone();
            e.ok
        };
        assert!(!ok(&finals), "a completed booking is no low battery");
        let f = finals.get_mut(&12).unwrap();
        f.status = "failed".into();
        f.outcome = Some("low battery: battery at 14% is below the 15% reserve".into());
        assert!(ok(&finals));
    }
}
