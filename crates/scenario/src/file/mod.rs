//! The scenario file (TOML; the format is documented in `docs/scenarios.md`): loading, and
//! every check that can be made before anything runs. Every problem found is reported, each
//! naming the file and the entry (`book[3].request.from: no location "7999" on the map`).

mod bookings;
mod context;
mod events;
mod expects;
mod raw;
mod scenario;
mod times;

use std::collections::BTreeMap;
use std::path::Path;

use umr_config::SystemConfig;
use umr_interface::timefmt::{self, Zone};
use umr_msgs::SimTime;

use context::Context;
use raw::{Raw, RawRobot};
pub use scenario::{
    robot_processes, AnswerRule, BookExpect, Booking, Cancel, Expect, ExpectAll, ProcessEvent,
    Scenario, ScenarioError, SimEvent, When,
};
use times::Clock;

/// Loads and checks the scenario at `path` (with its config and map).
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        file: path.to_path_buf(),
        problems: vec![format!("cannot read: {e}")],
    })?;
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
    let config_path = path.parent().unwrap_or(Path::new(".")).join(&raw.config);
    let (cfg, building) = load_config(&raw, &config_path).map_err(|e| err(vec![e]))?;
    let mut p = Vec::new();
    check_header(&raw, &mut p);
    let start = match timefmt::parse_rfc3339(&raw.start) {
        Ok(t) => t,
        Err(e) => {
            p.push(format!("start: {e} (write it as 2026-12-14T18:35:00Z)"));
            return Err(err(p));
        }
    };
    let zone = Zone::hours(cfg.system.utc_offset_hours);
    let clock = Clock {
        start,
        zone,
        start_text: &raw.start,
    };
    let end = clock.time("end", &raw.end, &mut p).unwrap_or(start);
    let robots: Vec<String> = cfg.robots.iter().map(|r| r.id.clone()).collect();
    let cx = Context {
        cfg: &cfg,
        building: &building,
        robots: &robots,
        clock,
    };
    let (robot_battery, robot_battery_capacity) = robot_batteries(&raw.robots, &cx, &mut p);
    let seed = raw.seed.unwrap_or(cfg.sim.seed);
    let booked = bookings::bookings(&raw.book, &raw.random_bookings, seed, &cx, &mut p);
    let labels = &booked.labels;
    let cancels = events::cancels(&raw.cancel, labels, &cx, &mut p);
    let answers = events::answers(&raw.answer, labels, &cx, &mut p);
    let sim = events::sim_events(&raw.sim, &cx, &mut p);
    let processes = events::process_events(&raw.process, labels, &cx, &mut p);
    let expects = expects::expects(&raw.expect, labels, &cx, &mut p);
    expects::check_expect_all(&raw.expect_all, &mut p);
    check_span(start, end, &booked.list, &mut p);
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
        bookings: booked.list,
        cancels,
        answers,
        sim,
        processes,
        expects,
        expect_all: raw.expect_all,
        robots,
        users: booked.users,
    })
}

/// The scenario's config and its map; nothing else can be checked without them.
fn load_config(raw: &Raw, path: &Path) -> Result<(SystemConfig, umr_map::Building), String> {
    let cfg =
        SystemConfig::load(path).map_err(|e| format!("config {}: {e}", raw.config.display()))?;
    let building = umr_map::load(cfg.map_path()).map_err(|e| format!("the config's map: {e}"))?;
    Ok((cfg, building))
}

/// The name, the rate and the settling time.
fn check_header(raw: &Raw, p: &mut Vec<String>) {
    if raw.name.trim().is_empty() {
        p.push("name must not be empty".into());
    }
    if !(raw.rtf.is_finite() && raw.rtf > 0.0 && raw.rtf <= 1000.0) {
        p.push(format!("rtf must be within (0, 1000], got {}", raw.rtf));
    }
    if !(raw.settle_s.is_finite() && raw.settle_s >= 0.0) {
        p.push(format!("settle_s must be >= 0, got {}", raw.settle_s));
    }
}

/// `[robots.ID]`: the charge each starts with, and the capacity of a worn battery.
fn robot_batteries(
    raw: &BTreeMap<String, RawRobot>,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> (BTreeMap<String, f64>, BTreeMap<String, f64>) {
    let mut battery = BTreeMap::new();
    let mut capacity = BTreeMap::new();
    for (id, r) in raw {
        if !cx.robots.contains(id) {
            p.push(format!(
                "robots.{id}: no such robot in the config (it has {})",
                cx.robots.join(", ")
            ));
        }
        if let Some(b) = r.battery {
            if !(0.0..=1.0).contains(&b) {
                p.push(format!("robots.{id}.battery must be within 0..=1, got {b}"));
            }
            battery.insert(id.clone(), b);
        }
        if let Some(c) = r.battery_capacity {
            if let Err(e) = umr_config::check_battery_capacity(c) {
                p.push(format!("robots.{id}.{e}"));
            }
            capacity.insert(id.clone(), c);
        }
    }
    (battery, capacity)
}

/// The run ends after it starts, and every booking is made before the end.
fn check_span(start: SimTime, end: SimTime, bookings: &[Booking], p: &mut Vec<String>) {
    if end <= start {
        p.push("end must be after start".into());
    }
    for b in bookings {
        if b.at > end {
            p.push(format!("booking {:?} is made after the end", b.label));
        }
    }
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
