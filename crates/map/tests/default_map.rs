//! The default building, `maps/office.toml`: it is the generator's output, it loads, every
//! place is reachable from the dock, and its paths are short and keep their clearance.

use std::sync::OnceLock;

use umr_map::office::generate_toml;
use umr_map::plan::polyline_length;
use umr_map::{
    Blocker, Building, Leg, LocationKind, NavMap, Path, Place, PlannerConfig, Point, Search, Shape,
    TravelTimes,
};

fn map_path() -> String {
    format!("{}/../../maps/office.toml", env!("CARGO_MANIFEST_DIR"))
}

fn world() -> &'static (Building, NavMap, TravelTimes) {
    static W: OnceLock<(Building, NavMap, TravelTimes)> = OnceLock::new();
    W.get_or_init(|| {
        let b = umr_map::load(map_path()).unwrap_or_else(|e| panic!("{e}"));
        let nav = NavMap::build(&b, &PlannerConfig::default());
        let tt = TravelTimes::compute(&nav);
        (b, nav, tt)
    })
}

/// A small deterministic generator for picking pairs.
fn pairs(names: &[String], count: usize, seed: u64) -> Vec<(String, String)> {
    let mut s = seed;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s % names.len() as u64) as usize
    };
    (0..count)
        .map(|_| (names[next()].clone(), names[next()].clone()))
        .collect()
}

#[test]
fn committed_map_is_the_generator_output() {
    let committed = std::fs::read_to_string(map_path()).unwrap();
    assert!(
        committed == generate_toml(),
        "maps/office.toml differs from the generator: run `umr map generate-office -o maps/office.toml`"
    );
}

#[test]
fn floor_seven_has_88_offices_and_the_building_has_docks_and_elevators() {
    let (b, _, tt) = world();
    let offices = b.offices(7);
    assert_eq!(offices.len(), 88);
    assert!(b.location("7005").is_some() && b.location("7705").is_some());
    assert!(b.docks().count() >= 1);
    assert_eq!(b.elevators.len(), 2);
    for kind in [
        LocationKind::Kitchen,
        LocationKind::Printer,
        LocationKind::Lab,
        LocationKind::DeadEnd,
    ] {
        assert!(
            b.floor(7).unwrap().locations.iter().any(|l| l.kind == kind),
            "{kind:?}"
        );
    }
    let names: Vec<&str> = offices.iter().map(|l| l.name.as_str()).collect();
    let m = tt.travel_matrix(&names).unwrap();
    assert_eq!(m.len(), 88);
    assert!(m.iter().all(|row| row.len() == 88));
}

#[test]
fn every_location_is_reachable_from_the_dock() {
    let (b, nav, tt) = world();
    let dock = b.docks().next().unwrap();
    for l in b.locations() {
        let t = tt.time_s(&dock.name, &l.name).unwrap();
        assert!(t.is_finite(), "{} unreachable in the oracle", l.name);
        if l.kind == LocationKind::Office {
            let p = nav
                .plan_between(&dock.name, &l.name)
                .unwrap_or_else(|e| panic!("{}: {e}", l.name));
            assert!(
                p.travel_time_s <= t + 1e-6,
                "{}: plan {} s > oracle {t} s",
                l.name,
                p.travel_time_s
            );
        }
    }
}

#[test]
fn oracle_is_consistent_and_close_to_planned_paths() {
    let (_, nav, tt) = world();
    let names = tt.names().to_vec();
    for (a, c) in pairs(&names, 40, 0x5eed) {
        let t_ab = tt.time_s(&a, &c).unwrap();
        let t_ba = tt.time_s(&c, &a).unwrap();
        assert!((t_ab - t_ba).abs() < 1e-6, "{a}->{c}: {t_ab} vs {t_ba}");
        let p = nav.plan_between(&a, &c).unwrap();
        // The oracle is the roadmap cost; the plan is that path smoothed: never longer, and
        // the roadmap is within a few per cent of it.
        assert!(p.travel_time_s <= t_ab + 1e-6, "{a}->{c}");
        assert!(
            t_ab <= p.travel_time_s * 1.05 + 1.0,
            "{a}->{c}: oracle {t_ab} vs plan {}",
            p.travel_time_s
        );
        let drive: f64 = p
            .legs
            .iter()
            .map(|l| match l {
                Leg::Drive { waypoints, .. } => polyline_length(waypoints),
                Leg::Ride { .. } => 0.0,
            })
            .sum();
        assert!((drive - p.length_m).abs() < 1e-6);
    }
}

#[test]
fn roadmap_paths_are_as_short_as_grid_paths() {
    let (b, nav, _) = world();
    let names: Vec<String> = b
        .floor(7)
        .unwrap()
        .locations
        .iter()
        .map(|l| l.name.clone())
        .collect();
    for (a, c) in pairs(&names, 12, 42) {
        let (pa, pc) = (nav.place(&a).unwrap(), nav.place(&c).unwrap());
        let road = nav.plan(pa, pc).unwrap();
        let grid = nav.plan_on_grid(pa, pc).unwrap();
        let grid_len = polyline_length(&grid);
        assert!(
            road.length_m <= grid_len * 1.01 + 0.05,
            "{a}->{c}: roadmap {} m, grid {grid_len} m",
            road.length_m
        );
    }
}

#[test]
fn paths_keep_the_robots_clearance() {
    let (_, nav, tt) = world();
    let names = tt.names().to_vec();
    for (a, c) in pairs(&names, 8, 7) {
        let p = nav.plan_between(&a, &c).unwrap();
        assert_keeps_clearance(nav, &format!("{a} -> {c}"), &p, &[]);
    }
}

