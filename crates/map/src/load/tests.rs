//! Loading whole map texts: every check reports what and where, at once.

use super::*;
use crate::geometry::Point;

const GOOD: &str = include_str!("../../tests/fixtures/two_floors.toml");

fn check(text: &str) -> Result<Loaded, MapError> {
    parse(text, "t.toml", &PlannerConfig::default())
}

/// `GOOD` with `from` replaced by `to` (which must occur).
fn edited(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "fixture lacks {from:?}");
    GOOD.replacen(from, to, 1)
}

fn problems(text: &str) -> Vec<Problem> {
    match check(text) {
        Err(MapError::Invalid { problems, .. }) => problems,
        other => panic!("expected an invalid map, got {other:?}"),
    }
}

fn has(problems: &[Problem], floor: Option<i32>, item: &str, msg: &str) -> bool {
    problems.iter().any(|p| {
        p.severity == Severity::Error
            && p.floor == floor
            && p.item.contains(item)
            && p.message.contains(msg)
    })
}

#[test]
fn the_fixture_loads_with_templates_expanded() {
    let l = check(GOOD).unwrap();
    assert!(l.warnings.is_empty(), "{:?}", l.warnings);
    let b = l.building;
    assert_eq!(b.floors.len(), 2);
    assert_eq!(b.floors[1].name, "Floor 2");
    let desk = &b.floor(1).unwrap().furniture[0];
    assert_eq!(desk.parts.len(), 5);
    let top = desk.parts.iter().find(|p| p.name == "top").unwrap();
    assert!(top.band.contains(0.73) && !top.band.contains(0.3));
    let legs: Vec<_> = desk.parts.iter().filter(|p| p.name == "leg").collect();
    assert_eq!(legs.len(), 4);
    assert!(legs.iter().all(|l| l.band.contains(0.3)));
    let chair = &b.floor(1).unwrap().furniture[1];
    assert!(chair.parts.iter().any(|p| p.name == "back"));
    assert_eq!(b.docks().count(), 1);
    assert_eq!(b.location("201").unwrap().floor, 2);
    assert_eq!(b.elevators[0].ride_time_s(1, 2), 38.0);
}

#[test]
fn syntax_errors_name_file_and_line() {
    let err = check(&edited("level = 2", "level = ")).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, MapError::Syntax { .. }), "{text}");
    assert!(text.contains("t.toml") && text.contains("line"), "{text}");
    let err = check(&edited("theta = 0.0 }", "theta = 0.0, colour = \"red\" }")).unwrap_err();
    assert!(err.to_string().contains("colour"), "{err}");
}

#[test]
fn unknown_references_are_reported() {
    let p = problems(&edited("lobby = \"lobby-2\"", "lobby = \"nowhere\""));
    assert!(
        has(
            &p,
            Some(2),
            "elevator \"A\"",
            "\"nowhere\" is not a location"
        ),
        "{p:?}"
    );
    let p = problems(&edited("lobby = \"lobby-2\"", "lobby = \"101\""));
    assert!(has(&p, Some(2), "elevator \"A\"", "is on floor 1"), "{p:?}");
    let p = problems(&edited("{ floor = 2, lobby", "{ floor = 3, lobby"));
    assert!(
        has(&p, None, "elevator \"A\"", "floor 3 which does not exist"),
        "{p:?}"
    );
    let p = problems(&edited("room = \"101\"", "room = \"999\""));
    assert!(
        has(&p, Some(1), "door \"d101\"", "\"999\" is not a location"),
        "{p:?}"
    );
}

#[test]
fn duplicates_are_reported() {
    let p = problems(&edited("name = \"201\"", "name = \"101\""));
    assert!(
        has(
            &p,
            Some(2),
            "location \"101\"",
            "on floor 1 has the same name"
        ),
        "{p:?}"
    );
    let p = problems(&edited("level = 2", "level = 1"));
    assert!(has(&p, Some(1), "floor", "same level"), "{p:?}");
    let p = problems(&edited("id = \"plant\"", "id = \"101-desk\""));
    assert!(
        has(&p, Some(1), "furniture \"101-desk\"", "same id"),
        "{p:?}"
    );
}

#[test]
fn elevator_numbers_and_stops_are_checked() {
    let p = problems(&edited("wait_s = 30.0", "wait_s = -1.0"));
    assert!(has(&p, None, "elevator \"A\"", "wait_s"), "{p:?}");
    let p = problems(&edited("ride_s_per_floor = 8.0", "ride_s_per_floor = nan"));
    assert!(has(&p, None, "elevator \"A\"", "ride_s_per_floor"), "{p:?}");
    let p = problems(&edited("  { floor = 2, lobby = \"lobby-2\" },\n", ""));
    assert!(has(&p, None, "elevator \"A\"", "at least 2 stops"), "{p:?}");
}

