//! The world: one rapier pipeline per floor (walls, closed doors, elevator shafts and
//! furniture parts as fixed colliders; robots as dynamic bodies; people as kinematic ones;
//! obstacles placed at runtime), the robots' and people's own state in sets addressed by
//! index, and one [`World::step`] that advances everything by fixed physics steps and queues
//! what the sensors, the battery, the elevators and the contacts produced. No I/O, no clock
//! of its own: time is the number of steps taken.
//!
//! Modules, one per idea: [`build`] (the world from the map and the robots at their starts),
//! [`colliders`] (map shapes and bodies as rapier colliders, the physics groups),
//! [`physics`] (one physics step, in its stages), [`sensing`] (what the sensors and the
//! camera report), [`crowd`] (how the people move among the robots), [`elevators`] (rides),
//! [`commands`] (the scenario's commands: obstacles, people, doors, batteries).

use std::collections::HashMap;

use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::{ColliderHandle, PhysicsWorld};
use umr_map::{Building, NavMap};
use umr_msgs::{
    BatteryState, Collision, ElevatorRide, Odometry, Pose, Scan, SimStats, SimTime, Twist,
    WalkPoint,
};

use crate::battery::Battery;
use crate::config::SimConfig;
use crate::people::Person;
use crate::robot::{self, Robot};
use crate::SimError;

mod build;
mod colliders;
mod commands;
mod crowd;
mod elevators;
mod physics;
mod sensing;

/// Something the world produced for the outside: the agent publishes each on its key.
#[derive(Debug, Clone, PartialEq)]
pub enum SimOutput {
    /// Wheel odometry, with noise and drift.
    Odometry {
        robot: String,
        odom: Odometry,
    },
    /// The true pose, for tests and the monitor.
    GroundTruth {
        robot: String,
        odom: Odometry,
    },
    /// The depth camera, flattened to a scan.
    Scan {
        robot: String,
        scan: Scan,
    },
    /// The planar laser (when enabled).
    Laser {
        robot: String,
        scan: Scan,
    },
    Collision {
        robot: String,
        collision: Collision,
    },
    Battery {
        robot: String,
        state: BatteryState,
    },
    Elevator {
        robot: String,
        ride: ElevatorRide,
    },
}

struct FloorWorld {
    level: i32,
    phys: PhysicsWorld,
    furniture: Vec<String>,
    doors: Vec<DoorState>,
    /// Named locations of this floor: name and pose.
    locations: Vec<(String, Pose)>,
    /// The locations people wander between when not told which: all but the robots' docks
    /// (people do not walk up to a charging station, where a robot stands most of the day).
    wander: Vec<usize>,
    /// Robots and people on this floor (a floor without any is not stepped).
    movers: usize,
}

#[derive(Debug)]
struct DoorState {
    name: String,
    a: (f64, f64),
    b: (f64, f64),
    closed: Option<ColliderHandle>,
}

#[derive(Debug)]
struct ElevatorInfo {
    name: String,
    ride_s_per_floor: f64,
    /// (floor index, lobby pose).
    stops: Vec<(usize, Pose)>,
}

#[derive(Debug)]
struct Obstacle {
    id: String,
    floor: usize,
    collider: ColliderHandle,
}

/// Sensor and report periods, in physics steps.
#[derive(Debug, Clone, Copy)]
struct Periods {
    odom: f64,
    scan: f64,
    laser: f64,
    battery: f64,
    cmd_timeout: u64,
}

/// The simulated building with its robots and people.
pub struct World {
    cfg: SimConfig,
    building: Building,
    floors: Vec<FloorWorld>,
    robots: Vec<Robot>,
    people: Vec<Person>,
    obstacles: Vec<Option<Obstacle>>,
    elevators: Vec<ElevatorInfo>,
    /// (floor index, x, y) of every dock.
    docks: Vec<(usize, f64, f64)>,
    periods: Periods,
    step: u64,
    carry_s: f64,
    outbox: Vec<SimOutput>,
    collisions: u64,
    refused: u64,
    rng: ChaCha8Rng,
    /// The planner's map, for wandering people; built when the first wanderer comes.
    nav: Option<NavMap>,
    /// Walks planned between locations: (floor, from, to) → points (`None`: no way).
    walks: HashMap<(usize, usize, usize), Option<Vec<WalkPoint>>>,
}

impl World {
    // ---- time ----

    /// Advances the world by `dt_s` seconds, in whole physics steps (a remainder is carried to
    /// the next call). Returns the number of physics steps taken.
    pub fn step(&mut self, dt_s: f64) -> u64 {
        if !dt_s.is_finite() || dt_s <= 0.0 {
            return 0;
        }
        let h = self.cfg.physics_dt_s;
        self.carry_s += dt_s;
        let n = ((self.carry_s / h) + 1e-9).floor() as u64;
        self.carry_s = (self.carry_s - n as f64 * h).max(0.0);
        for _ in 0..n {
            self.physics_step();
        }
        n
    }

