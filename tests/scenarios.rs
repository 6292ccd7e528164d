//! System tests: every scenario of `scenarios/` run against the whole system as separate
//! processes (`umr scenario run`), each on its own free ports and fresh data folder. A test
//! passes when the run's expectations all hold; on failure it prints the report and the end of
//! the run's event log.
//!
//! Built as a test of the `umr-cli` package so that Cargo builds the `umr` binary first.
//! `.config/nextest.toml` runs these one at a time (two would starve each other on 2 cores).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(name: &str, rtf: Option<f64>) -> serde_json::Value {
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
    if let Some(r) = rtf {
        cmd.args(["--rtf", &r.to_string()]);
    }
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
    for f in r["figures"].as_array().expect("figures") {
        let svg = std::fs::read_to_string(f.as_str().unwrap()).expect("a figure file");
        assert!(svg.contains("<svg"), "{f} is an SVG");
    }
    r
}

#[test]
fn alice_water() {
    let r = run("alice-water", None);
    let b = &r["bookings"][0];
    assert_eq!(b["final"]["status"], "completed");
    assert_eq!(b["final"]["robot"], "cobot1");
    // The robot said the paper's messages, in order, at both ends.
    assert!(r["summary"]["prompts_answered"].as_u64().unwrap() >= 2);
    assert!(r["summary"]["km_driven"].as_f64().unwrap() > 0.05);
}

#[test]
fn cancel_during_execution() {
    let r = run("cancel-executing", None);
    assert_eq!(r["bookings"][0]["final"]["status"], "cancelled");
}

#[test]
fn blocked_corridor_with_a_way_around() {
    run("blocked-corridor", None);
}

#[test]
fn dead_end() {
    run("dead-end", None);
}

#[test]
fn two_floor_delivery_through_the_elevator() {
    let r = run("two-floor", None);
    let floors: Vec<String> = r["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect();
    assert!(
        floors
            .iter()
            .any(|f| f.ends_with("trajectories-floor-8.svg")),
        "the robot drove on floor 8: {floors:?}"
    );
}

#[test]
fn an_ask_nobody_answers() {
    run("ask-unanswered", None);
}

#[test]
fn two_robots_share_a_busy_morning() {
    let r = run("two-robots", None);
    for robot in r["robots"].as_array().unwrap() {
        assert!(
            robot["distance_m"].as_f64().unwrap() > 10.0,
            "both robots worked: {robot}"
        );
    }
}

#[test]
fn a_robot_killed_mid_task() {
    run("robot-killed", None);
}

#[test]
fn agents_and_router_killed_and_restarted() {
    run("agents-restart", None);
}

#[test]
fn paper_41_tasks() {
    let r = run("paper-41-tasks", None);
    let s = &r["summary"];
    assert_eq!(s["requested"], 41);
    assert!(s["legs"].as_u64().unwrap() >= 41);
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
