//! Every solver against the 140 conformance instances and their proven answers
//! (`tests/data/cases`, copied from the project's shared set: an independent DP and CP-SAT
//! made them).

use std::path::PathBuf;
use std::time::Instant;

use umr_schedule::{solve, Instance, Limits, SolverKind, Status};

fn cases_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/cases");
    assert!(
        dir.join("expected.json").is_file(),
        "conformance data missing: expected {}/expected.json with the 140 instances beside it \
         (they are part of the repository: restore crates/schedule/tests/data/cases from git)",
        dir.display()
    );
    dir
}

struct Case {
    name: String,
    inst: Instance,
    status: Status,
    objective: Option<i64>,
}

fn cases() -> Vec<Case> {
    let dir = cases_dir();
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected.json")).unwrap()).unwrap();
    let mut out = Vec::new();
    for (name, e) in expected.as_object().expect("expected.json is an object") {
        let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
        let inst = Instance::from_json(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        let status = match e["status"].as_str() {
            Some("optimal") => Status::Optimal,
            Some("infeasible") => Status::Infeasible,
            s => panic!("{name}: unexpected status {s:?}"),
        };
        out.push(Case {
            name: name.clone(),
            inst,
            status,
            objective: e["objective"].as_i64(),
        });
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    assert_eq!(out.len(), 140, "expected 140 conformance cases");
    out
}

#[test]
fn exact_decides_and_matches_all_140() {
    let started = Instant::now();
    for c in cases() {
        let sol = solve(&c.inst, SolverKind::Exact, Limits::seconds(20.0))
            .unwrap_or_else(|e| panic!("{}: {e}", c.name));
        assert_eq!(sol.status, c.status, "{}: status", c.name);
        assert_eq!(sol.objective, c.objective, "{}: objective", c.name);
    }
    eprintln!(
        "exact: 140 cases in {:.2} s",
        started.elapsed().as_secs_f64()
    );
}

#[test]
fn mip_matches_every_case_it_decides() {
    let started = Instant::now();
    let mut decided = 0;
    for c in cases() {
        let sol = solve(&c.inst, SolverKind::Mip, Limits::seconds(0.5))
            .unwrap_or_else(|e| panic!("{}: {e}", c.name));
        if sol.status.decided() {
            decided += 1;
            assert_eq!(sol.status, c.status, "{}: status", c.name);
            assert_eq!(sol.objective, c.objective, "{}: objective", c.name);
        } else if sol.status == Status::Feasible {
            // A verified schedule is never better than the proven optimum.
            assert!(
                c.status == Status::Optimal && sol.objective >= c.objective,
                "{}",
                c.name
            );
        }
    }
    eprintln!(
        "mip: {decided}/140 decided within 0.5 s each, {:.2} s",
        started.elapsed().as_secs_f64()
    );
    assert!(decided >= 100, "the MIP decided only {decided} of 140");
}

#[test]
fn heuristic_never_beats_a_proven_optimum() {
    for c in cases() {
        let sol = solve(&c.inst, SolverKind::Heuristic, Limits::seconds(0.02))
            .unwrap_or_else(|e| panic!("{}: {e}", c.name));
        match c.status {
            Status::Infeasible => assert!(
                sol.objective.is_none(),
                "{}: schedule for an infeasible case",
                c.name
            ),
            _ => {
                if let Some(o) = sol.objective {
                    assert!(Some(o) >= c.objective, "{}: {o} below the optimum", c.name);
                }
            }
        }
    }
}