    /// The simulated time now.
    pub fn now(&self) -> SimTime {
        SimTime(
            self.cfg.start_ms + (self.step as f64 * self.cfg.physics_dt_s * 1000.0).round() as i64,
        )
    }

    /// Seconds simulated since the start.
    pub fn elapsed_s(&self) -> f64 {
        self.step as f64 * self.cfg.physics_dt_s
    }

    /// Physics steps taken since the start.
    pub fn steps(&self) -> u64 {
        self.step
    }

    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Everything produced since the last call, in the order it happened.
    pub fn drain_outputs(&mut self) -> Vec<SimOutput> {
        std::mem::take(&mut self.outbox)
    }

    // ---- robots ----

    fn robot_index(&self, id: &str) -> Option<usize> {
        self.robots.iter().position(|r| r.id == id)
    }

    fn floor_index(&self, level: i32) -> Result<usize, SimError> {
        self.floors
            .iter()
            .position(|f| f.level == level)
            .ok_or(SimError::UnknownFloor(level))
    }

    /// The ids of the robots, in configuration order.
    pub fn robot_ids(&self) -> impl Iterator<Item = &str> {
        self.robots.iter().map(|r| r.id.as_str())
    }

    /// A velocity command for a robot (its own frame). Refused — and counted — when the robot
    /// is unknown or the command is not finite or absurdly fast; fast but sane commands are
    /// clamped to the robot's limits.
    pub fn set_cmd_vel(&mut self, robot: &str, twist: &Twist) -> Result<(), SimError> {
        let Some(ri) = self.robot_index(robot) else {
            self.refused += 1;
            return Err(SimError::UnknownRobot(robot.to_string()));
        };
        if let Some(detail) = robot::command_problem(twist, &self.cfg.robot) {
            self.refused += 1;
            return Err(SimError::BadCommand {
                robot: robot.to_string(),
                detail,
            });
        }
        let r = &mut self.robots[ri];
        r.cmd = *twist;
        r.cmd_step = self.step;
        Ok(())
    }

    /// How long ago (simulated seconds) the oldest command still driving a robot arrived:
    /// over every robot moving at a command that has not timed out. `None` when no robot is
    /// being driven. A sim running ahead of its real-time controllers shows here first.
    pub fn driving_command_age_s(&self) -> Option<f64> {
        let dt = self.cfg.physics_dt_s;
        self.robots
            .iter()
            .filter(|r| r.body.is_some() && r.cmd != Twist::default())
            .map(|r| self.step.saturating_sub(r.cmd_step))
            .filter(|age| *age <= self.periods.cmd_timeout)
            .map(|age| age as f64 * dt)
            .reduce(f64::max)
    }

    /// The robot's true floor and pose (`None` for an unknown robot).
    pub fn ground_truth(&self, robot: &str) -> Option<(i32, Pose)> {
        let r = &self.robots[self.robot_index(robot)?];
        Some((self.floors[r.floor].level, r.pose))
    }

    /// The robot's odometry pose.
    pub fn odometry_pose(&self, robot: &str) -> Option<Pose> {
        Some(self.robots[self.robot_index(robot)?].odom.pose)
    }

    /// The robot's state of charge, 0..=1.
    pub fn battery(&self, robot: &str) -> Option<Battery> {
        Some(self.robots[self.robot_index(robot)?].battery)
    }

    /// Metres the robot has driven since the start.
    pub fn distance_m(&self, robot: &str) -> Option<f64> {
        Some(self.robots[self.robot_index(robot)?].distance_m)
    }

    /// Whether the robot is inside an elevator car now.
    pub fn is_riding(&self, robot: &str) -> Option<bool> {
        Some(self.robots[self.robot_index(robot)?].ride.is_some())
    }

    /// Where a person is: floor level and position.
    pub fn person_position(&self, id: &str) -> Option<(i32, f64, f64)> {
        let p = self.people.iter().find(|p| p.id == id)?;
        Some((self.floors[p.floor].level, p.walker.x, p.walker.y))
    }

    /// The counters.
    pub fn stats(&self, rtf: f64) -> SimStats {
        SimStats {
            stamp: self.now(),
            step: self.step,
            rtf,
            robots: self.robots.len() as u32,
            people: self.people.len() as u32,
            obstacles: self.obstacles.iter().flatten().count() as u32,
            collisions: self.collisions,
            refused_commands: self.refused,
            waits: 0,
            waited_s: 0.0,
        }
    }

    /// Counts a command refused before it reached the world (e.g. a payload that did not
    /// decode), so the stats tell every refusal.
    pub fn count_refused(&mut self) {
        self.refused += 1;
    }
}

#[cfg(test)]
mod tests;