#[test]
fn bad_geometry_numbers_are_reported() {
    let p = problems(&edited(
        "x = 9.0, y = 4.0, theta = 0.0",
        "x = inf, y = 4.0, theta = 0.0",
    ));
    assert!(has(&p, Some(1), "location \"101\"", "non-finite"), "{p:?}");
    let p = problems(&edited("[6.0, 0.0, 6.0, 3.5]", "[6.0, 0.0, 6.0, 0.0]"));
    assert!(has(&p, Some(1), "wall #5", "zero length"), "{p:?}");
    let p = problems(&edited("[6.0, 4.5, 6.0, 8.0]", "[6.0, 3.0, 6.0, 8.0]"));
    assert!(
        has(&p, Some(1), "door \"d101\"", "crosses the door"),
        "{p:?}"
    );
}

#[test]
fn bad_furniture_is_reported() {
    let p = problems(&edited(
        "{ id = \"plant\", kind = \"plant\", center = [11.0, 7.0], radius = 0.4 }",
        "{ id = \"plant\", kind = \"plant\", center = [11.0, 7.0] }",
    ));
    assert!(has(&p, Some(1), "furniture \"plant\"", "radius"), "{p:?}");
    let p = problems(&edited(
        "kind = \"table\", rect = [8.0, 0.5, 10.0, 1.5]",
        "kind = \"table\"",
    ));
    assert!(
        has(&p, Some(1), "furniture \"101-desk\"", "needs `rect"),
        "{p:?}"
    );
    let p = problems(&edited(
        "kind = \"table\", rect = [8.0, 0.5, 10.0, 1.5]",
        "kind = \"other\", parts = [{ band = [0.5, 0.2], rect = [8.0, 0.5, 10.0, 1.5] }, { band = [0.0, 1.0], polygon = [[8.0, 0.5], [9.0, 0.5]] }]",
    ));
    assert!(
        has(&p, Some(1), "furniture \"101-desk\"", "part #1: band"),
        "{p:?}"
    );
    assert!(
        has(
            &p,
            Some(1),
            "furniture \"101-desk\"",
            "part #2: polygon needs at least 3"
        ),
        "{p:?}"
    );
    let p = problems(&edited(
        "kind = \"table\", rect = [8.0, 0.5, 10.0, 1.5]",
        "kind = \"table\", rect = [8.0, 0.5, 10.0, 1.5], parts = [{ band = [0.0, 1.0], circle = [9.0, 1.0, 0.2] }]",
    ));
    assert!(
        has(&p, Some(1), "furniture \"101-desk\"", "not both"),
        "{p:?}"
    );
}

#[test]
fn locations_inside_walls_or_furniture_are_reported() {
    // On the partition wall.
    let p = problems(&edited(
        "x = 9.0, y = 4.0, theta = 0.0",
        "x = 6.0, y = 2.0, theta = 0.0",
    ));
    assert!(has(&p, Some(1), "location \"101\"", "wall #5"), "{p:?}");
    // Under the desk top.
    let p = problems(&edited(
        "x = 9.0, y = 4.0, theta = 0.0",
        "x = 9.0, y = 1.0, theta = 0.0",
    ));
    assert!(
        has(&p, Some(1), "location \"101\"", "\"101-desk\""),
        "{p:?}"
    );
    // Clear of the wall by more than the radius, but not by the planner's margin.
    let p = problems(&edited("x = 1.5, y = 1.5", "x = 1.5, y = 0.3"));
    assert!(
        has(&p, Some(1), "location \"dock-1\"", "planner needs 0.35 m"),
        "{p:?}"
    );
}

