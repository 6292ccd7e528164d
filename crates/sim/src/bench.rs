//! The sim benchmark: robots roaming a floor on their own sensors (a reactive wander: drive
//! ahead, turn away from whatever the depth camera and laser see close in front), people
//! wandering between the floor's locations, every sensor at its configured rate; the world
//! stepped as fast as it goes. Reports the real-time factor. `umr sim bench` runs it on the
//! default floor and adds the process's peak memory.

use std::time::Instant;

use serde::Serialize;
use umr_map::Building;
use umr_msgs::{Scan, SimCommand, Twist};

use crate::config::RobotSpawn;
use crate::{SimConfig, SimError, SimOutput, World};

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub floor: i32,
    pub robots: usize,
    pub people: usize,
    pub sim_seconds: f64,
    /// Rate of odometry, depth camera and laser, Hz.
    pub sensor_hz: f64,
    pub seed: u64,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            floor: 7,
            robots: 3,
            people: 10,
            sim_seconds: 600.0,
            sensor_hz: 10.0,
            seed: 1,
        }
    }
}

/// What it measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Simulated seconds per wall-clock second while stepping.
    pub rtf: f64,
    pub robots: usize,
    pub people: usize,
    pub floor: i32,
    pub sim_seconds: f64,
    /// Wall-clock time spent stepping (the world's construction is `setup_seconds`).
    pub wall_seconds: f64,
    /// CPU time the stepping thread got (from /proc/thread-self/schedstat; `None` elsewhere),
    /// and the real-time factor per CPU second: on a loaded machine the wall-clock figure
    /// drops, this one does not.
    pub cpu_seconds: Option<f64>,
    pub rtf_cpu: Option<f64>,
    pub setup_seconds: f64,
    pub physics_steps: u64,
    pub physics_dt_s: f64,
    pub sensor_hz: f64,
    pub depth_rays: u32,
    pub laser_rays: u32,
    pub scans: u64,
    pub laser_scans: u64,
    pub odometry: u64,
    pub collisions: u64,
    /// Metres the robots drove, all together.
    pub robot_distance_m: f64,
}

