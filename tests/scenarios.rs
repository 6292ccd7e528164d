//! System tests: the scenarios of `scenarios/` run by `umr scenario run`, both against the
//! whole system as separate processes (each run on its own free ports and fresh data folder) and
//! in process (every core on the in-memory bus under the virtual clock). A test passes when the
//! run's expectations all hold; on failure it prints the report and the end of the run's event
//! log, and keeps the run's folder.
//!
//! Process runs use a real-time factor of 5: on a loaded 2-core machine the navigation agents
//! fall behind a faster sim, and a robot that reacts late can touch a wall (the in-process runs
//! cannot lag, by construction).
//!
//! With umr-cli's feature `zenoh`, `alice_water_processes_on_zenoh` runs alice-water as
//! processes on the Zenoh bus backend (`--backend zenoh`; scripts/ci-zenoh runs it); without
//! it, a test checks that `--backend zenoh` is refused, naming the feature.
//!
//! Built as a test of the `umr-cli` package so that Cargo builds the `umr` binary first.
//! `.config/nextest.toml` runs one process run (the tests named `*_processes*`) and one
//! in-process run at a time: two process runs would starve each other on 2 cores, and an
//! in-process run takes one core and cannot lag — it runs at the lowest CPU priority (nice 19),
//! so that the process run beside it gets the CPU it needs when it needs it (at full priority,
//! a process run beside paper-41 touched door jambs).

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[derive(Clone, Copy)]
enum Mode {
    Processes,
    /// As processes, on the Zenoh bus backend (umr-cli's feature `zenoh`).
    #[cfg(feature = "zenoh")]
    ProcessesOnZenoh,
    InProcess,
}

/// The real-time factor of the process runs.
const RTF: f64 = 5.0;

fn run(name: &str, mode: Mode) -> serde_json::Value {
    run_keeping(name, mode, &[]).0
}

