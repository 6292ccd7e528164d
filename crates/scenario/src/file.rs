//! The scenario file (TOML; the format is documented in `docs/scenarios.md`): loading, and
//! every check that can be made before anything runs. Every problem found is reported, each
//! naming the file and the entry (`book[3].request.from: no location "7999" on the map`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use serde::Deserialize;
use umr_interface::timefmt::{self, Zone};
use umr_msgs::{LaunchCommand, SimCommand, SimTime};

/// A scenario that could not be loaded: the file and every problem in it.
#[derive(Debug, thiserror::Error)]
#[error("{}: {}", file.display(), problems.join("; "))]
pub struct ScenarioError {
    pub file: PathBuf,
    pub problems: Vec<String>,
}

fn default_rtf() -> f64 {
    10.0
}
fn default_settle() -> f64 {
    20.0
}
fn default_answer_after() -> f64 {
    5.0
}
fn yes() -> bool {
    true
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    name: String,
    #[serde(default)]
    description: String,
    config: PathBuf,
    start: String,
    #[serde(default = "default_rtf")]
    rtf: f64,
    #[serde(default)]
    seed: Option<u64>,
    #[serde(default)]
    people: Option<u32>,
    /// The latest clock time the run goes on to (it ends earlier once everything is over).
    end: String,
    #[serde(default = "default_settle")]
    settle_s: f64,
    #[serde(default)]
    robots: BTreeMap<String, RawRobot>,
    #[serde(default)]
    book: Vec<RawBook>,
    #[serde(default)]
    random_bookings: Vec<RawRandom>,
    #[serde(default)]
    cancel: Vec<RawCancel>,
    #[serde(default)]
    answer: Vec<RawAnswer>,
    #[serde(default)]
    sim: Vec<RawSim>,
    #[serde(default)]
    process: Vec<RawProcess>,
    #[serde(default)]
    expect: Vec<RawExpect>,
    #[serde(default)]
    expect_all: ExpectAll,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    #[serde(default)]
    battery: Option<f64>,
    /// A worn battery: the share of a new battery's capacity it still holds.
    #[serde(default)]
    battery_capacity: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBook {
    label: String,
    #[serde(default)]
    at: Option<String>,
    #[serde(default)]
    after_s: Option<f64>,
    user: String,
    request: toml::Table,
    #[serde(default)]
    expect: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRandom {
    count: usize,
    kind: String,
    users: Vec<String>,
    #[serde(default)]
    floor: Option<i32>,
    #[serde(default)]
    location_kind: Option<String>,
    from: String,
    until: String,
    #[serde(default)]
    object: Option<String>,
    /// "asap" (default) or a window of this many minutes starting at the booking time.
    #[serde(default)]
    window_min: Option<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCancel {
    booking: String,
    #[serde(default)]
    at: Option<String>,
    #[serde(default)]
    after_s: Option<f64>,
    /// Cancel when the booking reaches this status ("executing"), `after_s` later.
    #[serde(default)]
    on: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAnswer {
    #[serde(default)]
    robot: Option<String>,
    #[serde(default)]
    near: Option<String>,
    #[serde(default)]
    contains: Option<String>,
    #[serde(default)]
    booking: Option<String>,
    #[serde(default = "default_answer_after")]
    after_s: f64,
    #[serde(default)]
    button: Option<String>,
    #[serde(default)]
    ignore: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSim {
    #[serde(default)]
    at: Option<String>,
    #[serde(default)]
    after_s: Option<f64>,
    /// When this robot starts a task (at `not_before` or later), plus `after_s`.
    #[serde(default)]
    on_task_of: Option<String>,
    #[serde(default)]
    not_before: Option<String>,
    command: toml::Table,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProcess {
    #[serde(default)]
    at: Option<String>,
    #[serde(default)]
    after_s: Option<f64>,
    /// "kill" (a crash: the restart policy applies), "stop" (stays down) or "start".
    action: String,
    #[serde(default)]
    process: Option<String>,
    /// Shorthand for every process of one robot (robot manager, navigation, behaviour
    /// planner, onboard UI).
    #[serde(default)]
    robot: Option<String>,
    /// Wait for the booking to reach this status first ("executing"), then `after_s`.
    #[serde(default)]
    on: Option<String>,
    #[serde(default)]
    booking: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExpect {
    /// A booking's label, or `*` for every booking.
    booking: String,
    #[serde(default)]
    status: Vec<String>,
    #[serde(default)]
    robot: Option<String>,
    #[serde(default)]
    outcome_contains: Option<String>,
    #[serde(default)]
    start_before: Option<String>,
    #[serde(default)]
    end_before: Option<String>,
    #[serde(default)]
    start_after: Option<String>,
    /// The booking's owner follows the robot live on the web's Monitor feed while it executes.
    #[serde(default)]
    followed_live: bool,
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

/// Loads and checks the scenario at `path` (with its config and map).
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let err = |p: Vec<String>| ScenarioError {
        file: path.to_path_buf(),
        problems: p,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(vec![format!("cannot read: {e}")]))?;
    parse(&text, path)
}

/// Parses and checks a scenario; `path` is where it came from (relative paths are relative
/// to its folder).
pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
    let err = |p: Vec<String>| ScenarioError {
        file: path.to_path_buf(),
        problems: p,
    };
    let raw: Raw = toml::from_str(text).map_err(|e| err(vec![e.to_string()]))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let config_path = dir.join(&raw.config);
    let cfg = umr_config::SystemConfig::load(&config_path)
        .map_err(|e| err(vec![format!("config {}: {e}", raw.config.display())]))?;
    let building =
        umr_map::load(cfg.map_path()).map_err(|e| err(vec![format!("the config's map: {e}")]))?;
    let mut p = Vec::new();
    let zone = Zone::hours(cfg.system.utc_offset_hours);

    if raw.name.trim().is_empty() {
        p.push("name must not be empty".into());
    }
    if !(raw.rtf.is_finite() && raw.rtf > 0.0 && raw.rtf <= 1000.0) {
        p.push(format!("rtf must be within (0, 1000], got {}", raw.rtf));
    }
    if !(raw.settle_s.is_finite() && raw.settle_s >= 0.0) {
        p.push(format!("settle_s must be >= 0, got {}", raw.settle_s));
    }
    let start = match timefmt::parse_rfc3339(&raw.start) {
        Ok(t) => t,
        Err(e) => {
            p.push(format!("start: {e} (write it as 2026-12-14T18:35:00Z)"));
            return Err(err(p));
        }
    };
    // A clock time of the start's day ("18:40"), or RFC 3339; never before the start.
    let clock = |what: &str, s: &str, p: &mut Vec<String>| -> Option<SimTime> {
        let t = if s.contains('T') {
            timefmt::parse_rfc3339(s)
        } else {
            parse_clock(s, start, zone)
        };
        match t {
            Ok(t) if t < start => {
                p.push(format!("{what}: {s:?} is before the start {}", raw.start));
                None
            }
            Ok(t) => Some(t),
            Err(e) => {
                p.push(format!("{what}: {e}"));
                None
            }
        }
    };
    let end = clock("end", &raw.end, &mut p).unwrap_or(start);
    let when = |what: &str,
                at: &Option<String>,
                after_s: Option<f64>,
                on: Option<(&str, &Option<String>)>,
                p: &mut Vec<String>|
     -> Option<When> {
        if let Some((booking, Some(status))) = on {
            let status = match parse_status(status) {
                Ok(s) => s,
                Err(e) => {
                    p.push(format!("{what}.on: {e}"));
                    return None;
                }
            };
            if at.is_some() {
                p.push(format!("{what}: give either `on` (with `after_s`) or `at`"));
            }
            let delay_s = after_s.unwrap_or(0.0);
            if !(delay_s.is_finite() && delay_s >= 0.0) {
                p.push(format!("{what}.after_s must be >= 0"));
            }
            return Some(When::OnStatus {
                booking: booking.to_string(),
                status,
                delay_s,
            });
        }
        match (at, after_s) {
            (Some(a), None) => clock(&format!("{what}.at"), a, p).map(When::At),
            (None, Some(s)) if s.is_finite() && s >= 0.0 => Some(When::At(start.plus_secs(s))),
            (None, Some(s)) => {
                p.push(format!("{what}.after_s must be >= 0, got {s}"));
                None
            }
            (Some(_), Some(_)) => {
                p.push(format!("{what}: give `at` or `after_s`, not both"));
                None
            }
            (None, None) => {
                p.push(format!("{what}: give `at` (a clock time) or `after_s`"));
                None
            }
        }
    };
    let location = |name: &str| building.locations().find(|l| l.name == name);
    let robots: Vec<String> = cfg.robots.iter().map(|r| r.id.clone()).collect();

    let mut robot_battery = BTreeMap::new();
    let mut robot_battery_capacity = BTreeMap::new();
    for (id, r) in &raw.robots {
        if !robots.contains(id) {
            p.push(format!(
                "robots.{id}: no such robot in the config (it has {})",
                robots.join(", ")
            ));
        }
        if let Some(b) = r.battery {
            if !(0.0..=1.0).contains(&b) {
                p.push(format!("robots.{id}.battery must be within 0..=1, got {b}"));
            }
            robot_battery.insert(id.clone(), b);
        }
        if let Some(c) = r.battery_capacity {
            if let Err(e) = umr_config::check_battery_capacity(c) {
                p.push(format!("robots.{id}.{e}"));
            }
            robot_battery_capacity.insert(id.clone(), c);
        }
    }

    let mut users = BTreeSet::new();
    let mut bookings = Vec::new();
    let mut labels = BTreeSet::new();
    for (i, b) in raw.book.iter().enumerate() {
        let what = format!("book[{i}] ({})", b.label);
        if !labels.insert(b.label.clone()) || b.label == "*" {
            p.push(format!("{what}: label {:?} used twice (or `*`)", b.label));
        }
        let at = match when(&what, &b.at, b.after_s, None, &mut p) {
            Some(When::At(t)) => t,
            _ => start,
        };
        let expect = match b.expect.as_deref() {
            None | Some("fits") => BookExpect::Fits,
            Some("does_not_fit") => BookExpect::DoesNotFit,
            Some("refused") => BookExpect::Refused,
            Some("any") => BookExpect::Any,
            Some(o) => {
                p.push(format!(
                    "{what}.expect: {o:?} is not one of fits, does_not_fit, refused, any"
                ));
                BookExpect::Any
            }
        };
        let request = match serde_json::to_value(&b.request) {
            Ok(v) => v,
            Err(e) => {
                p.push(format!("{what}.request: {e}"));
                continue;
            }
        };
        if expect != BookExpect::Refused {
            for field in ["room", "from", "to"] {
                if let Some(name) = request.get(field).and_then(|v| v.as_str()) {
                    if location(name).is_none() {
                        p.push(format!(
                            "{what}.request.{field}: no location {name:?} on the map"
                        ));
                    }
                }
            }
            if request.get("when").is_none() {
                p.push(format!(
                    "{what}.request.when is missing ({{asap = true}}, {{at = \"18:40\"}} or \
                     {{window = [\"18:40\", \"19:30\"]}})"
                ));
            }
        }
        check_user(&what, &b.user, &cfg, &mut p);
        users.insert(b.user.clone());
        bookings.push(Booking {
            label: b.label.clone(),
            at,
            user: b.user.clone(),
            request,
            expect,
        });
    }

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(raw.seed.unwrap_or(cfg.sim.seed));
    for (i, r) in raw.random_bookings.iter().enumerate() {
        let what = format!("random_bookings[{i}]");
        let (Some(from), Some(until)) = (
            clock(&format!("{what}.from"), &r.from, &mut p),
            clock(&format!("{what}.until"), &r.until, &mut p),
        ) else {
            continue;
        };
        if until < from {
            p.push(format!("{what}: until is before from"));
            continue;
        }
        if r.users.is_empty() {
            p.push(format!("{what}.users must name at least one user"));
            continue;
        }
        for u in &r.users {
            check_user(&what, u, &cfg, &mut p);
            users.insert(u.clone());
        }
        let kind = r.location_kind.as_deref().unwrap_or("office");
        let places: Vec<String> = building
            .locations()
            .filter(|l| {
                format!("{:?}", l.kind).eq_ignore_ascii_case(&kind.replace('_', ""))
                    && r.floor.is_none_or(|f| l.floor == f)
            })
            .map(|l| l.name.clone())
            .collect();
        if places.len() < 2 {
            p.push(format!(
                "{what}: fewer than two locations of kind {kind:?}{} on the map",
                r.floor
                    .map(|f| format!(" on floor {f}"))
                    .unwrap_or_default()
            ));
            continue;
        }
        if !["transport", "goto", "message", "escort"].contains(&r.kind.as_str()) {
            p.push(format!(
                "{what}.kind: {:?} is not one of transport, goto, message, escort",
                r.kind
            ));
            continue;
        }
        let mut times: Vec<i64> = (0..r.count)
            .map(|_| rng.random_range(from.0..=until.0))
            .collect();
        times.sort_unstable();
        for (n, t) in times.into_iter().enumerate() {
            let a = places.choose(&mut rng).expect("two places").clone();
            let b = loop {
                let b = places.choose(&mut rng).expect("two places");
                if *b != a {
                    break b.clone();
                }
            };
            let user = r.users.choose(&mut rng).expect("a user").clone();
            let at = SimTime(t);
            let when = match r.window_min {
                None => serde_json::json!({"asap": true}),
                Some(m) => serde_json::json!({"window": [
                    timefmt::format_rfc3339(at.plus_secs(60.0)),
                    timefmt::format_rfc3339(at.plus_secs(60.0 + m as f64 * 60.0)),
                ]}),
            };
            let object = r.object.clone().unwrap_or_else(|| "a parcel".into());
            let request = match r.kind.as_str() {
                "transport" => {
                    serde_json::json!({"kind": "transport", "from": a, "to": b, "object": object, "when": when})
                }
                "goto" => serde_json::json!({"kind": "goto", "room": b, "when": when}),
                "message" => {
                    serde_json::json!({"kind": "message", "room": b, "message": object, "when": when})
                }
                _ => serde_json::json!({"kind": "escort", "from": a, "to": b, "when": when}),
            };
            let label = format!("{}-{}-{}", r.kind, i, n + 1);
            labels.insert(label.clone());
            bookings.push(Booking {
                label,
                at,
                user,
                request,
                expect: BookExpect::Any,
            });
        }
    }
    bookings.sort_by_key(|b| b.at);

    let mut cancels = Vec::new();
    for (i, c) in raw.cancel.iter().enumerate() {
        let what = format!("cancel[{i}]");
        if !labels.contains(&c.booking) {
            p.push(format!(
                "{what}.booking: no booking labelled {:?}",
                c.booking
            ));
        }
        if let Some(w) = when(
            &what,
            &c.at,
            c.after_s,
            Some((c.booking.as_str(), &c.on)),
            &mut p,
        ) {
            cancels.push(Cancel {
                booking: c.booking.clone(),
                when: w,
            });
        }
    }

    let mut answers = Vec::new();
    for (i, a) in raw.answer.iter().enumerate() {
        let what = format!("answer[{i}]");
        if let Some(r) = &a.robot {
            if !robots.contains(r) {
                p.push(format!("{what}.robot: no robot {r:?} in the config"));
            }
        }
        if let Some(b) = &a.booking {
            if !labels.contains(b) {
                p.push(format!("{what}.booking: no booking labelled {b:?}"));
            }
        }
        let near = match &a.near {
            None => None,
            Some(n) => match location(n) {
                Some(l) => Some((n.clone(), l.floor, l.pose.x, l.pose.y)),
                None => {
                    p.push(format!("{what}.near: no location {n:?} on the map"));
                    None
                }
            },
        };
        if !(a.after_s.is_finite() && a.after_s >= 0.0) {
            p.push(format!("{what}.after_s must be >= 0"));
        }
        answers.push(AnswerRule {
            robot: a.robot.clone(),
            near,
            contains: a.contains.clone(),
            booking: a.booking.clone(),
            after_s: a.after_s,
            button: a.button.clone(),
            ignore: a.ignore,
        });
    }

    let mut sim = Vec::new();
    for (i, s) in raw.sim.iter().enumerate() {
        let what = format!("sim[{i}]");
        let json = serde_json::to_vec(&s.command).unwrap_or_default();
        let command = match umr_msgs::decode::<SimCommand>(umr_msgs::keys::SIM_CONTROL, &json) {
            Ok(c) => c,
            Err(e) => {
                p.push(format!("{what}.command: {e}"));
                continue;
            }
        };
        if let Some(robot) = &s.on_task_of {
            if !robots.contains(robot) {
                p.push(format!(
                    "{what}.on_task_of: no robot {robot:?} in the config"
                ));
                continue;
            }
            if s.at.is_some() {
                p.push(format!(
                    "{what}: give either `on_task_of` (with `not_before`, `after_s`) or `at`"
                ));
                continue;
            }
            let not_before = match &s.not_before {
                Some(t) => match clock(&format!("{what}.not_before"), t, &mut p) {
                    Some(t) => t,
                    None => continue,
                },
                None => start,
            };
            let delay_s = s.after_s.unwrap_or(0.0);
            if !(delay_s.is_finite() && delay_s >= 0.0) {
                p.push(format!("{what}.after_s must be >= 0, got {delay_s}"));
                continue;
            }
            sim.push(SimEvent {
                when: When::OnTask {
                    robot: robot.clone(),
                    not_before,
                    delay_s,
                },
                command,
            });
            continue;
        }
        if s.not_before.is_some() {
            p.push(format!("{what}.not_before goes with `on_task_of`"));
            continue;
        }
        if let Some(w) = when(&what, &s.at, s.after_s, None, &mut p) {
            sim.push(SimEvent { when: w, command });
        }
    }

    let mut processes = Vec::new();
    for (i, e) in raw.process.iter().enumerate() {
        let what = format!("process[{i}]");
        let labels_of: Vec<String> = match (&e.process, &e.robot) {
            (Some(pr), None) => vec![pr.clone()],
            (None, Some(r)) if robots.contains(r) => robot_processes(r),
            (None, Some(r)) => {
                p.push(format!("{what}.robot: no robot {r:?} in the config"));
                continue;
            }
            _ => {
                p.push(format!("{what}: give `process` (a label) or `robot`"));
                continue;
            }
        };
        let commands = labels_of
            .into_iter()
            .filter_map(|process| match e.action.as_str() {
                "kill" => Some(LaunchCommand::Kill { process }),
                "stop" => Some(LaunchCommand::Stop { process }),
                "start" => Some(LaunchCommand::Start { process }),
                o => {
                    p.push(format!(
                        "{what}.action: {o:?} is not one of kill, stop, start"
                    ));
                    None
                }
            })
            .collect();
        let on = e.booking.as_deref().map(|b| (b, &e.on));
        if e.on.is_some() && e.booking.is_none() {
            p.push(format!("{what}: `on` needs `booking`"));
        }
        if let Some(b) = &e.booking {
            if !labels.contains(b) {
                p.push(format!("{what}.booking: no booking labelled {b:?}"));
            }
        }
        if let Some(w) = when(&what, &e.at, e.after_s, on, &mut p) {
            processes.push(ProcessEvent { when: w, commands });
        }
    }

    let mut expects = Vec::new();
    for (i, x) in raw.expect.iter().enumerate() {
        let what = format!("expect[{i}] ({})", x.booking);
        if x.booking != "*" && !labels.contains(&x.booking) {
            p.push(format!(
                "{what}.booking: no booking labelled {:?}",
                x.booking
            ));
        }
        let mut status = Vec::new();
        for s in &x.status {
            match parse_status(s) {
                Ok(s) => status.push(s),
                Err(e) => p.push(format!("{what}.status: {e}")),
            }
        }
        let mut t = |f: &str, v: &Option<String>| {
            v.as_ref()
                .and_then(|s| clock(&format!("{what}.{f}"), s, &mut p))
        };
        let start_before = t("start_before", &x.start_before);
        let end_before = t("end_before", &x.end_before);
        let start_after = t("start_after", &x.start_after);
        if x.followed_live && x.booking == "*" {
            p.push(format!(
                "{what}.followed_live: name one booking's label (its owner follows it), not `*`"
            ));
        }
        expects.push(Expect {
            booking: x.booking.clone(),
            status,
            robot: x.robot.clone(),
            outcome_contains: x.outcome_contains.clone(),
            start_before,
            end_before,
            start_after,
            followed_live: x.followed_live,
        });
    }
    if let Some(r) = raw.expect_all.min_success_rate {
        if !(0.0..=1.0).contains(&r) {
            p.push(format!(
                "expect_all.min_success_rate must be within 0..=1, got {r}"
            ));
        }
    }
    if end <= start {
        p.push("end must be after start".into());
    }
    for b in &bookings {
        if b.at > end {
            p.push(format!("booking {:?} is made after the end", b.label));
        }
    }
    if !p.is_empty() {
        return Err(err(p));
    }
    Ok(Scenario {
        source: path.to_path_buf(),
        name: raw.name,
        description: raw.description,
        config: config_path,
        start,
        end,
        zone,
        rtf: raw.rtf,
        seed: raw.seed,
        people: raw.people,
        settle_s: raw.settle_s,
        robot_battery,
        robot_battery_capacity,
        bookings,
        cancels,
        answers,
        sim,
        processes,
        expects,
        expect_all: raw.expect_all,
        robots,
        users,
    })
}

fn check_user(what: &str, user: &str, cfg: &umr_config::SystemConfig, p: &mut Vec<String>) {
    if !cfg.users.demo.iter().any(|u| u == user) {
        p.push(format!(
            "{what}: user {user:?} is not a demo account of the config (demo = [{}]); \
             scenarios log in as demo accounts",
            cfg.users.demo.join(", ")
        ));
    }
}

/// "HH:MM" or "HH:MM:SS" on the start's day, in the building's zone.
fn parse_clock(s: &str, start: SimTime, zone: Zone) -> Result<SimTime, String> {
    let (hm, secs) = match s.matches(':').count() {
        2 => {
            let (hm, sec) = s.rsplit_once(':').expect("two colons");
            let sec: u32 = sec
                .parse()
                .ok()
                .filter(|v| *v < 60 && sec.len() == 2)
                .ok_or_else(|| format!("seconds of {s:?} must be two digits below 60"))?;
            (hm, sec)
        }
        _ => (s, 0),
    };
    timefmt::parse_hhmm(hm, start, zone).map(|t| t.plus_secs(secs as f64))
}

fn parse_status(s: &str) -> Result<umr_msgs::BookingStatus, String> {
    serde_json::from_value(serde_json::Value::String(s.to_string())).map_err(|_| {
        format!(
            "{s:?} is not a booking status (requested, scheduled, executing, completed, \
             failed, cancelled, aborted)"
        )
    })
}

/// A scenario of `body` (entries after the header: start 18:35, end 19:30 on 2026-12-14, the
/// default config), for the crate's unit tests.
#[cfg(test)]
pub(crate) fn test_scenario(body: &str) -> Scenario {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let text = format!(
        "name = \"t\"\nconfig = \"../config/default.toml\"\nstart = \"2026-12-14T18:35:00Z\"\n\
         end = \"19:30\"\n{body}"
    );
    parse(&text, &dir.join("t.toml")).unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_body(body: &str) -> Result<Scenario, ScenarioError> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let text = format!(
            "name = \"t\"\nconfig = \"../config/default.toml\"\nstart = \"2026-12-14T18:35:00Z\"\n\
             end = \"19:30\"\n{body}"
        );
        parse(&text, &dir.join("t.toml"))
    }

    const VISIT: &str = "[[book]]\nlabel = \"v\"\nat = \"18:36\"\nuser = \"bob\"\n\
                         request = { kind = \"goto\", room = \"7024\", when = { asap = true } }\n";

    /// One of every problem the parser finds, in the order it reports them (the message of
    /// each names what and where; users and the docs rely on them).
    const EVERY_PROBLEM: &str = r#"rtf = 0
settle_s = -1
[robots.cobot9]
battery = 2
[robots.cobot1]
battery = 1.5
[[book]]
label = "a"
at = "18:00"
user = "mallory"
request = { kind = "transport", from = "7999", to = "7005", object = "x" }
expect = "maybe"
[[book]]
label = "a"
after_s = -5
user = "bob"
request = { kind = "goto", room = "7024", when = { asap = true } }
[[book]]
label = "late"
at = "20:00"
user = "bob"
request = { kind = "goto", room = "7024", when = { asap = true } }
[[book]]
label = "*"
at = "18:40"
after_s = 1
user = "alice"
request = { kind = "goto", room = "nowhere" }
expect = "refused"
[[book]]
label = "neither"
user = "alice"
request = { kind = "goto", room = "7024", when = { asap = true } }
[[random_bookings]]
count = 2
kind = "fly"
users = ["bob"]
from = "18:40"
until = "18:50"
[[random_bookings]]
count = 1
kind = "goto"
users = ["bob"]
from = "18:50"
until = "18:40"
[[random_bookings]]
count = 1
kind = "goto"
users = []
from = "18:40"
until = "18:50"
[[random_bookings]]
count = 1
kind = "goto"
users = ["eve"]
location_kind = "moon"
floor = 7
from = "18:40"
until = "18:50"
[[random_bookings]]
count = 1
kind = "goto"
users = ["bob"]
from = "18:xx"
until = "17:00"
[[cancel]]
booking = "nope"
at = "18:40"
after_s = 3
[[cancel]]
booking = "a"
on = "sleeping"
[[cancel]]
booking = "a"
on = "executing"
at = "18:40"
after_s = -1
[[cancel]]
booking = "a"
after_s = -1
[[cancel]]
booking = "a"
[[answer]]
robot = "cobot9"
booking = "nope"
near = "7999"
after_s = -1
[[sim]]
at = "18:40"
command = { command = "nonsense" }
[[sim]]
not_before = "18:40"
after_s = 3
command = { command = "set_battery", robot = "cobot2", charge = 0.12 }
[[sim]]
on_task_of = "cobot1"
not_before = "bad"
command = { command = "set_battery", robot = "cobot1", charge = 0.12 }
[[sim]]
on_task_of = "cobot1"
after_s = -2
command = { command = "set_battery", robot = "cobot1", charge = 0.12 }
[[sim]]
command = { command = "set_battery", robot = "cobot1", charge = 0.12 }
[[process]]
action = "explode"
process = "navigation/cobot1"
at = "18:40"
[[process]]
robot = "cobot9"
action = "kill"
[[process]]
action = "kill"
[[process]]
action = "kill"
process = "x"
on = "executing"
after_s = 1
[[process]]
action = "stop"
robot = "cobot1"
booking = "nope"
on = "executing"
[[expect]]
booking = "nope"
status = ["done", "completed"]
start_before = "25:00"
end_before = "18:00"
start_after = "2026-12-14T18:40:00Z"
[[expect]]
booking = "*"
followed_live = true
[expect_all]
min_success_rate = 2
"#;

    #[test]
    fn every_problem_is_reported_in_order_naming_what_and_where() {
        let err = parse_body(EVERY_PROBLEM).unwrap_err();
        assert_eq!(err.file.file_name().unwrap(), "t.toml");
        pinned("every-problem.txt", &err.problems.join("\n"));
    }

    /// The pinned text of `name` in `testdata/` (written anew with `UMR_PIN_WRITE=1`).
    fn pinned(name: &str, got: &str) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("src/file/testdata")
            .join(name);
        if std::env::var_os("UMR_PIN_WRITE").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, got).unwrap();
        }
        let want = std::fs::read_to_string(&path).unwrap();
        assert!(got == want, "{name} changed; got:\n{got}");
    }

    #[test]
    fn random_bookings_are_drawn_from_the_seed() {
        let sc = parse_body(
            "seed = 7\n\
             [[random_bookings]]\ncount = 3\nkind = \"transport\"\nusers = [\"alice\", \"bob\"]\n\
             floor = 7\nfrom = \"18:40\"\nuntil = \"19:00\"\nobject = \"a book\"\nwindow_min = 20\n\
             [[random_bookings]]\ncount = 2\nkind = \"escort\"\nusers = [\"bob\"]\n\
             from = \"18:45\"\nuntil = \"18:50\"\n\
             [[random_bookings]]\ncount = 1\nkind = \"message\"\nusers = [\"alice\"]\n\
             from = \"18:36\"\nuntil = \"18:37\"\n\
             [[random_bookings]]\ncount = 1\nkind = \"goto\"\nusers = [\"alice\"]\n\
             from = \"18:36\"\nuntil = \"18:37\"\n",
        )
        .unwrap();
        assert_eq!(sc.bookings.len(), 7);
        assert_eq!(sc.users.len(), 2);
        pinned("random-bookings.txt", &format!("{:#?}", sc.bookings));
    }

    #[test]
    fn the_header_is_checked_first() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let parse_text = |t: &str| {
            parse(t, &dir.join("t.toml"))
                .unwrap_err()
                .problems
                .join("\n")
        };
        let head = "config = \"../config/default.toml\"\n";
        assert_eq!(
            parse_text(&format!(
                "name = \" \"\nrtf = 2000\nsettle_s = -1\n{head}start = \"18:35\"\nend = \"19:30\"\n"
            )),
            "name must not be empty\nrtf must be within (0, 1000], got 2000\n\
             settle_s must be >= 0, got -1\n\
             start: \"18:35\" is not an RFC 3339 time (too short or not ASCII) (write it as 2026-12-14T18:35:00Z)"
        );
        assert_eq!(
            parse_text(&format!(
                "name = \"t\"\n{head}start = \"2026-12-14T18:35:00Z\"\nend = \"18:35\"\n"
            )),
            "end must be after start"
        );
        assert_eq!(
            parse_text(&format!(
                "name = \"t\"\n{head}start = \"2026-12-14T18:35:00Z\"\nend = \"18:30\"\n"
            )),
            "end: \"18:30\" is before the start 2026-12-14T18:35:00Z\nend must be after start"
        );
        let no_config =
            parse_text("name = \"t\"\nconfig = \"nowhere.toml\"\nstart = \"x\"\nend = \"19:30\"\n");
        assert!(
            no_config.starts_with("config nowhere.toml: "),
            "{no_config}"
        );
        let unknown = parse_text("name = \"t\"\nplanet = 3\n");
        assert!(unknown.contains("planet"), "{unknown}");
    }

    #[test]
    fn a_worn_battery_and_a_followed_booking_are_read_and_checked() {
        let sc = parse_body(&format!(
            "[robots.cobot2]\nbattery = 0.6\nbattery_capacity = 0.2\n{VISIT}\
             [[expect]]\nbooking = \"v\"\nfollowed_live = true\n"
        ))
        .unwrap();
        assert_eq!(sc.robot_battery_capacity.get("cobot2"), Some(&0.2));
        assert!(sc.expects[0].followed_live);
        let err = parse_body(&format!(
            "[robots.cobot2]\nbattery_capacity = 0\n[robots.cobot1]\nbattery_capacity = 1.5\n\
             {VISIT}[[expect]]\nbooking = \"*\"\nfollowed_live = true\n"
        ))
        .unwrap_err()
        .to_string();
        for want in [
            "robots.cobot2.battery_capacity must be within 0.01..=1",
            "robots.cobot1.battery_capacity must be within 0.01..=1",
            "expect[0] (*).followed_live: name one booking's label",
        ] {
            assert!(err.contains(want), "{want:?} missing from {err}");
        }
    }

    #[test]
    fn a_sim_event_on_a_robots_task_is_read_and_checked() {
        let sc = parse_body(&format!(
            "{VISIT}[[sim]]\non_task_of = \"cobot2\"\nnot_before = \"18:40\"\nafter_s = 30\n\
             command = {{ command = \"set_battery\", robot = \"cobot2\", charge = 0.12 }}\n"
        ))
        .unwrap();
        assert_eq!(
            sc.sim[0].when,
            When::OnTask {
                robot: "cobot2".into(),
                not_before: umr_interface::timefmt::parse_rfc3339("2026-12-14T18:40:00Z").unwrap(),
                delay_s: 30.0,
            }
        );
        let err = parse_body(&format!(
            "{VISIT}[[sim]]\non_task_of = \"cobot9\"\n\
             command = {{ command = \"set_battery\", robot = \"cobot2\", charge = 0.12 }}\n\
             [[sim]]\non_task_of = \"cobot1\"\nat = \"18:50\"\n\
             command = {{ command = \"set_battery\", robot = \"cobot1\", charge = 0.12 }}\n\
             [[sim]]\nat = \"18:50\"\nnot_before = \"18:40\"\n\
             command = {{ command = \"set_battery\", robot = \"cobot1\", charge = 2 }}\n"
        ))
        .unwrap_err()
        .to_string();
        for want in [
            "sim[0].on_task_of: no robot \"cobot9\" in the config",
            "sim[1]: give either `on_task_of`",
            "sim[2].command: ",
            "charge must be within 0..=1",
        ] {
            assert!(err.contains(want), "{want:?} missing from {err}");
        }
    }
}