#[test]
fn unreachable_locations_are_reported() {
    // Close the door: office 101 and the plant corner are cut off from the dock.
    let text = edited(
        "[6.0, 4.5, 6.0, 8.0],\n",
        "[6.0, 4.5, 6.0, 8.0],\n  [6.0, 3.5, 6.0, 4.5],\n",
    );
    let text = text.replacen(
        "doors = [\n  { name = \"d101\", from = [6.0, 3.5], to = [6.0, 4.5], room = \"101\" },\n]\n",
        "",
        1,
    );
    let p = problems(&text);
    assert!(
        has(&p, Some(1), "location \"101\"", "no driveable path"),
        "{p:?}"
    );
    assert!(!has(&p, Some(2), "location \"201\"", ""), "{p:?}");
    // Remove the elevator: floor 2 is unreachable.
    let cut = GOOD.find("[[elevators]]").unwrap();
    let p = problems(&GOOD[..cut]);
    assert!(
        has(&p, Some(2), "location \"201\"", "no driveable path"),
        "{p:?}"
    );
    assert!(
        has(&p, Some(2), "location \"lobby-2\"", "no driveable path"),
        "{p:?}"
    );
}

#[test]
fn a_map_without_a_dock_is_refused() {
    let p = problems(&edited("kind = \"dock\"", "kind = \"other\""));
    assert!(
        has(&p, None, "docks", "no location of kind \"dock\""),
        "{p:?}"
    );
}

#[test]
fn every_problem_is_reported_at_once() {
    let text = edited("name = \"201\"", "name = \"101\"")
        .replacen("lobby = \"lobby-2\"", "lobby = \"nowhere\"", 1)
        .replacen("id = \"plant\"", "id = \"101-desk\"", 1)
        .replacen("wait_s = 30.0", "wait_s = -5.0", 1);
    let p = problems(&text);
    assert!(p.len() >= 4, "{p:?}");
    let err = check(&text).unwrap_err().to_string();
    assert!(err.contains("t.toml has 4 error(s)"), "{err}");
    assert!(err.contains("floor 2: location \"101\""), "{err}");
}

#[test]
fn wrong_format_version_is_refused() {
    let p = problems(&edited("format = 1", "format = 2"));
    assert!(has(&p, None, "format", "not supported"), "{p:?}");
}

const GRAPH: &str = include_str!("../../tests/fixtures/hand_graph.toml");

/// `GRAPH` with `from` replaced by `to` (which must occur).
fn graph_edited(from: &str, to: &str) -> String {
    assert!(GRAPH.contains(from), "fixture lacks {from:?}");
    GRAPH.replacen(from, to, 1)
}

/// The 1-based line of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).expect("needle in text")]
        .matches('\n')
        .count()
        + 1
}

#[test]
fn a_hand_made_navigation_graph_loads() {
    let l = check(GRAPH).unwrap();
    assert!(l.warnings.is_empty(), "{:?}", l.warnings);
    let g = l.building.navigation.expect("the graph is kept");
    assert_eq!(g.nodes.len(), 5);
    assert_eq!(g.edges.len(), 8);
    assert_eq!(g.nodes[1].id, "door1");
    assert_eq!(g.nodes[1].at, Point::new(6.0, 4.0));
    assert_eq!((g.edges[4].floor, g.edges[4].a.as_str()), (1, "e1"));
}

#[test]
fn graph_edges_to_unknown_nodes_name_the_edge_and_its_line() {
    let text = graph_edited("[\"e1\", \"101\"]", "[\"e1\", \"nowhere\"]");
    let p = problems(&text);
    let line = line_of(&text, "[\"e1\", \"nowhere\"]");
    let item = format!("navigation edge #5 [\"e1\", \"nowhere\"] (line {line})");
    assert!(
        has(
            &p,
            None,
            &item,
            "unknown node \"nowhere\": neither a navigation node nor a location"
        ),
        "{p:?}"
    );
    let shown = check(&text).unwrap_err().to_string();
    assert!(
        shown.contains(&format!("t.toml: {item}: unknown node")),
        "{shown}"
    );
}

#[test]
fn graph_edges_through_walls_are_reported() {
    let text = graph_edited(
        "[\"e1\", \"101\"],",
        "[\"e1\", \"101\"],\n  [\"dock-1\", \"101\"],",
    );
    let p = problems(&text);
    let line = line_of(&text, "[\"dock-1\", \"101\"]");
    assert!(
        has(
            &p,
            Some(1),
            &format!("navigation edge #6 [\"dock-1\", \"101\"] (line {line})"),
            "goes through wall #5"
        ),
        "{p:?}"
    );
    // Through the doorway but 0.2 m from its jamb: too close.
    let text = graph_edited(
        "  { id = \"w2\"",
        "  { id = \"a\", floor = 1, x = 5.5, y = 3.7 },\n  { id = \"b\", floor = 1, x = 6.5, y = 3.7 },\n  { id = \"w2\"",
    )
    .replacen("  [\"lobby-2\"", "  [\"a\", \"b\"],\n  [\"lobby-2\"", 1);
    let p = problems(&text);
    assert!(
        has(
            &p,
            Some(1),
            "navigation edge #6 [\"a\", \"b\"]",
            "passes too close to wall #5 (0.20 m from it)"
        ),
        "{p:?}"
    );
    assert_eq!(p.len(), 1, "{p:?}");
}