/// [`run`], also returning the text of the run's files named in `keep` (e.g. `events.log`).
fn run_keeping(name: &str, mode: Mode, keep: &[&str]) -> (serde_json::Value, Vec<String>) {
    let out = tempfile::Builder::new()
        .prefix(&format!("umr-scenario-{name}-"))
        .tempdir()
        .expect("a temp dir");
    let report = out.path().join("report.json");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_umr"));
    cmd.arg("scenario")
        .arg("run")
        .arg(root().join("scenarios").join(format!("{name}.toml")))
        .arg("--out")
        .arg(out.path())
        .arg("--report")
        .arg(&report);
    match mode {
        Mode::Processes => cmd.args(["--rtf", &RTF.to_string()]),
        #[cfg(feature = "zenoh")]
        Mode::ProcessesOnZenoh => cmd.args(["--rtf", &RTF.to_string(), "--backend", "zenoh"]),
        Mode::InProcess => {
            // An in-process run cannot lag (its clock is virtual), a process run beside it can:
            // the in-process run gives way, at the lowest CPU priority.
            // SAFETY: the closure runs in the child between fork and exec and only makes the
            // nice(2) system call, which is async-signal-safe.
            unsafe {
                cmd.pre_exec(|| {
                    libc::nice(19);
                    Ok(())
                });
            }
            cmd.arg("--in-process")
        }
    };
    let res = cmd.output().expect("umr runs");
    let stdout = String::from_utf8_lossy(&res.stdout);
    let stderr = String::from_utf8_lossy(&res.stderr);
    let events = std::fs::read_to_string(out.path().join("events.log")).unwrap_or_default();
    let tail: Vec<&str> = events.lines().rev().take(60).collect();
    let tail: Vec<&str> = tail.into_iter().rev().collect();
    if !res.status.success() {
        // Keep the run's folder (logs, data) for a look.
        let kept = out.keep();
        panic!(
            "scenario {name} failed ({}):\n{stdout}\n--- stderr (end)\n{}\n--- events (end)\n{}\n\
             --- the run's folder is kept at {}",
            res.status,
            stderr
                .lines()
                .rev()
                .take(30)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect::<Vec<_>>()
                .join("\n"),
            tail.join("\n"),
            kept.display()
        );
    }
    println!("{stdout}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).expect("the report is written"))
            .expect("the report is JSON");
    assert_eq!(r["passed"], true);
    assert_eq!(r["scenario"], name);
    let (mode_name, bus) = match mode {
        Mode::Processes => ("processes", "tcp"),
        #[cfg(feature = "zenoh")]
        Mode::ProcessesOnZenoh => ("processes", "zenoh"),
        Mode::InProcess => ("in-process", "in-memory"),
    };
    assert_eq!(r["mode"], mode_name);
    assert_eq!(r["bus"], bus);
    for f in r["figures"].as_array().expect("figures") {
        let svg = std::fs::read_to_string(f.as_str().unwrap()).expect("a figure file");
        assert!(svg.contains("<svg"), "{f} is an SVG");
    }
    let kept = keep
        .iter()
        .map(|f| std::fs::read_to_string(out.path().join(f)).unwrap_or_default())
        .collect();
    (r, kept)
}

fn check_alice_water(r: &serde_json::Value) {
    let b = &r["bookings"][0];
    assert_eq!(b["final"]["status"], "completed");
    assert_eq!(b["final"]["robot"], "cobot1");
    assert!(r["summary"]["prompts_answered"].as_u64().unwrap() >= 2);
    assert!(r["summary"]["km_driven"].as_f64().unwrap() > 0.05);
    check_home(r, "cobot1", "dock-1");
}

/// A time of the report (RFC 3339).
fn time(v: &serde_json::Value) -> umr_msgs::SimTime {
    umr_interface::timefmt::parse_rfc3339(v.as_str().expect("a time")).expect("RFC 3339")
}

/// `robot` ended the run at its home, location `home` of the default map.
fn check_home(r: &serde_json::Value, robot: &str, home: &str) {
    let b = umr_map::load(root().join("maps/office.toml")).expect("the default map");
    let l = b.location(home).expect("the robot's home");
    let end = &r["robots"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["robot"] == robot)
        .expect("the robot is in the report")["ended_at"];
    let (x, y) = (end["x"].as_f64().unwrap(), end["y"].as_f64().unwrap());
    assert_eq!(end["floor"].as_i64(), Some(l.floor as i64), "{end}");
    assert!(
        (x - l.pose.x).hypot(y - l.pose.y) < 0.5,
        "{robot} ended at ({x:.2}, {y:.2}), not at {home}"
    );
}

/// Alice followed the robot live on the Monitor feed: checked, and what she saw is in the
/// report.
fn check_followed(r: &serde_json::Value) {
    let e = r["expectations"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["what"].as_str().unwrap().contains("followed"))
        .expect("alice-water expects Alice to follow the robot live");
    assert_eq!(
        (e["ok"].as_bool(), e["checked"].as_bool()),
        (Some(true), Some(true)),
        "{e}"
    );
    let f = &r["follows"][0];
    assert_eq!(f["user"], "alice");
    assert_eq!(f["robot"], "cobot1");
    assert!(f["updates"].as_u64().unwrap() > 20, "{f}");
    assert!(f["task_text_seen"].as_bool().unwrap(), "{f}");
    assert!(f["seen_path_m"].as_f64().unwrap() > 20.0, "{f}");
}

#[test]
fn alice_water_processes() {
    let r = run("alice-water", Mode::Processes);
    check_alice_water(&r);
    check_followed(&r);
}

/// The same run on the Zenoh backend: the launcher runs a Zenoh router in its process on a free
/// port, every agent and the runner are Zenoh clients of it.
#[cfg(feature = "zenoh")]
#[test]
fn alice_water_processes_on_zenoh() {
    check_alice_water(&run("alice-water", Mode::ProcessesOnZenoh));
}

/// Without the feature, `--backend zenoh` is refused before anything starts, naming the feature.
#[cfg(not(feature = "zenoh"))]
#[test]
fn the_zenoh_backend_is_refused_where_it_is_not_built() {
    let dir = tempfile::tempdir().unwrap();
    let res = Command::new(env!("CARGO_BIN_EXE_umr"))
        .args(["scenario", "run"])
        .arg(root().join("scenarios/alice-water.toml"))
        .arg("--out")
        .arg(dir.path().join("out"))
        .args(["--backend", "zenoh"])
        .output()
        .unwrap();
    assert!(!res.status.success());
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(err.contains("`zenoh` feature"), "{err}");
    assert!(err.contains("--features zenoh"), "{err}");
    assert!(!dir.path().join("out").exists(), "nothing was started");
}

/// In process too Alice books through the site's API and follows the robot on the Monitor
/// page's feed (the interface's own routes and backend, on the in-memory bus).
#[test]
fn alice_water_in_process() {
    let (r, files) = run_keeping(
        "alice-water",
        Mode::InProcess,
        &["agents.log", "events.log"],
    );
    check_alice_water(&r);
    check_followed(&r);
    // And shows them on its screen, the asks with a Done button.
    for shown in [
        "cobot1 shows \"Going to 7705 to pick up a bottle of water and bring it to 7005\" []",
        "cobot1 shows \"Please place a bottle of water on me to deliver\" [\"Done\"]",
        "cobot1 shows \"Going to 7005 to deliver a bottle of water\" []",
        "cobot1 shows \"Please press 'Done' to release me from my task\" [\"Done\"]",
    ] {
        assert!(files[1].contains(shown), "not shown: {shown}\n{}", files[1]);
    }
    // The robot says the paper's messages aloud (its onboard UI core's speech, logged).
    let said: Vec<&str> = files[0]
        .lines()
        .filter_map(|l| l.split_once("onboard-ui/cobot1: INFO says: "))
        .map(|(_, text)| text)
        .collect();
    for text in [
        "Please place a bottle of water on me to deliver",
        "Going to 7005 to deliver a bottle of water",
        "Please press 'Done' to release me from my task",
    ] {
        assert!(said.contains(&text), "{text:?} not said: {said:?}");
    }
}

#[test]
fn in_process_runs_are_deterministic() {
    let a = run("alice-water", Mode::InProcess);
    let b = run("alice-water", Mode::InProcess);
    for key in ["bookings", "robots", "legs", "summary"] {
        assert_eq!(
            a[key], b[key],
            "{key} differs between two runs of the same seed"
        );
    }
}

#[test]
fn cancel_during_execution_in_process() {
    let r = run("cancel-executing", Mode::InProcess);
    assert_eq!(r["bookings"][0]["final"]["status"], "cancelled");
}

/// The cancel goes through the web API (`DELETE /api/bookings/{id}`) of the interface process.
#[test]
fn cancel_during_execution_processes() {
    let r = run("cancel-executing", Mode::Processes);
    assert_eq!(r["bookings"][0]["final"]["status"], "cancelled");
}

#[test]
fn a_worn_battery_aborts_the_task_for_low_battery_and_the_robot_charges() {
    let r = run("low-battery", Mode::InProcess);
    let b = &r["bookings"][0];
    assert_eq!(b["final"]["status"], "failed");
    assert!(
        b["final"]["outcome"]
            .as_str()
            .unwrap()
            .starts_with("low battery"),
        "{b}"
    );
    // It was under way when the charge gave out, then went to its dock and charged there.
    let ended = time(&b["final"]["actual_end"]);
    let cobot1 = &r["robots"][0];
    assert_eq!(cobot1["robot"], "cobot1");
    let low = cobot1["min_battery"].as_f64().unwrap();
    assert!(low < 0.15, "{cobot1}");
    assert!(
        cobot1["charging_from"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| time(c) >= ended),
        "cobot1 went to charge once the task was aborted at {ended:?}: {cobot1}"
    );
    assert!(
        cobot1["last_battery"].as_f64().unwrap() > low + 0.05,
        "cobot1 charged on its dock: {cobot1}"
    );
    assert!(r["summary"]["km_driven"].as_f64().unwrap() > 0.05);
}

/// The robot met the trolley, replanned round it (navigation's log says so) and delivered.
fn blocked_corridor(mode: Mode) {
    let log = match mode {
        Mode::InProcess => "agents.log",
        _ => "data/logs/navigation-cobot1.log",
    };
    let (r, files) = run_keeping("blocked-corridor", mode, &[log]);
    assert_eq!(r["bookings"][0]["final"]["status"], "completed");
    assert!(
        files[0].contains("obstacle(s), replanned"),
        "navigation never replanned round the trolley:\n{}",
        files[0]
    );
    check_home(&r, "cobot1", "dock-1");
}

#[test]
fn blocked_corridor_with_a_way_around() {
    blocked_corridor(Mode::InProcess);
}

#[test]
fn blocked_corridor_with_a_way_around_processes() {
    blocked_corridor(Mode::Processes);
}

/// Runs scenario `name` (its expectations hold) and checks that cobot1 ended at its dock.
fn run_and_home(name: &str, mode: Mode) {
    check_home(&run(name, mode), "cobot1", "dock-1");
}

#[test]
fn dead_end() {
    run_and_home("dead-end", Mode::InProcess);
}

#[test]
fn dead_end_processes() {
    run_and_home("dead-end", Mode::Processes);
}

/// A run whose expectation fails exits non-zero, and its report says which expectation failed
/// and why: dead-end's booking expected completed (it fails as blocked).
#[test]
fn a_failed_expectation_fails_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("scenarios/dead-end.toml")).unwrap();
    let config = root().join("config/default.toml").canonicalize().unwrap();
    let text = text
        .replace(
            "config = \"../config/default.toml\"",
            &format!("config = {:?}", config.display().to_string()),
        )
        .replace("status = [\"failed\"]", "status = [\"completed\"]");
    assert!(
        text.contains("status = [\"completed\"]"),
        "dead-end.toml changed shape"
    );
    let file = dir.path().join("dead-end-expects-completed.toml");
    std::fs::write(&file, text).unwrap();
    let report = dir.path().join("report.json");
    let res = Command::new(env!("CARGO_BIN_EXE_umr"))
        .args(["scenario", "run"])
        .arg(&file)
        .arg("--in-process")
        .arg("--out")
        .arg(dir.path().join("out"))
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert_eq!(res.status.code(), Some(1), "{stdout}");
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(r["passed"], false);
    let failed: Vec<&serde_json::Value> = r["expectations"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["ok"] == false)
        .collect();
    assert_eq!(failed.len(), 1, "{failed:?}");
    let what = failed[0]["what"].as_str().unwrap();
    assert!(what.contains("visit"), "{what}");
    let detail = failed[0]["detail"].as_str().unwrap();
    assert!(detail.contains("failed"), "{detail}");
}