/// The fast search (lower bounds across floors, dead-end rooms skipped) against the full
/// whole-building search it replaced: never more than 1 % + 0.1 s slower, on random pairs of
/// named locations and of free poses, on one floor and across floors, with and without
/// blockers; every path keeps the robot's clearance.
fn assert_close_to_reference(what: &str, fast: &Path, reference: &Path) {
    assert!(
        fast.travel_time_s <= reference.travel_time_s * 1.01 + 0.1,
        "{what}: fast {} s, reference {} s",
        fast.travel_time_s,
        reference.travel_time_s
    );
    // Both are optimal on the same roadmap (up to smoothing): neither is much better.
    assert!(
        reference.travel_time_s <= fast.travel_time_s * 1.01 + 0.1,
        "{what}: reference {} s, fast {} s",
        reference.travel_time_s,
        fast.travel_time_s
    );
}

fn assert_keeps_clearance(nav: &NavMap, what: &str, p: &Path, blockers: &[Blocker]) {
    let radius = nav.config().robot_radius_m;
    for leg in &p.legs {
        let Leg::Drive {
            floor, waypoints, ..
        } = leg
        else {
            continue;
        };
        for w in waypoints.windows(2) {
            let n = (w[0].dist(w[1]) / 0.1).ceil().max(1.0) as usize;
            for k in 0..=n {
                let q = w[0].lerp(w[1], k as f64 / n as f64);
                let c = nav.clearance_m(*floor, q, blockers);
                assert!(c >= radius, "{what}: floor {floor} {q:?} clearance {c:.3}");
            }
        }
    }
}

#[test]
fn fast_search_matches_the_full_search_between_named_locations() {
    let (_, nav, tt) = world();
    let names = tt.names().to_vec();
    for (a, c) in pairs(&names, 150, 0xfa57) {
        let (pa, pc) = (nav.place(&a).unwrap(), nav.place(&c).unwrap());
        let fast = nav.plan(pa, pc).unwrap();
        let reference = nav.plan_with(pa, pc, &[], Search::Reference).unwrap();
        let what = format!("{a} -> {c}");
        assert_close_to_reference(&what, &fast, &reference);
        assert_keeps_clearance(nav, &what, &fast, &[]);
    }
}

#[test]
fn fast_search_matches_the_full_search_between_free_poses() {
    let (b, nav, _) = world();
    let dock = b.docks().next().unwrap();
    let reach = nav.reachable_from(dock.floor, dock.pose.point());
    let mut s: u64 = 0x9e37_79b9;
    let mut unit = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let levels: Vec<i32> = b.floors.iter().map(|f| f.level).collect();
    let mut poses: Vec<Place> = Vec::new();
    while poses.len() < 80 {
        let level = levels[(unit() * levels.len() as f64) as usize % levels.len()];
        let p = Point::new(unit() * 100.0, unit() * 50.0);
        if nav.is_traversable(level, p) && reach.contains(level, p) {
            poses.push(Place {
                floor: level,
                at: p,
            });
        }
    }
    let mut across = 0;
    for w in poses.chunks(2) {
        let (a, c) = (w[0], w[1]);
        let fast = nav.plan(a, c).unwrap();
        let reference = nav.plan_with(a, c, &[], Search::Reference).unwrap();
        let what = format!("{a:?} -> {c:?}");
        assert_close_to_reference(&what, &fast, &reference);
        assert_keeps_clearance(nav, &what, &fast, &[]);
        across += usize::from(a.floor != c.floor);
    }
    assert!(across >= 10, "{across} pairs across floors");
}

#[test]
fn fast_search_matches_the_full_search_round_blockers() {
    let (_, nav, tt) = world();
    let names = tt.names().to_vec();
    let mut compared = 0;
    for (a, c) in pairs(&names, 40, 0xb10c) {
        let (pa, pc) = (nav.place(&a).unwrap(), nav.place(&c).unwrap());
        let free = nav.plan(pa, pc).unwrap();
        // A trolley in the middle of the longest drive.
        let Some((floor, pts)) = free
            .legs
            .iter()
            .filter_map(|l| match l {
                Leg::Drive {
                    floor, waypoints, ..
                } if waypoints.len() >= 2 => Some((*floor, waypoints)),
                _ => None,
            })
            .max_by(|x, y| polyline_length(x.1).total_cmp(&polyline_length(y.1)))
        else {
            continue;
        };
        let (i, _) = pts
            .windows(2)
            .enumerate()
            .max_by(|x, y| x.1[0].dist(x.1[1]).total_cmp(&y.1[0].dist(y.1[1])))
            .unwrap();
        let m = pts[i].lerp(pts[i + 1], 0.5);
        if m.dist(pa.at) < 2.0 || m.dist(pc.at) < 2.0 {
            continue;
        }
        let blockers = [Blocker {
            floor,
            shape: Shape::disc(m.x, m.y, 0.4),
        }];
        let fast = nav.plan_avoiding(pa, pc, &blockers);
        let reference = nav.plan_with(pa, pc, &blockers, Search::Reference);
        let what = format!("{a} -> {c} round {m:?}");
        match (fast, reference) {
            (Ok(f), Ok(r)) => {
                assert_close_to_reference(&what, &f, &r);
                assert_keeps_clearance(nav, &what, &f, &blockers);
                compared += 1;
            }
            (Err(_), Err(_)) => {}
            (f, r) => panic!("{what}: fast {f:?}, reference {r:?}"),
        }
    }
    assert!(compared >= 20, "{compared}");
}
