//! Path planning on small hand-made maps with known answers, and on the default building.

use std::f64::consts::TAU;

use umr_map::{
    Blocker, Building, Leg, NavMap, Path, Place, PlanError, PlannerConfig, Point, Shape,
    TravelTimes,
};

fn fixture(name: &str) -> Building {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    umr_map::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn nav(b: &Building) -> NavMap {
    NavMap::build(b, &PlannerConfig::default())
}

/// Length of the shortest path from `a` to `b` keeping `c` from the point `o`, wrapping round
/// `o` counter-clockwise from `a`'s side (`ccw`) or clockwise.
fn wrap_length(a: Point, b: Point, o: Point, c: f64, ccw: bool) -> f64 {
    let (da, db) = (a.dist(o), b.dist(o));
    let ang = |p: Point| (p.y - o.y).atan2(p.x - o.x);
    let mut phi = (ang(b) - ang(a)).rem_euclid(TAU);
    if !ccw {
        phi = TAU - phi;
    }
    let theta = phi - (c / da).acos() - (c / db).acos();
    (da * da - c * c).sqrt() + (db * db - c * c).sqrt() + c * theta.max(0.0)
}

fn drive_points(p: &Path) -> Vec<(i32, Vec<Point>)> {
    p.legs
        .iter()
        .filter_map(|l| match l {
            Leg::Drive {
                floor, waypoints, ..
            } => Some((*floor, waypoints.clone())),
            Leg::Ride { .. } => None,
        })
        .collect()
}

/// Every point of every drive leg, every 5 cm, keeps `min_m` from the map's obstacles and
/// from `blockers`.
fn assert_clearance(nav: &NavMap, p: &Path, blockers: &[Blocker], min_m: f64) {
    for (floor, pts) in drive_points(p) {
        for w in pts.windows(2) {
            let n = (w[0].dist(w[1]) / 0.05).ceil().max(1.0) as usize;
            for k in 0..=n {
                let q = w[0].lerp(w[1], k as f64 / n as f64);
                let c = nav.clearance_m(floor, q, blockers);
                assert!(
                    c >= min_m,
                    "floor {floor} ({:.2}, {:.2}) has clearance {c:.3} < {min_m}",
                    q.x,
                    q.y
                );
            }
        }
    }
}

#[test]
fn open_room_path_is_the_straight_line() {
    let b = fixture("wall_room.toml");
    let nav = nav(&b);
    let p = nav
        .plan(Place::new(1, 1.0, 1.0), Place::new(1, 4.0, 9.0))
        .unwrap();
    let expected = Point::new(1.0, 1.0).dist(Point::new(4.0, 9.0));
    assert!((p.length_m - expected).abs() < 1e-9, "{}", p.length_m);
    assert!((p.travel_time_s - expected / 0.6).abs() < 1e-9);
}

#[test]
fn path_round_a_wall_end_is_near_the_exact_optimum() {
    let b = fixture("wall_room.toml");
    let nav = nav(&b);
    let p = nav.plan_between("dock", "east").unwrap();
    let (a, g, o) = (
        Point::new(2.0, 2.0),
        Point::new(8.0, 2.0),
        Point::new(5.0, 7.0),
    );
    // The exact optimum with the planner's 0.35 m clearance (round the top of the wall), and
    // with only the robot's 0.25 m radius: a path on a 0.1 m grid lies in between, near the
    // first.
    let best = wrap_length(a, g, o, 0.35, false);
    let floor = wrap_length(a, g, o, 0.25, false);
    assert!((best - 12.40).abs() < 0.01, "{best}");
    assert!(p.length_m >= floor - 1e-9, "{} < {floor}", p.length_m);
    assert!(p.length_m <= best * 1.01, "{} > {best} + 1%", p.length_m);
    assert_clearance(&nav, &p, &[], 0.25);
}

#[test]
fn multi_floor_route_rides_the_elevator_and_adds_its_time() {
    let b = fixture("../fixtures/two_floors.toml");
    let nav = nav(&b);
    let p = nav.plan_between("101", "201").unwrap();
    assert_eq!(p.legs.len(), 3, "{:?}", p.legs);
    match &p.legs[1] {
        Leg::Ride {
            elevator,
            from_floor,
            to_floor,
            time_s,
        } => {
            assert_eq!((elevator.as_str(), *from_floor, *to_floor), ("A", 1, 2));
            assert_eq!(*time_s, 38.0);
        }
        other => panic!("expected a ride, got {other:?}"),
    }
    let floors: Vec<i32> = drive_points(&p).iter().map(|d| d.0).collect();
    assert_eq!(floors, [1, 2]);
    // Each floor: from the office round the door jamb at (6, 4.5) to the lobby.
    let leg = wrap_length(
        Point::new(9.0, 4.0),
        Point::new(1.8, 6.2),
        Point::new(6.0, 4.5),
        0.35,
        false,
    );
    assert!(
        p.length_m <= 2.0 * leg * 1.01,
        "{} vs {}",
        p.length_m,
        2.0 * leg
    );
    assert!(
        p.length_m
            >= 2.0
                * wrap_length(
                    Point::new(9.0, 4.0),
                    Point::new(1.8, 6.2),
                    Point::new(6.0, 4.5),
                    0.25,
                    false
                )
                - 1e-9
    );
    assert!((p.travel_time_s - (p.length_m / 0.6 + 38.0)).abs() < 1e-9);
    assert_clearance(&nav, &p, &[], 0.25);
    // The oracle agrees (it uses the roadmap before smoothing: a little longer at most).
    let tt = TravelTimes::compute(&nav);
    let t = tt.time_s("101", "201").unwrap();
    assert!(
        t >= p.travel_time_s - 1e-6 && t <= p.travel_time_s * 1.03,
        "{t} vs {}",
        p.travel_time_s
    );
}

#[test]
fn a_blocked_corridor_is_driven_round_the_other_way() {
    let b = fixture("ring.toml");
    let nav = nav(&b);
    let free = nav.plan_between("south", "north").unwrap();
    let west_only = drive_points(&free)[0].1.iter().all(|p| p.x < 8.0);
    assert!(west_only, "{:?}", free.legs);
    // A trolley in the west corridor: 4 m wide, the disc leaves 0.2 m either side.
    let blockers = [Blocker {
        floor: 1,
        shape: Shape::disc(2.0, 10.0, 1.8),
    }];
    let from = nav.place("south").unwrap();
    let to = nav.place("north").unwrap();
    let round = nav.plan_avoiding(from, to, &blockers).unwrap();
    assert!(
        drive_points(&round)[0].1.iter().any(|p| p.x > 12.0),
        "{:?}",
        round.legs
    );
    assert!(round.length_m > free.length_m + 5.0);
    assert_clearance(&nav, &round, &blockers, 0.25);
    // Both ways blocked: no path, and the error says where from and to.
    let both = [
        blockers[0].clone(),
        Blocker {
            floor: 1,
            shape: Shape::Rect(umr_map::Rect::from_corners(
                Point::new(12.0, 9.0),
                Point::new(20.0, 11.0),
            )),
        },
    ];
    let err = nav.plan_avoiding(from, to, &both).unwrap_err();
    assert!(matches!(err, PlanError::NoPath { .. }), "{err}");
}

#[test]
fn a_table_top_blocks_the_robot_but_its_legs_alone_would_not() {
    let b = fixture("table_corridor.toml");
    let nav = nav(&b);
    let (a, g) = (Place::new(1, 1.0, 1.5), Place::new(1, 9.0, 1.5));
    let err = nav.plan(a, g).unwrap_err();
    assert!(matches!(err, PlanError::NoPath { .. }), "{err}");
    // A planar laser at 0.3 m sees only the four legs.
    let floor = b.floor(1).unwrap();
    let seen = floor.obstacles_at_height(0.3);
    assert_eq!(seen.len(), 4 + 4, "4 walls and 4 legs");
    // The same table without its top: the robot drives straight between the legs.
    let mut legs_only = b.clone();
    legs_only.floors[0].furniture[0]
        .parts
        .retain(|p| p.name == "leg");
    let nav2 = NavMap::build(&legs_only, &PlannerConfig::default());
    let p = nav2.plan(a, g).unwrap();
    assert!((p.length_m - 8.0).abs() < 1e-9, "{}", p.length_m);
}

#[test]
fn clearance_queries_are_exact() {
    let b = fixture("wall_room.toml");
    let nav = nav(&b);
    let c = nav.clearance_m(1, Point::new(5.5, 3.0), &[]);
    assert!((c - 0.5).abs() < 1e-12, "{c}");
    assert!(nav.is_free(1, Point::new(5.5, 3.0), 0.5, &[]));
    assert!(!nav.is_free(1, Point::new(5.5, 3.0), 0.51, &[]));
    let blockers = [Blocker {
        floor: 1,
        shape: Shape::disc(7.0, 3.0, 1.0),
    }];
    assert!((nav.clearance_m(1, Point::new(5.5, 3.0), &blockers) - 0.5).abs() < 1e-12);
    assert!((nav.clearance_m(1, Point::new(7.0, 4.2), &blockers) - 0.2).abs() < 1e-12);
    assert!(!nav.is_free(9, Point::new(5.5, 3.0), 0.1, &[]));
}

#[test]
fn bad_endpoints_are_refused() {
    let b = fixture("wall_room.toml");
    let nav = nav(&b);
    let on_wall = nav.plan(Place::new(1, 5.0, 3.0), Place::new(1, 8.0, 2.0));
    // Start on the wall: the robot first backs off to free space 0.4 m away.
    let p = on_wall.unwrap();
    assert_eq!(drive_points(&p)[0].1[0], Point::new(5.0, 3.0));
    assert!(matches!(
        nav.plan(Place::new(1, 2.0, 2.0), Place::new(1, 5.0, 3.0)),
        Err(PlanError::GoalBlocked { .. })
    ));
    assert!(matches!(
        nav.plan(Place::new(1, -30.0, 2.0), Place::new(1, 8.0, 2.0)),
        Err(PlanError::StartBlocked { .. })
    ));
    assert!(matches!(
        nav.plan(Place::new(4, 2.0, 2.0), Place::new(1, 8.0, 2.0)),
        Err(PlanError::UnknownFloor(4))
    ));
    assert!(matches!(
        nav.plan_between("dock", "nowhere"),
        Err(PlanError::UnknownLocation(_))
    ));
}

/// A map with a hand-made navigation graph: the planner drives along it (smoothed), the
/// oracle's times are its edges' lengths, and poses off the graph join it.
#[test]
fn a_hand_made_graph_replaces_the_derived_roadmap() {
    let b = fixture("hand_graph.toml");
    let nav = nav(&b);
    assert!(nav.is_hand_made());
    // 5 locations and 5 nodes; 8 edges both ways and the elevator's 2 rides.
    assert_eq!(nav.roadmap_size(), (10, 18));
    let derived = {
        let mut plain = b.clone();
        plain.navigation = None;
        NavMap::build(&plain, &PlannerConfig::default())
    };
    assert!(!derived.is_hand_made());
    assert!(derived.roadmap_size().0 > 10);

    // dock-1 → w1 → door1 → e1 → 101 along the graph.
    let graph_m = Point::new(1.5, 1.5).dist(Point::new(3.0, 4.0)) + 3.0 + 1.5 + 1.5;
    let tt = TravelTimes::compute(&nav);
    let t = tt.time_s("dock-1", "101").unwrap();
    assert!((t - graph_m / 0.6).abs() < 1e-9, "{t} vs {}", graph_m / 0.6);
    let p = nav.plan_between("dock-1", "101").unwrap();
    assert!(p.length_m <= graph_m + 1e-9, "{} > {graph_m}", p.length_m);
    assert_clearance(&nav, &p, &[], 0.25);
    // Through the doorway: the path crosses x = 6 between the jambs.
    let pts = &drive_points(&p)[0].1;
    let crossing = pts
        .windows(2)
        .find(|w| (w[0].x - 6.0) * (w[1].x - 6.0) <= 0.0)
        .unwrap();
    let t6 = (6.0 - crossing[0].x) / (crossing[1].x - crossing[0].x);
    let y6 = crossing[0].y + t6 * (crossing[1].y - crossing[0].y);
    assert!((3.5..=4.5).contains(&y6), "{y6}");

    // Across floors through the elevator, as with a derived roadmap.
    let p = nav.plan_between("101", "201").unwrap();
    assert_eq!(p.legs.len(), 3, "{:?}", p.legs);
    assert!(matches!(&p.legs[1], Leg::Ride { elevator, .. } if elevator == "A"));
    assert_clearance(&nav, &p, &[], 0.25);
    let t = tt.time_s("101", "201").unwrap();
    assert!(p.travel_time_s <= t + 1e-6, "{} > {t}", p.travel_time_s);

    // A pose off the graph joins the graph nodes it sees.
    let p = nav
        .plan(Place::new(1, 2.0, 6.0), Place::new(1, 10.0, 5.5))
        .unwrap();
    assert_clearance(&nav, &p, &[], 0.25);
    assert!(p.length_m > Point::new(2.0, 6.0).dist(Point::new(10.0, 5.5)));
}