fn check_two_floor(r: &serde_json::Value) {
    let figs: Vec<&str> = r["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    assert!(
        figs.iter().any(|f| f.ends_with("trajectories-floor-8.svg")),
        "the robot drove on floor 8: {figs:?}"
    );
}

#[test]
fn two_floor_delivery_through_the_elevator_in_process() {
    check_two_floor(&run("two-floor", Mode::InProcess));
}

/// The ride as processes: the behaviour planner asks the sim agent for it over the bus.
#[test]
fn two_floor_delivery_through_the_elevator_processes() {
    check_two_floor(&run("two-floor", Mode::Processes));
}

#[test]
fn an_ask_nobody_answers() {
    run_and_home("ask-unanswered", Mode::InProcess);
}

#[test]
fn an_ask_nobody_answers_processes() {
    run_and_home("ask-unanswered", Mode::Processes);
}

#[test]
fn two_robots_share_a_busy_morning() {
    let r = run("two-robots", Mode::InProcess);
    for robot in r["robots"].as_array().unwrap() {
        assert!(
            robot["distance_m"].as_f64().unwrap() > 10.0,
            "both robots worked: {robot}"
        );
    }
}

/// cobot1, stopped mid-task and started again, is back: its robot manager publishes its state
/// to the end of the run, and it is idle (not still in the task it was stopped in).
fn check_robot_killed(r: &serde_json::Value) {
    let cobot1 = &r["robots"][0];
    assert_eq!(cobot1["robot"], "cobot1");
    assert_eq!(cobot1["last_status"], "idle", "{cobot1}");
    let (last, end) = (time(&cobot1["last_state_at"]), time(&r["sim_end"]));
    assert!(
        end.secs_since(last) < 5.0,
        "cobot1's last state came at {last:?}, the run ended at {end:?}"
    );
}

