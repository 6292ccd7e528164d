//! Building the world from the map: a rapier pipeline per floor with its walls and furniture,
//! the doors (open), the elevators' shafts and lobbies, the docks, and the robots at their
//! start locations, each with its own stream of odometry noise.

use std::collections::HashMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier2d::math::Vector;
use rapier2d::prelude::PhysicsWorld;
use umr_map::{Building, Floor, LocationKind, Shape};
use umr_msgs::{Pose, Twist};

use super::colliders::{fixed, robot_body, shape_collider};
use super::{DoorState, ElevatorInfo, FloorWorld, Periods, World};
use crate::battery::Battery;
use crate::config::SimConfig;
use crate::robot::{Odometer, Robot};
use crate::tag::{Kind, Tag};
use crate::SimError;

impl World {
    /// Builds the world of `building` with the robots of `config` at their start locations.
    pub fn new(building: &Building, config: SimConfig) -> Result<World, SimError> {
        config.check().map_err(SimError::Config)?;
        let dt = config.physics_dt_s;
        let robot_h = config.robot.height_m;
        let mut floors: Vec<FloorWorld> = building
            .floors
            .iter()
            .map(|floor| build_floor(floor, dt, robot_h))
            .collect();
        let levels: Vec<i32> = floors.iter().map(|f| f.level).collect();
        let floor_ix = |level: i32| levels.iter().position(|&l| l == level);
        let elevators = build_elevators(building, &mut floors, floor_ix)?;
        let mut docks = Vec::new();
        for d in building.docks() {
            if let Some(fi) = floor_ix(d.floor) {
                docks.push((fi, d.pose.x, d.pose.y));
            }
        }
        let periods = Periods::new(&config);
        let mut world = World {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            cfg: config,
            building: building.clone(),
            floors,
            robots: Vec::new(),
            people: Vec::new(),
            obstacles: Vec::new(),
            elevators,
            docks,
            periods,
            step: 0,
            carry_s: 0.0,
            outbox: Vec::new(),
            collisions: 0,
            refused: 0,
            nav: None,
            walks: HashMap::new(),
        };
        for (i, spawn) in world.cfg.robots.clone().iter().enumerate() {
            let loc = building
                .location(&spawn.start)
                .ok_or_else(|| SimError::UnknownLocation(spawn.start.clone()))?;
            let fi = floor_ix(loc.floor).ok_or(SimError::UnknownFloor(loc.floor))?;
            world.spawn_robot(i, &spawn.id, fi, msg_pose(loc.pose));
        }
        Ok(world)
    }

    /// Puts robot `i` of the configuration, `id`, on floor `fi` at `pose`.
    fn spawn_robot(&mut self, i: usize, id: &str, fi: usize, pose: Pose) {
        // Each robot's noise has its own stream, so adding a robot changes no other's.
        let rng = ChaCha8Rng::seed_from_u64(
            self.cfg.seed ^ 0x9e37_79b9_7f4a_7c15u64.wrapping_mul(i as u64 + 1),
        );
        let body = robot_body(&mut self.floors[fi], &self.cfg.robot, i, pose);
        self.robots.push(Robot {
            id: id.to_string(),
            floor: fi,
            body: Some(body),
            pose,
            velocity: (0.0, 0.0, 0.0),
            cmd: Twist::default(),
            cmd_step: 0,
            odom: Odometer::new(pose, rng),
            battery: Battery::new(&self.cfg.battery),
            distance_m: 0.0,
            touching: Vec::new(),
            ride: None,
            // Stagger the robots' sensors so their ray casts spread over the steps.
            next_odom: 0.0,
            next_scan: (i as f64) % self.periods.scan.ceil(),
            next_laser: (i as f64 + 1.0) % self.periods.laser.ceil(),
            next_battery: 0.0,
        });
    }
}

/// The message pose of a map pose.
fn msg_pose(p: umr_map::Pose) -> Pose {
    Pose {
        x: p.x,
        y: p.y,
        theta: p.theta,
    }
}

/// A floor's physics world with its walls and furniture (the parts in a robot's height band
/// block robots; those above only the sensors see), its doors open, its locations.
fn build_floor(floor: &Floor, dt: f64, robot_h: f64) -> FloorWorld {
    let mut phys = PhysicsWorld::new();
    phys.gravity = Vector::ZERO;
    phys.integration_parameters.dt = dt as f32;
    for (i, w) in floor.walls.iter().enumerate() {
        let shape = Shape::Segment { a: w.a, b: w.b };
        phys.insert_collider(
            fixed(
                shape_collider(&shape),
                Tag::full_height(Kind::Wall, i),
                true,
            ),
            None,
        );
    }
    let mut names = Vec::new();
    for (i, f) in floor.furniture.iter().enumerate() {
        names.push(format!("furniture:{}", f.id));
        for part in &f.parts {
            let tag = Tag::new(Kind::Furniture, i, part.band.bottom_m, part.band.top_m);
            let blocks = part.band.overlaps(0.0, robot_h);
            phys.insert_collider(fixed(shape_collider(&part.shape), tag, blocks), None);
        }
    }
    FloorWorld {
        level: floor.level,
        phys,
        furniture: names,
        doors: floor
            .doors
            .iter()
            .map(|d| DoorState {
                name: d.name.clone(),
                a: (d.a.x, d.a.y),
                b: (d.b.x, d.b.y),
                closed: None,
            })
            .collect(),
        locations: floor
            .locations
            .iter()
            .map(|l| (l.name.clone(), msg_pose(l.pose)))
            .collect(),
        wander: floor
            .locations
            .iter()
            .enumerate()
            .filter(|(_, l)| l.kind != LocationKind::Dock)
            .map(|(k, _)| k)
            .collect(),
        movers: 0,
    }
}

/// The elevators with their stops (floor and lobby), each shaft a fixed collider on every
/// floor it stops at.
fn build_elevators(
    building: &Building,
    floors: &mut [FloorWorld],
    floor_ix: impl Fn(i32) -> Option<usize>,
) -> Result<Vec<ElevatorInfo>, SimError> {
    let mut elevators = Vec::new();
    for (ei, e) in building.elevators.iter().enumerate() {
        let mut stops = Vec::new();
        for stop in &e.stops {
            let fi = floor_ix(stop.floor).ok_or_else(|| SimError::Building {
                detail: format!("elevator {} stops at unknown floor {}", e.name, stop.floor),
            })?;
            let lobby = building
                .location(&stop.lobby)
                .ok_or_else(|| SimError::Building {
                    detail: format!("elevator {} has unknown lobby {:?}", e.name, stop.lobby),
                })?;
            stops.push((fi, msg_pose(lobby.pose)));
            let shaft = Shape::Rect(e.shaft);
            floors[fi].phys.insert_collider(
                fixed(
                    shape_collider(&shaft),
                    Tag::full_height(Kind::Shaft, ei),
                    true,
                ),
                None,
            );
        }
        elevators.push(ElevatorInfo {
            name: e.name.clone(),
            ride_s_per_floor: e.ride_s_per_floor,
            stops,
        });
    }
    Ok(elevators)
}
