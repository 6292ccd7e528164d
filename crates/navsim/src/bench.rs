//! The navigation benchmark behind `umr nav bench`: one robot drives a fixed tour of a floor
//! of the default building in the sim, faster than real time, among wandering people and the
//! map's furniture, and the run is scored (collisions, the true clearance kept, localization
//! error against ground truth, control-loop time per scan). Seeded: the same options give the
//! same run (wall-clock figures aside).

use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;
use umr_map::Building;
use umr_msgs::{NavState, NavTarget};
use umr_sim::SimConfig;

use crate::harness::{Ending, Trial};
use umr_navigation::{NavConfig, Site};

/// The default tour of floor 7: from the dock across the floor and back, through offices on
/// every corridor, the kitchen, the lab and the café.
pub const DEFAULT_TOUR: &[&str] = &[
    "dock-1",
    "7001",
    "7724",
    "kitchen-7",
    "7012",
    "7701",
    "lab-7",
    "cafe-7",
    "7024",
    "7118",
    "dock-1",
];

#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub floor: i32,
    /// Locations visited in order; the first is where the robot starts.
    pub tour: Vec<String>,
    /// People wandering between the floor's locations.
    pub people: usize,
    pub seed: u64,
    /// A leg not finished in this much simulated time counts as not arrived, seconds.
    pub leg_limit_s: f64,
    /// The robot has the planar laser and localizes with it (the default); without, it
    /// localizes with the depth camera alone.
    pub laser: bool,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            floor: 7,
            tour: DEFAULT_TOUR.iter().map(|s| s.to_string()).collect(),
            people: 8,
            seed: 1,
            leg_limit_s: 600.0,
            laser: true,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct LegReport {
    pub from: String,
    pub to: String,
    /// "arrived", "blocked: …", "refused: …", "timed out".
    pub outcome: String,
    pub sim_seconds: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub floor: i32,
    pub people: usize,
    pub legs: usize,
    pub arrived: usize,
    pub collisions: u64,
    /// Smallest true gap between the robot's rim and anything, metres, and where it was:
    /// (x, y, what: "map", "obstacle" or "person").
    pub min_clearance_m: f64,
    pub min_clearance_at: (f64, f64, String),
    pub loc_error_mean_m: f64,
    pub loc_error_max_m: f64,
    pub control_p50_ms: f64,
    pub control_p99_ms: f64,
    pub control_max_ms: f64,
    /// CPU time of the control step (the wall-clock figures include waiting for a core on a
    /// loaded machine).
    pub control_cpu_p50_ms: f64,
    pub control_cpu_p99_ms: f64,
    pub control_cpu_max_ms: f64,
    /// Where the largest localization error was: (sim seconds, x, y).
    pub loc_error_max_at: (f64, f64, f64),
    pub scans: usize,
    pub replans: u64,
    pub distance_m: f64,
    pub sim_seconds: f64,
    pub wall_seconds: f64,
    /// Loading the planner and the likelihood fields and building the world, seconds.
    pub setup_seconds: f64,
    pub leg_reports: Vec<LegReport>,
    /// Navigation's log lines, with the simulated second of each.
    #[serde(skip)]
    pub log: Vec<(f64, String)>,
}

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("the building has no floor {0}")]
    NoFloor(i32),
    #[error("the tour needs at least two locations")]
    ShortTour,
    #[error("tour location {0:?} is not on floor {1}")]
    NotOnFloor(String, i32),
    #[error(transparent)]
    Sim(#[from] umr_sim::SimError),
}

/// Runs the tour on floor `opts.floor` of `building` (only that floor is simulated).
pub fn run(building: &Building, opts: &BenchOptions) -> Result<BenchReport, BenchError> {
    let setup = Instant::now();
    let mut b = building.clone();
    b.floors.retain(|f| f.level == opts.floor);
    if b.floors.is_empty() {
        return Err(BenchError::NoFloor(opts.floor));
    }
    for e in &mut b.elevators {
        e.stops.retain(|s| s.floor == opts.floor);
    }
    if opts.tour.len() < 2 {
        return Err(BenchError::ShortTour);
    }
    for name in &opts.tour {
        if b.floors[0].location(name).is_none() {
            return Err(BenchError::NotOnFloor(name.clone(), opts.floor));
        }
    }
    let mut cfg = NavConfig::default();
    cfg.localization.use_laser = opts.laser;
    let site = Arc::new(Site::build(
        b.clone(),
        &umr_navigation::site::driving_planner(),
        &cfg,
    ));
    let mut sim_cfg = SimConfig {
        seed: opts.seed,
        ..SimConfig::default()
    };
    sim_cfg.laser.enabled = opts.laser;
    let mut t = Trial::new(&b, site, sim_cfg, cfg, "cobot1", &opts.tour[0])?;
    for i in 0..opts.people {
        t.add_wanderer(&format!("person{}", i + 1), opts.floor)?;
    }
    let setup_seconds = setup.elapsed().as_secs_f64();
    let wall = Instant::now();
    let sim_start = t.world.elapsed_s();
    let mut legs = Vec::new();
    for (i, w) in opts.tour.windows(2).enumerate() {
        let t0 = t.world.elapsed_s();
        let end = t.drive_to(
            i as u64 + 1,
            NavTarget::Location { name: w[1].clone() },
            opts.leg_limit_s,
        );
        let outcome = match end {
            Ending::Status(NavState::Arrived) => "arrived".to_string(),
            Ending::Status(NavState::Blocked { detail, .. }) => format!("blocked: {detail}"),
            Ending::Status(NavState::Refused { reason }) => format!("refused: {reason}"),
            Ending::Status(other) => format!("{other:?}"),
            Ending::TimedOut => "timed out".to_string(),
        };
        legs.push(LegReport {
            from: w[0].clone(),
            to: w[1].clone(),
            outcome,
            sim_seconds: t.world.elapsed_s() - t0,
        });
    }
    let sc = &t.score;
    Ok(BenchReport {
        floor: opts.floor,
        people: opts.people,
        legs: legs.len(),
        arrived: legs.iter().filter(|l| l.outcome == "arrived").count(),
        collisions: sc.collisions,
        min_clearance_m: sc.min_clearance_m,
        min_clearance_at: (
            sc.min_clearance_at.0,
            sc.min_clearance_at.1,
            sc.min_clearance_at.2.to_string(),
        ),
        loc_error_mean_m: sc.loc_error_mean_m(),
        loc_error_max_m: sc.loc_error_max_m(),
        control_p50_ms: sc.control_quantile_ms(0.5),
        control_p99_ms: sc.control_quantile_ms(0.99),
        control_max_ms: sc.control_quantile_ms(1.0),
        control_cpu_p50_ms: sc.control_cpu_quantile_ms(0.5),
        control_cpu_p99_ms: sc.control_cpu_quantile_ms(0.99),
        control_cpu_max_ms: sc.control_cpu_quantile_ms(1.0),
        loc_error_max_at: sc.loc_error_max_at,
        scans: sc.control_ms.len(),
        replans: sc.replans,
        distance_m: t.world.distance_m("cobot1").unwrap_or(0.0),
        sim_seconds: t.world.elapsed_s() - sim_start,
        wall_seconds: wall.elapsed().as_secs_f64(),
        setup_seconds,
        leg_reports: legs,
        log: sc.logs.clone(),
    })
}