#[test]
fn a_robot_killed_mid_task_processes() {
    check_robot_killed(&run("robot-killed", Mode::Processes));
}

#[test]
fn a_robot_killed_mid_task_in_process() {
    check_robot_killed(&run("robot-killed", Mode::InProcess));
}

#[test]
fn agents_and_router_killed_and_restarted_processes() {
    run("agents-restart", Mode::Processes);
}

/// In process the router's death loses every message for as long as a restart takes, and the
/// interface's death forgets every session; the bookings still all complete.
#[test]
fn agents_and_router_killed_and_restarted_in_process() {
    let (r, files) = run_keeping(
        "agents-restart",
        Mode::InProcess,
        &["events.log", "agents.log"],
    );
    assert_eq!(r["summary"]["completed"], 4, "{}", r["summary"]);
    let (events, agents) = (&files[0], &files[1]);
    assert!(events.contains("the router is down for 15.0 s"), "{events}");
    assert!(
        events.contains("the interface is killed and started again"),
        "{events}"
    );
    let lost = agents
        .lines()
        .find(|l| l.contains("the router is back"))
        .expect("the router came back");
    let n: u64 = lost
        .split_whitespace()
        .find_map(|w| w.parse().ok())
        .expect("a count of messages lost");
    assert!(n > 100, "the robots and the sim kept publishing: {lost}");
}

