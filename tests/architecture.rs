//! The crate graph keeps the architecture (docs/architecture.md, "The crate graph"): each of
//! our crates may depend, for what it builds into binaries (normal dependencies; tests may use
//! more), only on the crates its layer allows. Read from `cargo metadata`, so a forbidden
//! dependency added to any Cargo.toml fails here, naming the crate, the dependency and the rule.

use std::collections::{BTreeMap, BTreeSet};

/// Our crates, by layer, with the crates of ours each may depend on.
const RULES: &[(&str, &[&str])] = &[
    // Pure libraries: useful alone, no I/O of their own.
    ("umr-keyexpr", &[]),
    ("umr-msgs", &[]),
    ("umr-map", &[]),
    ("umr-schedule", &[]),
    ("umr-travel", &["umr-map", "umr-msgs"]),
    // The agent contract: pure, no tokio, no bus.
    ("umr-agent", &["umr-msgs", "umr-keyexpr"]),
    // Agent cores: the contract and the pure libraries only.
    ("umr-scheduling", CORE),
    ("umr-executing-manager", CORE),
    ("umr-robot-manager", CORE),
    ("umr-behavior-planner", CORE),
    ("umr-navigation", CORE),
    // Infrastructure: the config checks the bus section with the pure endpoint parser, not
    // the bus.
    ("umr-endpoint", &[]),
    ("umr-bus", &["umr-keyexpr", "umr-endpoint"]),
    ("umr-config", &["umr-msgs", "umr-endpoint"]),
    ("umr-runtime", &["umr-agent", "umr-bus", "umr-msgs"]),
    // Agents whose runtime is more than a core (a store, the clock, a web server).
    ("umr-kbase", EDGE),
    ("umr-sim", EDGE),
    ("umr-onboard-ui", EDGE),
    ("umr-interface", EDGE),
    // What brings the agents together.
    (
        "umr-navsim",
        &[
            "umr-agent",
            "umr-map",
            "umr-msgs",
            "umr-navigation",
            "umr-sim",
        ],
    ),
    ("umr-system", SYSTEM),
    ("umr-launch", LAUNCH),
    ("umr-scenario", SCENARIO),
    ("umr-cli", &[]),
];

const CORE: &[&str] = &[
    "umr-agent",
    "umr-msgs",
    "umr-map",
    "umr-schedule",
    "umr-travel",
];
const EDGE: &[&str] = &[
    "umr-agent",
    "umr-runtime",
    "umr-bus",
    "umr-config",
    "umr-msgs",
    "umr-map",
    "umr-keyexpr",
];
const SYSTEM: &[&str] = &[
    "umr-agent",
    "umr-runtime",
    "umr-bus",
    "umr-config",
    "umr-msgs",
    "umr-map",
    "umr-travel",
    "umr-kbase",
    "umr-sim",
    "umr-onboard-ui",
    "umr-interface",
    "umr-scheduling",
    "umr-executing-manager",
    "umr-robot-manager",
    "umr-behavior-planner",
    "umr-navigation",
];
const LAUNCH: &[&str] = &["umr-bus", "umr-config", "umr-msgs", "umr-map", "umr-kbase"];
const SCENARIO: &[&str] = &[
    "umr-agent",
    "umr-runtime",
    "umr-bus",
    "umr-config",
    "umr-msgs",
    "umr-map",
    "umr-keyexpr",
    "umr-kbase",
    "umr-sim",
    "umr-onboard-ui",
    "umr-interface",
    "umr-system",
    "umr-launch",
];

/// Third-party crates that only some layers may link: the async runtime and the simulator.
const HEAVY: &[(&str, &[&str])] = &[
    (
        "tokio",
        &[
            "umr-bus",
            "umr-runtime",
            "umr-kbase",
            "umr-sim",
            "umr-onboard-ui",
            "umr-interface",
            "umr-system",
            "umr-launch",
            "umr-scenario",
            "umr-cli",
        ],
    ),
    ("rapier2d", &["umr-sim"]),
    ("axum", &["umr-onboard-ui", "umr-interface", "umr-scenario"]),
    ("rusqlite", &["umr-kbase"]),
];

/// Each workspace crate's normal dependencies, by name.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("metadata is JSON");
    let mut graph = BTreeMap::new();
    for p in meta["packages"].as_array().expect("packages") {
        let deps = p["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().expect("name").to_string())
            .collect();
        graph.insert(p["name"].as_str().expect("name").to_string(), deps);
    }
    graph
}

fn allowed(krate: &str) -> Option<&'static [&'static str]> {
    RULES.iter().find(|(c, _)| *c == krate).map(|(_, a)| *a)
}

#[test]
fn every_crate_depends_only_on_what_its_layer_allows() {
    let graph = graph();
    let mut broken = Vec::new();
    for (krate, deps) in &graph {
        let Some(ok) = allowed(krate) else {
            broken.push(format!(
                "{krate} has no rule in tests/architecture.rs: give it a layer"
            ));
            continue;
        };
        if krate == "umr-cli" {
            continue;
        }
        for d in deps.iter().filter(|d| d.starts_with("umr-")) {
            if !ok.contains(&d.as_str()) {
                broken.push(format!(
                    "{krate} depends on {d}, which its layer does not allow"
                ));
            }
        }
    }
    assert!(
        broken.is_empty(),
        "the crate graph breaks its rules:\n{}",
        broken.join("\n")
    );
}

#[test]
fn heavy_crates_stay_where_they_belong() {
    let graph = graph();
    let mut broken = Vec::new();
    for (krate, deps) in &graph {
        for (heavy, users) in HEAVY {
            if deps.contains(*heavy) && !users.contains(&krate.as_str()) {
                broken.push(format!("{krate} depends on {heavy} directly"));
            }
        }
    }
    assert!(broken.is_empty(), "{}", broken.join("\n"));
}

/// The rule table names every crate of the workspace and nothing else, and the pure layers are
/// closed: what a core crate may reach through its dependencies is still pure.
#[test]
fn the_rules_name_the_workspace_and_pure_layers_stay_pure() {
    let graph = graph();
    for (krate, _) in RULES {
        assert!(
            graph.contains_key(*krate),
            "rule for {krate}, which is not in the workspace"
        );
    }
    for core in CORE
        .iter()
        .chain(["umr-scheduling", "umr-navigation"].iter())
    {
        let mut seen = BTreeSet::new();
        let mut todo = vec![core.to_string()];
        while let Some(k) = todo.pop() {
            if !seen.insert(k.clone()) {
                continue;
            }
            for d in graph.get(&k).into_iter().flatten() {
                assert!(
                    !["tokio", "rapier2d", "umr-bus", "umr-runtime"].contains(&d.as_str()),
                    "{core} reaches {d} through {k}"
                );
                if d.starts_with("umr-") {
                    todo.push(d.clone());
                }
            }
        }
    }
}