#[test]
fn graph_nodes_inside_obstacles_are_reported() {
    let text = graph_edited("x = 7.5, y = 4.0", "x = 9.0, y = 1.0");
    let p = problems(&text);
    let line = line_of(&text, "{ id = \"e1\"");
    assert!(
        has(
            &p,
            Some(1),
            &format!("navigation node #3 \"e1\" (line {line})"),
            "inside or too close to furniture \"101-desk\""
        ),
        "{p:?}"
    );
    let p = problems(&graph_edited("x = 3.0, y = 4.0 }", "x = 3.0, y = 0.3 }"));
    assert!(
        has(
            &p,
            Some(1),
            "navigation node #1 \"w1\"",
            "the planner needs 0.35 m"
        ),
        "{p:?}"
    );
}

#[test]
fn locations_the_graph_does_not_reach_are_reported() {
    let p = problems(&graph_edited("  [\"e1\", \"101\"],\n", ""));
    assert!(
        has(
            &p,
            Some(1),
            "location \"101\"",
            "not connected to the navigation graph"
        ),
        "{p:?}"
    );
    assert!(!has(&p, Some(2), "location \"201\"", ""), "{p:?}");
    // Floor 2 hangs on the elevator: without it, its places are cut off.
    let cut = GRAPH.find("[[elevators]]").unwrap();
    let nav_at = GRAPH.find("[navigation]").unwrap();
    let text = format!("{}{}", &GRAPH[..cut], &GRAPH[nav_at..]);
    let p = problems(&text);
    assert!(
        has(
            &p,
            Some(2),
            "location \"201\"",
            "not connected to the navigation graph"
        ),
        "{p:?}"
    );
}

#[test]
fn bad_graph_ids_floors_and_edges_are_reported() {
    let text = graph_edited("{ id = \"w2\", floor = 2", "{ id = \"w2\", floor = 5")
        .replacen("{ id = \"door1\"", "{ id = \"w1\"", 1)
        .replacen("{ id = \"door2\"", "{ id = \"201\"", 1)
        .replacen("[\"dock-1\", \"w1\"]", "[\"dock-1\", \"dock-1\"]", 1)
        .replacen("[\"lobby-1\", \"w1\"]", "[\"lobby-1\", \"lobby-2\"]", 1);
    let p = problems(&text);
    assert!(
        has(
            &p,
            None,
            "navigation node #4 \"w2\"",
            "floor 5 does not exist"
        ),
        "{p:?}"
    );
    assert!(
        has(&p, Some(1), "navigation node #2 \"w1\"", "same id"),
        "{p:?}"
    );
    assert!(
        has(
            &p,
            Some(2),
            "navigation node #5 \"201\"",
            "also the name of a location"
        ),
        "{p:?}"
    );
    assert!(
        has(&p, Some(1), "navigation edge #1", "joins a node to itself"),
        "{p:?}"
    );
    assert!(
        has(
            &p,
            None,
            "navigation edge #2",
            "floors are joined by elevators, not edges"
        ),
        "{p:?}"
    );
    let p = problems(&graph_edited("x = 3.0, y = 4.0 }", "x = nan, y = 4.0 }"));
    assert!(
        has(&p, Some(1), "navigation node #1 \"w1\"", "non-finite"),
        "{p:?}"
    );
    let err = check(&graph_edited(
        "{ id = \"w1\", floor = 1,",
        "{ id = \"w1\", level = 1,",
    ))
    .unwrap_err()
    .to_string();
    assert!(err.contains("t.toml") && err.contains("level"), "{err}");
}

#[test]
fn a_repeated_graph_edge_is_a_warning() {
    let l = check(&graph_edited(
        "[\"e1\", \"101\"],",
        "[\"e1\", \"101\"],\n  [\"101\", \"e1\"],",
    ))
    .unwrap();
    assert_eq!(l.warnings.len(), 1, "{:?}", l.warnings);
    assert!(
        l.warnings[0].message.contains("joined again"),
        "{:?}",
        l.warnings
    );
}

#[test]
fn missing_file_is_an_io_error() {
    let err = load("/nonexistent/map.toml").unwrap_err();
    assert!(matches!(err, MapError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/map.toml"));
}