#[test]
fn paper_41_tasks_in_process() {
    let r = run("paper-41-tasks", Mode::InProcess);
    let s = &r["summary"];
    assert_eq!(s["requested"], 41);
    assert!(s["legs"].as_u64().unwrap() >= 41);
    // The paper's Figures 6 and 7 (each checked to be an SVG by `run`).
    let figs: Vec<&str> = r["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for name in ["trajectories-floor-7.svg", "legs.svg"] {
        assert!(figs.iter().any(|f| f.ends_with(name)), "{name}: {figs:?}");
    }
}

#[test]
fn a_broken_scenario_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("bad.toml");
    std::fs::write(
        &f,
        format!(
            "name = \"bad\"\nconfig = \"{}\"\nstart = \"2026-12-14T09:00:00Z\"\nend = \"10:00\"\n\
             [[book]]\nlabel = \"x\"\nat = \"08:00\"\nuser = \"mallory\"\n\
             request = {{ kind = \"goto\", room = \"7999\", when = {{ asap = true }} }}\n",
            root().join("config/default.toml").display()
        ),
    )
    .unwrap();
    let res = Command::new(env!("CARGO_BIN_EXE_umr"))
        .args(["scenario", "run"])
        .arg(&f)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert!(!res.status.success());
    let err = String::from_utf8_lossy(&res.stderr);
    for want in ["before the start", "mallory", "no location \"7999\""] {
        assert!(err.contains(want), "{want:?} missing from: {err}");
    }
    assert!(!dir.path().join("out/data").exists(), "nothing was started");
}