/// Runs the benchmark on `building`.
pub fn run(building: &Building, opts: &BenchOptions) -> Result<BenchReport, SimError> {
    let setup = Instant::now();
    let floor = building
        .floor(opts.floor)
        .ok_or(SimError::UnknownFloor(opts.floor))?;
    // Robots start at the floor's docks, then at its other locations, in file order.
    let mut starts: Vec<&str> = floor
        .locations
        .iter()
        .filter(|l| l.kind == umr_map::LocationKind::Dock)
        .map(|l| l.name.as_str())
        .collect();
    starts.extend(
        floor
            .locations
            .iter()
            .filter(|l| l.kind != umr_map::LocationKind::Dock)
            .map(|l| l.name.as_str()),
    );
    if starts.len() < opts.robots {
        return Err(SimError::BadScenario(format!(
            "floor {} has {} locations for {} robots",
            opts.floor,
            starts.len(),
            opts.robots
        )));
    }
    let mut cfg = SimConfig {
        seed: opts.seed,
        rtf: 0.0,
        robots: (0..opts.robots)
            .map(|i| RobotSpawn {
                id: format!("cobot{}", i + 1),
                start: starts[i].to_string(),
            })
            .collect(),
        ..SimConfig::default()
    };
    cfg.odometry.rate_hz = opts.sensor_hz;
    cfg.depth_camera.rate_hz = opts.sensor_hz;
    cfg.laser.enabled = true;
    cfg.laser.rate_hz = opts.sensor_hz;
    let mut world = World::new(building, cfg.clone())?;
    for i in 0..opts.people {
        world.command(&SimCommand::AddWanderer {
            id: format!("person{}", i + 1),
            floor: opts.floor,
            locations: Vec::new(),
        })?;
    }
    // The wanderers' first legs are planned on the first step (the planner's map is built
    // then): count that as setup.
    world.step(cfg.physics_dt_s);
    let mut drivers: Vec<Wander> = (0..opts.robots).map(|_| Wander::default()).collect();
    let ids: Vec<String> = world.robot_ids().map(str::to_string).collect();
    let setup_seconds = setup.elapsed().as_secs_f64();

    let start_steps = world.steps();
    let start_s = world.elapsed_s();
    let (mut scans, mut laser_scans, mut odometry, mut collisions) = (0u64, 0u64, 0u64, 0u64);
    let wall = Instant::now();
    let cpu0 = thread_cpu_seconds();
    // Navigation sends a command at 10 Hz: so does the bench.
    let tick_s = 0.1;
    while world.elapsed_s() - start_s < opts.sim_seconds {
        for (i, id) in ids.iter().enumerate() {
            let cmd = drivers[i].command();
            world.set_cmd_vel(id, &cmd)?;
        }
        world.step(tick_s);
        for out in world.drain_outputs() {
            match out {
                SimOutput::Scan { robot, scan } => {
                    scans += 1;
                    if let Some(i) = ids.iter().position(|r| *r == robot) {
                        drivers[i].depth = Some(scan);
                    }
                }
                SimOutput::Laser { robot, scan } => {
                    laser_scans += 1;
                    if let Some(i) = ids.iter().position(|r| *r == robot) {
                        drivers[i].laser = Some(scan);
                    }
                }
                SimOutput::Odometry { .. } => odometry += 1,
                SimOutput::Collision { .. } => collisions += 1,
                _ => {}
            }
        }
    }
    let wall_seconds = wall.elapsed().as_secs_f64();
    let cpu_seconds = match (cpu0, thread_cpu_seconds()) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    let sim_seconds = world.elapsed_s() - start_s;
    Ok(BenchReport {
        rtf: sim_seconds / wall_seconds.max(1e-9),
        robots: opts.robots,
        people: opts.people,
        floor: opts.floor,
        sim_seconds,
        wall_seconds,
        cpu_seconds,
        rtf_cpu: cpu_seconds.map(|c| sim_seconds / c.max(1e-9)),
        setup_seconds,
        physics_steps: world.steps() - start_steps,
        physics_dt_s: cfg.physics_dt_s,
        sensor_hz: opts.sensor_hz,
        depth_rays: cfg.depth_camera.rays,
        laser_rays: cfg.laser.rays,
        scans,
        laser_scans,
        odometry,
        collisions,
        robot_distance_m: ids.iter().filter_map(|id| world.distance_m(id)).sum(),
    })
}

/// Time this thread has run on a CPU, seconds (Linux).
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns / 1e9)
}

/// A reactive wander on the latest scans: ahead at 0.6 m/s, turning towards the freer side;
/// turning on the spot when something is within 0.8 m in front.
#[derive(Debug, Default)]
struct Wander {
    depth: Option<Scan>,
    laser: Option<Scan>,
}

impl Wander {
    fn command(&self) -> Twist {
        let mut front = f64::INFINITY;
        let (mut left, mut right) = (0.0, 0.0);
        for scan in self.depth.iter().chain(self.laser.iter()) {
            for (i, r) in scan.ranges.iter().enumerate() {
                let a = scan.angle_min + scan.angle_step * i as f64;
                let r = r.map_or(scan.range_max_m, f64::from);
                if a.abs() < 0.5 {
                    front = front.min(r);
                }
                if a > 0.0 {
                    left += r;
                } else {
                    right += r;
                }
            }
        }
        let turn = if left >= right { 1.0 } else { -1.0 };
        if front < 0.8 {
            Twist {
                vx: 0.0,
                vy: 0.0,
                omega: turn,
            }
        } else {
            Twist {
                vx: 0.6,
                vy: 0.0,
                omega: 0.3 * turn,
            }
        }
    }
}
