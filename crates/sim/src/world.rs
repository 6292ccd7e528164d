//! The world: one rapier pipeline per floor (walls, closed doors, elevator shafts and
//! furniture parts as fixed colliders; robots as dynamic bodies; people as kinematic ones;
//! obstacles placed at runtime), the robots' and people's own state in sets addressed by
//! index, and one [`World::step`] that advances everything by fixed physics steps and queues
//! what the sensors, the battery, the elevators and the contacts produced. No I/O, no clock
//! of its own: time is the number of steps taken.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::math::Vector;
use rapier2d::prelude::{
    CoefficientCombineRule, ColliderBuilder, ColliderHandle, Group, InteractionGroups,
    InteractionTestMode, PhysicsWorld, RigidBodyBuilder,
};
use umr_map::{Building, NavMap, Place, PlannerConfig, Shape};
use umr_msgs::{
    BatteryState, CameraImage, CameraRequest, Collision, ElevatorRide, ObstacleShape, Odometry,
    Pose, Scan, SimCommand, SimStats, SimTime, Twist, WalkPoint,
};

use crate::battery::Battery;
use crate::camera::{self, View};
use crate::config::SimConfig;
use crate::people::{Person, Walk, Walker};

/// A person squeezing past a robot is solid (and seen) again only this far from every robot,
/// rim to rim, metres.
const SQUEEZE_CLEAR_M: f64 = 0.5;
/// A person on a way round a robot passes it this far from its rim...
const DETOUR_PASS_M: f64 = 0.25;
/// ... and is held up again only by a robot it would pass closer than this.
const DETOUR_LATERAL_M: f64 = 0.15;
/// How far from walls and furniture a way round keeps a person's rim.
const DETOUR_WALL_M: f64 = 0.04;
/// How long a person who stepped aside or back stands there at least, letting the robot by...
const DETOUR_WAIT_S: f64 = 3.0;
/// ... and at most, while a robot stays near where they stepped away from.
const DETOUR_YIELD_MAX_S: f64 = 10.0;
/// A standing person steps back from a moving robot passing closer than this (rim to rim).
const BACK_OFF_GAP_M: f64 = 0.25;
/// Asked to let a robot by, people this near its next metres of path step off them...
const MAKE_WAY_AHEAD_M: f64 = 5.0;
/// ... to a spot this far from it, rim to rim (and from the robot)...
const MAKE_WAY_CLEAR_M: f64 = 0.35;
/// ... at most this far from where they stand (searched on a grid this fine), metres...
const MAKE_WAY_REACH_M: f64 = 2.5;
const MAKE_WAY_GRID_M: f64 = 0.1;
/// ... and wait there at least this long, and while a robot is within `MAKE_WAY_NEAR_M` of
/// the spot left, up to `MAKE_WAY_MAX_S` (the robot may first have to back off and look again
/// to see that they went: what stood right in front of it was too near to measure), seconds.
/// Not longer: a robot that stays near without coming by (it went another way, or waits for
/// something else) would hold them, and they could be in its way where they stand aside.
const MAKE_WAY_WAIT_S: f64 = 6.0;
const MAKE_WAY_MAX_S: f64 = 20.0;
const MAKE_WAY_NEAR_M: f64 = 3.0;
/// A robot slower than this stands still (a person may squeeze past it).
const STILL_M_S: f64 = 0.05;
use crate::robot::{self, Odometer, Ride, Robot};
use crate::sensors::{self, Fan, Heights};
use crate::tag::{Kind, Tag};
use crate::SimError;

/// Physics groups: fixed things only need contacts with robots (kinematic people pass
/// through them by construction: they walk planned paths), people with robots.
const G_STATIC: Group = Group::GROUP_1;
const G_ROBOT: Group = Group::GROUP_2;
const G_PERSON: Group = Group::GROUP_3;
/// Parts above every robot's head: seen by sensors, touched by nothing.
const G_PASSIVE: Group = Group::GROUP_4;

/// Rapier's contacts are speculative: the solver stops a body up to its prediction distance
/// (2 cm) short of what it drives into. So a collision begins when a contact this near first
/// needs an impulse (the robot would otherwise have gone in), and lasts while it stays near;
/// passing a wall closely without pushing it is not one.
const NEAR_M: f32 = 0.025;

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
    walks: std::collections::HashMap<(usize, usize, usize), Option<Vec<WalkPoint>>>,
}

fn groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

fn v(x: f64, y: f64) -> Vector {
    Vector::new(x as f32, y as f32)
}

/// A report period in physics steps; fractional, so that 20 Hz on 50 Hz steps is exact on
/// average (a report every 2 or 3 steps), never faster than one report a step.
fn period(rate_hz: f64, dt: f64) -> f64 {
    (1.0 / (rate_hz * dt)).max(1.0)
}

/// Whether a report is due at `step`; if so, moves `next` on by `period`.
fn due(next: &mut f64, period: f64, step: u64) -> bool {
    let now = step as f64;
    if now + 1e-9 < *next {
        return false;
    }
    *next += period;
    if *next <= now {
        *next = now + period;
    }
    true
}

/// A collider for a map shape (segments for walls, boxes, discs, polygon outlines).
fn shape_collider(shape: &Shape) -> ColliderBuilder {
    match shape {
        Shape::Rect(r) => {
            let c = r.center();
            ColliderBuilder::cuboid((r.width() / 2.0) as f32, (r.height() / 2.0) as f32)
                .translation(v(c.x, c.y))
        }
        Shape::Circle { center, radius } => {
            ColliderBuilder::ball(*radius as f32).translation(v(center.x, center.y))
        }
        Shape::Segment { a, b } => ColliderBuilder::segment(v(a.x, a.y), v(b.x, b.y)),
        Shape::Polygon(points) => {
            let pts: Vec<Vector> = points.iter().map(|p| v(p.x, p.y)).collect();
            ColliderBuilder::convex_hull(&pts)
                .filter(|_| is_convex(points))
                .unwrap_or_else(|| {
                    let n = pts.len() as u32;
                    let idx = (0..n).map(|i| [i, (i + 1) % n]).collect();
                    ColliderBuilder::polyline(pts, Some(idx))
                })
        }
    }
}

fn is_convex(points: &[umr_map::Point]) -> bool {
    let n = points.len();
    if n < 3 {
        return false;
    }
    let mut sign = 0.0f64;
    for i in 0..n {
        let (a, b, c) = (points[i], points[(i + 1) % n], points[(i + 2) % n]);
        let cross = (b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x);
        if cross.abs() > 1e-12 {
            if sign != 0.0 && cross.signum() != sign {
                return false;
            }
            sign = cross.signum();
        }
    }
    true
}

/// Puts a robot's body on a floor at `pose`; `index` is its place in the world's robots.
fn robot_body(
    floor: &mut FloorWorld,
    p: &crate::config::RobotParams,
    index: usize,
    pose: Pose,
) -> (rapier2d::prelude::RigidBodyHandle, ColliderHandle) {
    let body = RigidBodyBuilder::dynamic()
        .translation(v(pose.x, pose.y))
        .rotation(pose.theta as f32)
        .can_sleep(false);
    let collider = ColliderBuilder::ball(p.radius_m as f32)
        .mass(p.mass_kg as f32)
        .friction(0.0)
        .friction_combine_rule(CoefficientCombineRule::Min)
        .restitution(0.0)
        .collision_groups(groups(G_ROBOT, G_STATIC | G_ROBOT | G_PERSON))
        .user_data(Tag::new(Kind::Robot, index, 0.0, p.height_m).encode());
    floor.movers += 1;
    floor.phys.insert(body, collider)
}

fn fixed(builder: ColliderBuilder, tag: Tag, blocks_robots: bool) -> ColliderBuilder {
    let g = if blocks_robots {
        groups(G_STATIC, G_ROBOT)
    } else {
        groups(G_PASSIVE, Group::NONE)
    };
    builder.user_data(tag.encode()).collision_groups(g)
}

impl World {
    /// Builds the world of `building` with the robots of `config` at their start locations.
    pub fn new(building: &Building, config: SimConfig) -> Result<World, SimError> {
        config.check().map_err(SimError::Config)?;
        let dt = config.physics_dt_s;
        let robot_h = config.robot.height_m;
        let mut floors = Vec::new();
        for floor in &building.floors {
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
            floors.push(FloorWorld {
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
                    .map(|l| {
                        let p = Pose {
                            x: l.pose.x,
                            y: l.pose.y,
                            theta: l.pose.theta,
                        };
                        (l.name.clone(), p)
                    })
                    .collect(),
                wander: floor
                    .locations
                    .iter()
                    .enumerate()
                    .filter(|(_, l)| l.kind != umr_map::LocationKind::Dock)
                    .map(|(k, _)| k)
                    .collect(),
                movers: 0,
            });
        }
        let levels: Vec<i32> = floors.iter().map(|f| f.level).collect();
        let floor_ix = |level: i32| levels.iter().position(|&l| l == level);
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
                stops.push((
                    fi,
                    Pose {
                        x: lobby.pose.x,
                        y: lobby.pose.y,
                        theta: lobby.pose.theta,
                    },
                ));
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
        let mut docks = Vec::new();
        for d in building.docks() {
            if let Some(fi) = floor_ix(d.floor) {
                docks.push((fi, d.pose.x, d.pose.y));
            }
        }
        let periods = Periods {
            odom: period(config.odometry.rate_hz, dt),
            scan: period(config.depth_camera.rate_hz, dt),
            laser: period(config.laser.rate_hz, dt),
            battery: period(config.battery.rate_hz, dt),
            cmd_timeout: ((config.robot.cmd_timeout_s / dt).round() as u64).max(1),
        };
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
            walks: std::collections::HashMap::new(),
        };
        for (i, spawn) in world.cfg.robots.clone().iter().enumerate() {
            let loc = building
                .location(&spawn.start)
                .ok_or_else(|| SimError::UnknownLocation(spawn.start.clone()))?;
            let fi = floor_ix(loc.floor).ok_or(SimError::UnknownFloor(loc.floor))?;
            let pose = Pose {
                x: loc.pose.x,
                y: loc.pose.y,
                theta: loc.pose.theta,
            };
            // Each robot's noise has its own stream, so adding a robot changes no other's.
            let rng = ChaCha8Rng::seed_from_u64(
                world.cfg.seed ^ 0x9e37_79b9_7f4a_7c15u64.wrapping_mul(i as u64 + 1),
            );
            let body = robot_body(&mut world.floors[fi], &world.cfg.robot, i, pose);
            world.robots.push(Robot {
                id: spawn.id.clone(),
                floor: fi,
                body: Some(body),
                pose,
                velocity: (0.0, 0.0, 0.0),
                cmd: Twist::default(),
                cmd_step: 0,
                odom: Odometer::new(pose, rng),
                battery: Battery::new(&world.cfg.battery),
                distance_m: 0.0,
                touching: Vec::new(),
                ride: None,
                // Stagger the robots' sensors so their ray casts spread over the steps.
                next_odom: 0.0,
                next_scan: (i as f64) % world.periods.scan.ceil(),
                next_laser: (i as f64 + 1.0) % world.periods.laser.ceil(),
                next_battery: 0.0,
            });
        }
        Ok(world)
    }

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

    fn physics_step(&mut self) {
        let dt = self.cfg.physics_dt_s;
        let now_s = self.elapsed_s();
        // 1. Robots: the base controller sets each body's velocity.
        for r in &mut self.robots {
            let Some((bh, _)) = r.body else { continue };
            let stale = self.step.saturating_sub(r.cmd_step) > self.periods.cmd_timeout;
            let cmd = if stale || r.battery.is_empty() {
                Twist::default()
            } else {
                r.cmd
            };
            let body = &mut self.floors[r.floor].phys.bodies[bh];
            let lv = body.linvel();
            let cur = (f64::from(lv.x), f64::from(lv.y), f64::from(body.angvel()));
            let (vx, vy, w) = robot::drive(cur, cmd, r.pose.theta, &self.cfg.robot, dt);
            body.set_linvel(v(vx, vy), true);
            body.set_angvel(w as f32, true);
        }
        // 2. People walk on, unless a robot (standing or coming) is close in front of them;
        //    held up a while, they look for a way round it.
        let yield_gap = self.cfg.people.yield_gap_m;
        let touch = self.cfg.people.radius_m + self.cfg.robot.radius_m;
        let reach = touch + yield_gap;
        for pi in 0..self.people.len() {
            let person = &self.people[pi];
            let w = &person.walker;
            let heading = w.heading(now_s).filter(|_| yield_gap > 0.0);
            // The nearest robot in the way: close ahead; on a way round, only one the person
            // would brush past (the way round passes robots closely by design).
            let in_way = heading.and_then(|(hx, hy)| {
                self.robots
                    .iter()
                    .filter(|r| r.body.is_some() && r.floor == person.floor)
                    .filter_map(|r| {
                        let (dx, dy) = (r.pose.x - w.x, r.pose.y - w.y);
                        let d = dx.hypot(dy);
                        let ahead = d < reach && (dx * hx + dy * hy) > 0.0;
                        let brushed = (dx * hy - dy * hx).abs() < touch + DETOUR_LATERAL_M;
                        (ahead && (w.detour == 0 || brushed)).then_some((d, r))
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(_, r)| {
                        let still = r.velocity.0.hypot(r.velocity.1) < STILL_M_S;
                        (r.pose.x, r.pose.y, still)
                    })
            });
            if let (Some((rx, ry, still)), Some(h)) = (in_way, heading) {
                if w.wants_detour() {
                    let (drop, points, spot) = self.way_round(pi, h, (rx, ry), still);
                    let spot = spot.map(|(x, y)| (x, y, now_s + DETOUR_YIELD_MAX_S));
                    self.people[pi].walker.detour(drop, points, spot);
                }
            }
            // Stepped away to let a robot by: stays while one is near the spot left.
            let w = &self.people[pi].walker;
            if let Some((sx, sy, until)) = w.yield_spot {
                let reach = w.yield_reach_m.unwrap_or(reach);
                let pausing = now_s < w.pause_until_s;
                if pausing
                    && now_s < until
                    && self.robots.iter().any(|r| {
                        r.body.is_some()
                            && r.floor == self.people[pi].floor
                            && (r.pose.x - sx).hypot(r.pose.y - sy) < reach
                    })
                {
                    self.people[pi].walker.pause_until_s = now_s + 2.0 * dt;
                }
            }
            let person = &mut self.people[pi];
            let w = &mut person.walker;
            let (x0, y0) = (w.x, w.y);
            w.advance(
                now_s,
                dt,
                in_way.is_some(),
                in_way.is_some_and(|(_, _, still)| still),
            );
            if (w.x, w.y) == (x0, y0) {
                self.back_off(pi, dt);
            }
            let person = &mut self.people[pi];
            let w = &mut person.walker;
            // Squeezing past a robot, a person steps round it: in this flat world they pass
            // without touching (a kinematic body would shove the robot into the wall). They
            // are past only once well clear of every robot (reappearing right beside a robot
            // that is driving on, which could not see them, would be a collision).
            if now_s < w.squeeze_until_s && w.squeeze_until_s <= now_s + dt {
                let overlapping = self.robots.iter().any(|r| {
                    r.body.is_some()
                        && r.floor == person.floor
                        && (r.pose.x - w.x).hypot(r.pose.y - w.y) < touch + SQUEEZE_CLEAR_M
                });
                if overlapping {
                    w.squeeze_until_s = now_s + dt * 2.0;
                }
            }
            let squeezing = now_s < w.squeeze_until_s;
            let phys = &mut self.floors[person.floor].phys;
            if let Some(co) = phys.colliders.get_mut(person.collider) {
                if co.is_enabled() == squeezing {
                    co.set_enabled(!squeezing);
                }
            }
            let body = &mut phys.bodies[person.body];
            body.set_next_kinematic_translation(v(w.x, w.y));
        }
        // 3. Physics, floor by floor.
        for f in &mut self.floors {
            if f.movers > 0 {
                f.phys.step();
            }
        }
        self.step += 1;
        let step = self.step;
        let stamp = self.now();
        // 4. Robots: true pose, odometry, battery, contacts.
        let mut began = Vec::new();
        for ri in 0..self.robots.len() {
            let r = &mut self.robots[ri];
            let Some((bh, ch)) = r.body else { continue };
            let floor = &self.floors[r.floor];
            let body = &floor.phys.bodies[bh];
            let t = body.translation();
            let new = Pose {
                x: f64::from(t.x),
                y: f64::from(t.y),
                theta: robot::wrap_angle(f64::from(body.rotation().angle())),
            };
            let lv = body.linvel();
            r.velocity = (f64::from(lv.x), f64::from(lv.y), f64::from(body.angvel()));
            let driven = (new.x - r.pose.x).hypot(new.y - r.pose.y);
            r.distance_m += driven;
            r.odom.update(r.pose, new, &self.cfg.odometry);
            r.pose = new;
            let speed = r.velocity.0.hypot(r.velocity.1);
            let on_dock = speed <= self.cfg.battery.dock_speed_m_s
                && self.docks.iter().any(|&(fi, x, y)| {
                    fi == r.floor && (x - new.x).hypot(y - new.y) <= self.cfg.battery.dock_radius_m
                });
            r.battery.step(&self.cfg.battery, dt, driven, on_dock);
            let mut touching = Vec::new();
            for pair in floor.phys.narrow_phase.contact_pairs_with(ch) {
                let Some((_, contact)) = pair.find_deepest_contact() else {
                    continue;
                };
                if !pair.has_any_active_contact() || contact.dist > NEAR_M {
                    continue;
                }
                let other = if pair.collider1 == ch {
                    pair.collider2
                } else {
                    pair.collider1
                };
                let was = r.touching.contains(&other);
                // A contact begins when the solver first has to push; it lasts while near.
                if !was && pair.total_impulse_magnitude() <= 0.0 {
                    continue;
                }
                touching.push(other);
                if !was {
                    let p = floor.phys.colliders[pair.collider1]
                        .position()
                        .transform_point(contact.local_p1);
                    began.push((ri, other, f64::from(p.x), f64::from(p.y)));
                }
            }
            r.touching = touching;
        }
        for (ri, other, x, y) in began {
            let r = &self.robots[ri];
            let floor = &self.floors[r.floor];
            let with = floor
                .phys
                .colliders
                .get(other)
                .and_then(Tag::of)
                .map_or_else(|| "unknown".into(), |tag| self.describe(r.floor, tag));
            self.collisions += 1;
            self.outbox.push(SimOutput::Collision {
                robot: r.id.clone(),
                collision: Collision {
                    stamp,
                    floor: floor.level,
                    x,
                    y,
                    with,
                },
            });
        }
        // 5. Elevator arrivals.
        for ri in 0..self.robots.len() {
            let due = matches!(&self.robots[ri].ride, Some(ride) if ride.arrive_step <= step);
            if due {
                self.arrive(ri);
            }
        }
        // 6. Wanderers that finished a leg get the next one.
        for pi in 0..self.people.len() {
            if matches!(self.people[pi].walk, Walk::Wander { .. })
                && self.people[pi].walker.is_idle(now_s + dt)
            {
                self.next_wander_leg(pi);
            } else if let Walk::Route {
                points,
                looped: true,
            } = &self.people[pi].walk
            {
                if self.people[pi].walker.is_idle(now_s + dt) {
                    let pts = points.clone();
                    self.people[pi].walker.queue.extend(pts);
                }
            }
        }
        // 7. Sensors and reports that are due.
        for ri in 0..self.robots.len() {
            self.sense(ri, step, stamp);
        }
    }

    fn sense(&mut self, ri: usize, step: u64, stamp: SimTime) {
        let periods = self.periods;
        let r = &mut self.robots[ri];
        if due(&mut r.next_battery, periods.battery, step) {
            self.outbox.push(SimOutput::Battery {
                robot: r.id.clone(),
                state: BatteryState {
                    stamp,
                    charge: r.battery.charge,
                    charging: r.battery.charging,
                },
            });
        }
        let Some((bh, _)) = r.body else { return };
        let level = self.floors[r.floor].level;
        if due(&mut r.next_odom, periods.odom, step) {
            let (s, c) = r.pose.theta.sin_cos();
            let (vx, vy, w) = r.velocity;
            // Velocity in the robot's own frame.
            let velocity = Twist {
                vx: c * vx + s * vy,
                vy: -s * vx + c * vy,
                omega: w,
            };
            self.outbox.push(SimOutput::Odometry {
                robot: r.id.clone(),
                odom: Odometry {
                    stamp,
                    floor: level,
                    pose: r.odom.pose,
                    velocity,
                },
            });
            self.outbox.push(SimOutput::GroundTruth {
                robot: r.id.clone(),
                odom: Odometry {
                    stamp,
                    floor: level,
                    pose: r.pose,
                    velocity,
                },
            });
        }
        let query = self.floors[r.floor].phys.query_pipeline();
        if due(&mut r.next_scan, periods.scan, step) {
            let d = &self.cfg.depth_camera;
            let fan = Fan {
                fov_rad: d.fov_deg.to_radians(),
                rays: d.rays,
                range_min_m: d.range_min_m,
                range_max_m: d.range_max_m,
            };
            let heights = Heights::Range(d.band_bottom_m as f32, d.band_top_m as f32);
            let ranges = sensors::scan(
                &query,
                r.pose.x,
                r.pose.y,
                r.pose.theta,
                &fan,
                heights,
                Some(bh),
            );
            self.outbox.push(SimOutput::Scan {
                robot: r.id.clone(),
                scan: scan_msg(stamp, &fan, ranges),
            });
        }
        if self.cfg.laser.enabled && due(&mut r.next_laser, periods.laser, step) {
            let l = &self.cfg.laser;
            let fan = Fan {
                fov_rad: l.fov_deg.to_radians(),
                rays: l.rays,
                range_min_m: l.range_min_m,
                range_max_m: l.range_max_m,
            };
            let ranges = sensors::scan(
                &query,
                r.pose.x,
                r.pose.y,
                r.pose.theta,
                &fan,
                Heights::Plane(l.height_m as f32),
                Some(bh),
            );
            self.outbox.push(SimOutput::Laser {
                robot: r.id.clone(),
                scan: scan_msg(stamp, &fan, ranges),
            });
        }
    }

    // ---- robots ----

    fn robot_index(&self, id: &str) -> Option<usize> {
        self.robots.iter().position(|r| r.id == id)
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

    // ---- elevators ----

    /// Starts an elevator ride, once a person has confirmed it: the robot must stand in the
    /// lobby of `elevator` on its floor, and the elevator must serve `to_floor`. The robot
    /// leaves its floor at once and stands in the lobby of `to_floor` after the ride time
    /// (`ride_s_per_floor` per floor of difference; waiting for the car is the confirming
    /// person's part). Returns when it will arrive. Refusals are counted.
    pub fn ride_elevator(
        &mut self,
        robot: &str,
        elevator: &str,
        to_floor: i32,
    ) -> Result<SimTime, SimError> {
        let result = self.try_ride(robot, elevator, to_floor);
        if result.is_err() {
            self.refused += 1;
        }
        result
    }

    fn try_ride(
        &mut self,
        robot: &str,
        elevator: &str,
        to_floor: i32,
    ) -> Result<SimTime, SimError> {
        const LOBBY_RADIUS_M: f64 = 1.0;
        let ri = self
            .robot_index(robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?;
        let ei = self
            .elevators
            .iter()
            .position(|e| e.name == elevator)
            .ok_or_else(|| SimError::UnknownElevator(elevator.to_string()))?;
        let r = &self.robots[ri];
        let refuse = |detail: String| SimError::ElevatorRefused {
            robot: robot.to_string(),
            detail,
        };
        if r.ride.is_some() {
            return Err(refuse("it is already riding".into()));
        }
        let e = &self.elevators[ei];
        let from_level = self.floors[r.floor].level;
        let Some(&(_, lobby)) = e.stops.iter().find(|(fi, _)| *fi == r.floor) else {
            return Err(refuse(format!(
                "elevator {elevator} does not stop at floor {from_level}"
            )));
        };
        let gap = (lobby.x - r.pose.x).hypot(lobby.y - r.pose.y);
        if gap > LOBBY_RADIUS_M {
            return Err(refuse(format!(
                "it is {gap:.2} m from the lobby of elevator {elevator} (must be within {LOBBY_RADIUS_M} m)"
            )));
        }
        let Some(&(to_fi, _)) = e
            .stops
            .iter()
            .find(|(fi, _)| self.floors[*fi].level == to_floor)
        else {
            return Err(refuse(format!(
                "elevator {elevator} does not stop at floor {to_floor}"
            )));
        };
        if to_fi == r.floor {
            return Err(refuse(format!("it is already on floor {to_floor}")));
        }
        let ride_s = e.ride_s_per_floor * f64::from((to_floor - from_level).abs());
        let steps = ((ride_s / self.cfg.physics_dt_s).round() as u64).max(1);
        self.remove_robot_body(ri);
        self.robots[ri].ride = Some(Ride {
            elevator: ei,
            to_floor: to_fi,
            arrive_step: self.step + steps,
        });
        Ok(SimTime(
            self.now().0 + (steps as f64 * self.cfg.physics_dt_s * 1000.0).round() as i64,
        ))
    }

    fn remove_robot_body(&mut self, ri: usize) {
        let r = &mut self.robots[ri];
        if let Some((bh, _)) = r.body.take() {
            let floor = &mut self.floors[r.floor];
            floor.phys.remove_body(bh);
            floor.movers -= 1;
        }
        r.touching.clear();
        r.velocity = (0.0, 0.0, 0.0);
    }

    fn arrive(&mut self, ri: usize) {
        let Some(ride) = self.robots[ri].ride.take() else {
            return;
        };
        let e = &self.elevators[ride.elevator];
        let Some(&(fi, lobby)) = e.stops.iter().find(|(fi, _)| *fi == ride.to_floor) else {
            return;
        };
        let name = e.name.clone();
        let body = robot_body(&mut self.floors[fi], &self.cfg.robot, ri, lobby);
        let level = self.floors[fi].level;
        let r = &mut self.robots[ri];
        r.body = Some(body);
        r.floor = fi;
        r.pose = lobby;
        r.velocity = (0.0, 0.0, 0.0);
        r.touching.clear();
        // Odometry restarts from the lobby pose: the robot relocalises on the new floor.
        r.odom.pose = lobby;
        r.cmd = Twist::default();
        self.outbox.push(SimOutput::Elevator {
            robot: r.id.clone(),
            ride: ElevatorRide::Arrived {
                elevator: name,
                floor: level,
            },
        });
    }

    // ---- people, obstacles, doors ----

    /// Carries out a scenario command; the reply text says what was done. Refusals are counted.
    pub fn command(&mut self, cmd: &SimCommand) -> Result<String, SimError> {
        let result = self.try_command(cmd);
        if result.is_err() {
            self.refused += 1;
        }
        result
    }

    fn floor_index(&self, level: i32) -> Result<usize, SimError> {
        self.floors
            .iter()
            .position(|f| f.level == level)
            .ok_or(SimError::UnknownFloor(level))
    }

    fn try_command(&mut self, cmd: &SimCommand) -> Result<String, SimError> {
        match cmd {
            SimCommand::PlaceObstacle {
                id,
                floor,
                shape,
                height_m,
            } => {
                let fi = self.floor_index(*floor)?;
                if self.obstacles.iter().flatten().any(|o| &o.id == id) {
                    return Err(SimError::Duplicate(format!("obstacle {id}")));
                }
                check_finite_shape(shape)?;
                let slot = self
                    .obstacles
                    .iter()
                    .position(Option::is_none)
                    .unwrap_or(self.obstacles.len());
                let builder = match *shape {
                    ObstacleShape::Disc { x, y, radius } => {
                        ColliderBuilder::ball(radius as f32).translation(v(x, y))
                    }
                    ObstacleShape::Box {
                        x,
                        y,
                        half_x,
                        half_y,
                        theta,
                    } => ColliderBuilder::cuboid(half_x as f32, half_y as f32)
                        .translation(v(x, y))
                        .rotation(theta as f32),
                };
                let tag = Tag::new(Kind::Obstacle, slot, 0.0, *height_m);
                let blocks = *height_m > 0.0;
                let collider = self.floors[fi]
                    .phys
                    .insert_collider(fixed(builder, tag, blocks), None);
                let o = Some(Obstacle {
                    id: id.clone(),
                    floor: fi,
                    collider,
                });
                if slot == self.obstacles.len() {
                    self.obstacles.push(o);
                } else {
                    self.obstacles[slot] = o;
                }
                Ok(format!("obstacle {id} placed on floor {floor}"))
            }
            SimCommand::RemoveObstacle { id } => {
                let slot = self
                    .obstacles
                    .iter()
                    .position(|o| o.as_ref().is_some_and(|o| &o.id == id))
                    .ok_or_else(|| SimError::UnknownObstacle(id.clone()))?;
                if let Some(o) = self.obstacles[slot].take() {
                    self.floors[o.floor].phys.remove_collider(o.collider);
                }
                Ok(format!("obstacle {id} removed"))
            }
            SimCommand::AddPerson {
                id,
                floor,
                route,
                looped,
                speed_m_s,
            } => {
                let fi = self.floor_index(*floor)?;
                let first = route.first().ok_or_else(|| {
                    SimError::BadScenario("a route needs at least one point".into())
                })?;
                if route
                    .iter()
                    .any(|p| !(p.x.is_finite() && p.y.is_finite() && p.pause_s.is_finite()))
                {
                    return Err(SimError::BadScenario("route points must be finite".into()));
                }
                let speed = speed_m_s.unwrap_or(self.cfg.people.speed_m_s);
                if !(speed.is_finite() && speed > 0.0) {
                    return Err(SimError::BadScenario(format!(
                        "speed must be positive, got {speed}"
                    )));
                }
                let mut walker = Walker::new(first.x, first.y, speed);
                walker.queue.extend(route.iter().copied());
                let walk = Walk::Route {
                    points: route.clone(),
                    looped: *looped,
                };
                self.add_person(id, fi, walker, walk)?;
                Ok(format!(
                    "person {id} walks a route of {} points on floor {floor}",
                    route.len()
                ))
            }
            SimCommand::AddWanderer {
                id,
                floor,
                locations,
            } => {
                let fi = self.floor_index(*floor)?;
                let all = &self.floors[fi].locations;
                let picked: Vec<usize> = if locations.is_empty() {
                    self.floors[fi].wander.clone()
                } else {
                    locations
                        .iter()
                        .map(|name| {
                            all.iter()
                                .position(|(n, _)| n == name)
                                .ok_or_else(|| SimError::UnknownLocation(name.clone()))
                        })
                        .collect::<Result<_, _>>()?
                };
                if picked.len() < 2 {
                    return Err(SimError::BadScenario(format!(
                        "a wanderer needs at least two locations on floor {floor}"
                    )));
                }
                let start = picked[self.rng.random_range(0..picked.len())];
                let p = all[start].1;
                let walker = Walker::new(p.x, p.y, self.cfg.people.speed_m_s);
                let walk = Walk::Wander {
                    locations: picked,
                    at: start,
                };
                self.add_person(id, fi, walker, walk)?;
                Ok(format!("person {id} wanders on floor {floor}"))
            }
            SimCommand::RemovePerson { id } => {
                let pi = self
                    .people
                    .iter()
                    .position(|p| &p.id == id)
                    .ok_or_else(|| SimError::UnknownPerson(id.clone()))?;
                let p = self.people.remove(pi);
                let floor = &mut self.floors[p.floor];
                floor.phys.remove_body(p.body);
                floor.movers -= 1;
                // Tags carry person indices: renumber the ones after the removed person.
                for (i, p) in self.people.iter().enumerate().skip(pi) {
                    let tag = Tag::new(Kind::Person, i, 0.0, self.cfg.people.height_m);
                    if let Some(co) = self.floors[p.floor].phys.colliders.get_mut(p.collider) {
                        co.user_data = tag.encode();
                    }
                }
                Ok(format!("person {id} removed"))
            }
            SimCommand::SetDoor {
                floor,
                door,
                closed,
            } => {
                let fi = self.floor_index(*floor)?;
                let f = &mut self.floors[fi];
                let di = f
                    .doors
                    .iter()
                    .position(|d| &d.name == door)
                    .ok_or_else(|| SimError::UnknownDoor(door.clone()))?;
                let d = &mut f.doors[di];
                match (*closed, d.closed) {
                    (true, None) => {
                        let b = ColliderBuilder::segment(v(d.a.0, d.a.1), v(d.b.0, d.b.1));
                        d.closed = Some(f.phys.insert_collider(
                            fixed(b, Tag::full_height(Kind::Door, di), true),
                            None,
                        ));
                    }
                    (false, Some(h)) => {
                        d.closed = None;
                        f.phys.remove_collider(h);
                    }
                    _ => {}
                }
                Ok(format!(
                    "door {door} on floor {floor} is {}",
                    if *closed { "closed" } else { "open" }
                ))
            }
            SimCommand::SetBattery { robot, charge } => {
                self.set_battery(robot, *charge)?;
                Ok(format!("{robot}'s battery is at {:.0} %", charge * 100.0))
            }
            SimCommand::SetRtf { .. } => Err(SimError::BadScenario(
                "the real-time factor belongs to the sim agent, not the world".into(),
            )),
        }
    }

    fn add_person(
        &mut self,
        id: &str,
        fi: usize,
        walker: Walker,
        walk: Walk,
    ) -> Result<(), SimError> {
        if !umr_msgs::keys::valid_id(id) {
            return Err(SimError::BadScenario(format!(
                "person id {id:?} is not a valid id"
            )));
        }
        if self.people.iter().any(|p| p.id == id) {
            return Err(SimError::Duplicate(format!("person {id}")));
        }
        let pc = &self.cfg.people;
        let body = RigidBodyBuilder::kinematic_position_based().translation(v(walker.x, walker.y));
        let collider = ColliderBuilder::ball(pc.radius_m as f32)
            .collision_groups(groups(G_PERSON, G_ROBOT))
            .user_data(Tag::new(Kind::Person, self.people.len(), 0.0, pc.height_m).encode());
        let floor = &mut self.floors[fi];
        let (body, collider) = floor.phys.insert(body, collider);
        floor.movers += 1;
        self.people.push(Person {
            id: id.to_string(),
            floor: fi,
            body,
            collider,
            walk,
            walker,
        });
        Ok(())
    }

    fn next_wander_leg(&mut self, pi: usize) {
        let Walk::Wander { locations, at } = &self.people[pi].walk else {
            return;
        };
        let (locations, at) = (locations.clone(), *at);
        let fi = self.people[pi].floor;
        let (pmin, pmax) = (self.cfg.people.pause_min_s, self.cfg.people.pause_max_s);
        // A few tries: some locations may be out of a person's reach (inside furniture).
        for _ in 0..4 {
            let target = locations[self.rng.random_range(0..locations.len())];
            if target == at {
                continue;
            }
            let Some(mut points) = self.walk_between(fi, at, target) else {
                continue;
            };
            let pause = if pmax > pmin {
                self.rng.random_range(pmin..pmax)
            } else {
                pmin
            };
            if let Some(last) = points.last_mut() {
                last.pause_s = pause;
            }
            let person = &mut self.people[pi];
            person.walker.queue.extend(points);
            person.walk = Walk::Wander {
                locations,
                at: target,
            };
            return;
        }
        // Nowhere to go from here for now: stand a while and try again.
        let now = self.elapsed_s();
        self.people[pi].walker.pause_until_s = now + pmax.max(1.0);
    }

    /// The planner's map for people, built when first needed.
    fn people_nav(&mut self) -> &NavMap {
        self.nav.get_or_insert_with(|| {
            // People need no fine paths: a coarse grid plans them quickly.
            let cfg = PlannerConfig {
                robot_radius_m: self.cfg.people.radius_m,
                robot_height_m: self.cfg.people.height_m,
                cell_m: 0.2,
                margin_m: 0.2,
                ..PlannerConfig::default()
            };
            NavMap::build(&self.building, &cfg)
        })
    }

    /// A person standing (held up, or pausing) whom a moving robot passes closer than
    /// [`BACK_OFF_GAP_M`] rim to rim steps back from it at walking pace, where the floor lets
    /// them: people do not let a robot brush past them, and a robot that near cannot see them.
    fn back_off(&mut self, pi: usize, dt: f64) {
        let rp = self.cfg.people.radius_m;
        let touch = rp + self.cfg.robot.radius_m;
        let fi = self.people[pi].floor;
        let (px, py) = (self.people[pi].walker.x, self.people[pi].walker.y);
        let near = self
            .robots
            .iter()
            .filter(|r| r.body.is_some() && r.floor == fi)
            .filter(|r| r.velocity.0.hypot(r.velocity.1) >= STILL_M_S)
            .map(|r| ((r.pose.x - px).hypot(r.pose.y - py), r.pose.x, r.pose.y))
            .filter(|(d, _, _)| *d < touch + BACK_OFF_GAP_M && *d > 1e-6)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let Some((d, rx, ry)) = near else {
            return;
        };
        let step = self.cfg.people.speed_m_s * dt;
        let (nx, ny) = (px + (px - rx) / d * step, py + (py - ry) / d * step);
        let others_clear = self.robots.iter().all(|r| {
            r.body.is_none()
                || r.floor != fi
                || (r.pose.x - rx).hypot(r.pose.y - ry) < 1e-6
                || (r.pose.x - nx).hypot(r.pose.y - ny) >= touch + 0.05
        });
        let level = self.floors[fi].level;
        let free = self
            .people_nav()
            .exact_clearance_m(level, umr_map::Point::new(nx, ny))
            >= rp + 0.02;
        if free && others_clear {
            let w = &mut self.people[pi].walker;
            w.x = nx;
            w.y = ny;
        }
    }

    /// A way round the robot at `robot` for person `pi`, walking along the unit `h`: how many
    /// of its own next points to drop (the robot stands on them) and the points to walk
    /// first (instead of what is left of an earlier way round). Passes beside a robot that
    /// stands `still` where there is room (an office corridor has it beside a robot in the
    /// middle); else steps aside, else back, waits there to let the robot by and comes back
    /// to where it left its way; with none of those (a narrow dead end), no points.
    fn way_round(
        &mut self,
        pi: usize,
        h: (f64, f64),
        robot: (f64, f64),
        still: bool,
    ) -> (usize, Vec<WalkPoint>, Option<(f64, f64)>) {
        use umr_map::Point;
        let rp = self.cfg.people.radius_m;
        let touch = rp + self.cfg.robot.radius_m;
        let fi = self.people[pi].floor;
        let level = self.floors[fi].level;
        let r = Point::new(robot.0, robot.1);
        let others: Vec<Point> = self
            .robots
            .iter()
            .filter(|o| o.body.is_some() && o.floor == fi)
            .map(|o| Point::new(o.pose.x, o.pose.y))
            .filter(|o| o.dist(r) > 1e-6)
            .collect();
        self.people_nav();
        let nav = self.nav.as_ref().expect("built above");
        let w = &self.people[pi].walker;
        let p = Point::new(w.x, w.y);
        // Of the person's own points (after an earlier way round, which this one replaces),
        // those the robot stands on are given up, but not a route's last (where the person
        // means to end up).
        let own: Vec<Point> = w
            .queue
            .iter()
            .skip(w.detour)
            .map(|q| Point::new(q.x, q.y))
            .collect();
        let drop = own
            .iter()
            .take(own.len().saturating_sub(1))
            .take_while(|q| q.dist(r) < touch + DETOUR_PASS_M)
            .count();
        let Some(&target) = own.get(drop) else {
            return (0, Vec::new(), None);
        };
        let spot_free = |a: Point| {
            nav.exact_clearance_m(level, a) >= rp + DETOUR_WALL_M
                && others.iter().all(|o| o.dist(a) >= touch + DETOUR_PASS_M)
        };
        let walk_free = |a: Point, b: Point| {
            spot_free(b)
                && nav
                    .nearest_obstacle_to_segment(level, a, b)
                    .is_none_or(|(d, _)| d >= rp + DETOUR_WALL_M)
        };
        let passes = |a: Point, b: Point| {
            umr_map::geometry::segment_distance(r, a, b) >= touch + DETOUR_LATERAL_M + 0.02
        };
        let at = |q: Point, pause_s: f64| WalkPoint {
            x: q.x,
            y: q.y,
            pause_s,
        };
        let n = (-h.1, h.0);
        let (rx, ry) = (r.x - p.x, r.y - p.y);
        let along = rx * h.0 + ry * h.1;
        let lat = rx * n.0 + ry * n.1;
        // The side away from the robot first.
        let sides = if lat >= 0.0 { [-1.0, 1.0] } else { [1.0, -1.0] };
        // 1. Beside it: out to a line clear of it, along that line past it, on to the target
        //    (not past a robot on the move, which could steer into them).
        for s in sides.into_iter().filter(|_| still) {
            let ns = (n.0 * s, n.1 * s);
            let offset = lat * s + touch + DETOUR_PASS_M;
            let a1 = Point::new(p.x + ns.0 * offset, p.y + ns.1 * offset);
            let a2 = Point::new(a1.x + h.0 * (along + touch), a1.y + h.1 * (along + touch));
            if walk_free(p, a1)
                && walk_free(a1, a2)
                && walk_free(a2, target)
                && passes(p, a1)
                && passes(a1, a2)
                && passes(a2, target)
            {
                return (drop, vec![at(a1, 0.0), at(a2, 0.0)], None);
            }
        }
        // 2. Aside, off the line to the robot, and let it by; 3. else back the way the person
        //    came, off that line too where there is room (out of a doorway the robot is
        //    coming through), else straight back.
        let mut spots = Vec::new();
        for s in sides {
            for d in [1.0, touch + DETOUR_PASS_M] {
                spots.push((n.0 * s * d, n.1 * s * d));
            }
        }
        for s in sides {
            spots.push((n.0 * s * 0.9 - h.0 * 1.2, n.1 * s * 0.9 - h.1 * 1.2));
        }
        spots.extend([(-h.0 * 1.5, -h.1 * 1.5), (-h.0 * 1.0, -h.1 * 1.0)]);
        for (dx, dy) in spots {
            let c = Point::new(p.x + dx, p.y + dy);
            if walk_free(p, c) && passes(p, c) {
                return (0, vec![at(c, DETOUR_WAIT_S), at(p, 0.0)], Some((p.x, p.y)));
            }
        }
        (0, Vec::new(), None)
    }

    /// Robot `robot` asks to be let by ([`umr_msgs::ExcuseMe`]): who stands on or beside the
    /// first metres of `path` (map frame, floor `level`), near the robot, steps off it where
    /// the floor lets them — to the nearest spot clear of the way, of walls and of robots,
    /// walked to in a straight line (across the corridor, into a doorway) — waits there while
    /// a robot is near the spot they left, and comes back to go on with what they were doing.
    /// People on the move get round robots by themselves. How many make way.
    pub fn excuse_me(
        &mut self,
        robot: &str,
        level: i32,
        path: &[[f64; 2]],
    ) -> Result<usize, SimError> {
        use umr_map::Point;
        let ri = self
            .robot_index(robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?;
        let fi = self.floor_index(level)?;
        let r = &self.robots[ri];
        if r.body.is_none() || r.floor != fi {
            return Ok(0);
        }
        let me = Point::new(r.pose.x, r.pose.y);
        let mut way: Vec<Point> = vec![me];
        let mut along = 0.0;
        for q in path.iter().map(|q| Point::new(q[0], q[1])) {
            if along > MAKE_WAY_AHEAD_M {
                break;
            }
            along += way[way.len() - 1].dist(q);
            way.push(q);
        }
        let off_way = |c: Point| {
            way.windows(2)
                .map(|w| umr_map::geometry::segment_distance(c, w[0], w[1]))
                .fold(c.dist(me), f64::min)
        };
        let rp = self.cfg.people.radius_m;
        let touch = rp + self.cfg.robot.radius_m;
        let clear = touch + MAKE_WAY_CLEAR_M;
        let now_s = self.elapsed_s();
        let robots: Vec<Point> = self
            .robots
            .iter()
            .filter(|o| o.body.is_some() && o.floor == fi)
            .map(|o| Point::new(o.pose.x, o.pose.y))
            .collect();
        let askees: Vec<usize> = (0..self.people.len())
            .filter(|&pi| {
                let p = &self.people[pi];
                let w = &p.walker;
                let standing = now_s < w.pause_until_s || w.queue.is_empty() || w.waited_s > 0.0;
                let at = Point::new(w.x, w.y);
                p.floor == fi
                    && standing
                    && now_s >= w.squeeze_until_s
                    && at.dist(me) < MAKE_WAY_AHEAD_M + touch
                    && off_way(at) < clear
            })
            .collect();
        if askees.is_empty() {
            return Ok(0);
        }
        self.people_nav();
        let nav = self.nav.as_ref().expect("built above");
        let mut moved = 0;
        let mut taken: Vec<Point> = Vec::new();
        for pi in askees {
            let w = &self.people[pi].walker;
            let p = Point::new(w.x, w.y);
            let free = |c: Point| {
                off_way(c) >= clear
                    && nav.exact_clearance_m(level, c) >= rp + DETOUR_WALL_M
                    && robots
                        .iter()
                        .all(|o| umr_map::geometry::segment_distance(*o, p, c) >= touch + 0.05)
                    && taken.iter().all(|t| t.dist(c) >= 2.0 * rp + 0.1)
                    && nav
                        .nearest_obstacle_to_segment(level, p, c)
                        .is_none_or(|(d, _)| d >= rp + DETOUR_WALL_M)
            };
            let n = (MAKE_WAY_REACH_M / MAKE_WAY_GRID_M).ceil() as i32;
            let mut best: Option<(f64, Point)> = None;
            for i in -n..=n {
                for j in -n..=n {
                    let c = Point::new(
                        p.x + f64::from(i) * MAKE_WAY_GRID_M,
                        p.y + f64::from(j) * MAKE_WAY_GRID_M,
                    );
                    let d = c.dist(p);
                    if d <= MAKE_WAY_REACH_M && best.is_none_or(|(b, _)| d < b) && free(c) {
                        best = Some((d, c));
                    }
                }
            }
            let Some((_, c)) = best else { continue };
            taken.push(c);
            self.people[pi].walker.make_way(
                now_s,
                (c.x, c.y),
                MAKE_WAY_WAIT_S,
                now_s + MAKE_WAY_MAX_S,
                MAKE_WAY_NEAR_M,
            );
            moved += 1;
        }
        Ok(moved)
    }

    /// A walk from one location of a floor to another (indices into its locations), planned
    /// once and remembered: wanderers go back and forth between the same places.
    fn walk_between(&mut self, fi: usize, from: usize, to: usize) -> Option<Vec<WalkPoint>> {
        if let Some(points) = self.walks.get(&(fi, from, to)) {
            return points.clone();
        }
        self.people_nav();
        let nav = self.nav.as_ref().expect("built above");
        let level = self.floors[fi].level;
        let (a, b) = (
            self.floors[fi].locations[from].1,
            self.floors[fi].locations[to].1,
        );
        let points = nav
            .plan(Place::new(level, a.x, a.y), Place::new(level, b.x, b.y))
            .ok()
            .map(|path| {
                let mut points = Vec::new();
                for leg in &path.legs {
                    if let umr_map::Leg::Drive {
                        floor, waypoints, ..
                    } = leg
                    {
                        if *floor == level {
                            points.extend(waypoints.iter().map(|p| WalkPoint {
                                x: p.x,
                                y: p.y,
                                pause_s: 0.0,
                            }));
                        }
                    }
                }
                points
            })
            .filter(|p| !p.is_empty());
        self.walks.insert((fi, from, to), points.clone());
        points
    }

    /// Sets a robot's battery charge (0..=1), e.g. a robot that starts its day low.
    pub fn set_battery(&mut self, robot: &str, charge: f64) -> Result<(), SimError> {
        let r = self
            .robots
            .iter_mut()
            .find(|r| r.id == robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?;
        r.battery.charge = charge.clamp(0.0, 1.0);
        Ok(())
    }

    /// Gives a robot a worn battery holding `capacity` (0.01..=1) of a new one's charge: as a
    /// fraction of its charge it drains and charges 1/capacity times as fast.
    pub fn set_battery_capacity(&mut self, robot: &str, capacity: f64) -> Result<(), SimError> {
        umr_config::check_battery_capacity(capacity)
            .map_err(|e| SimError::Config(format!("robot {robot}: {e}")))?;
        let r = self
            .robots
            .iter_mut()
            .find(|r| r.id == robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?;
        r.battery.capacity = capacity;
        Ok(())
    }

    /// Where a person is: floor level and position.
    pub fn person_position(&self, id: &str) -> Option<(i32, f64, f64)> {
        let p = self.people.iter().find(|p| p.id == id)?;
        Some((self.floors[p.floor].level, p.walker.x, p.walker.y))
    }

    // ---- the camera ----

    /// A camera picture from the robot, as the request asks (pan, tilt, size, PNG or JPEG).
    pub fn camera_image(&self, robot: &str, req: &CameraRequest) -> Result<CameraImage, SimError> {
        use base64::Engine as _;
        let r = &self.robots[self
            .robot_index(robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?];
        let bad = |detail: String| SimError::BadCommand {
            robot: robot.to_string(),
            detail,
        };
        umr_msgs::Validate::validate(req).map_err(bad)?;
        let c = &self.cfg.camera;
        let view = View {
            x: r.pose.x,
            y: r.pose.y,
            z_m: c.height_m,
            yaw: r.pose.theta + req.pan,
            tilt: req.tilt.clamp(-1.2, 1.2),
            hfov_rad: c.hfov_deg.to_radians(),
            vfov_rad: c.vfov_deg.to_radians(),
            width: req.width.unwrap_or(c.width),
            height: req.height.unwrap_or(c.height),
            range_m: c.range_m,
            ceiling_m: c.ceiling_m,
        };
        let query = self.floors[r.floor].phys.query_pipeline();
        let image = camera::render(&query, &view, r.body.map(|(b, _)| b));
        let format = req.format.clone().unwrap_or_else(|| "png".into());
        let bytes = match format.as_str() {
            "jpeg" => image.to_jpeg(c.jpeg_quality),
            _ => image.to_png(),
        }
        .map_err(|e| bad(e.to_string()))?;
        Ok(CameraImage {
            stamp: self.now(),
            format,
            width: image.width,
            height: image.height,
            data_base64: base64::engine::general_purpose::STANDARD.encode(bytes),
        })
    }
}

fn check_finite_shape(shape: &ObstacleShape) -> Result<(), SimError> {
    umr_msgs::Validate::validate(shape).map_err(SimError::BadScenario)
}

fn scan_msg(stamp: SimTime, fan: &Fan, ranges: Vec<Option<f32>>) -> Scan {
    Scan {
        stamp,
        angle_min: fan.angle_min(),
        angle_step: fan.angle_step(),
        range_min_m: fan.range_min_m,
        range_max_m: fan.range_max_m,
        ranges,
    }
}

impl World {
    /// What a collision was with, as the event names it.
    fn describe(&self, fi: usize, tag: Tag) -> String {
        let floor = &self.floors[fi];
        let i = tag.index as usize;
        match tag.kind {
            Kind::Wall => "wall".into(),
            Kind::Door => floor
                .doors
                .get(i)
                .map_or_else(|| "door".into(), |d| format!("door:{}", d.name)),
            Kind::Furniture => floor
                .furniture
                .get(i)
                .cloned()
                .unwrap_or_else(|| "furniture".into()),
            Kind::Shaft => self
                .elevators
                .get(i)
                .map_or_else(|| "elevator".into(), |e| format!("elevator:{}", e.name)),
            Kind::Obstacle => self
                .obstacles
                .get(i)
                .and_then(Option::as_ref)
                .map_or_else(|| "obstacle".into(), |o| format!("obstacle:{}", o.id)),
            Kind::Person => self
                .people
                .get(i)
                .map_or_else(|| "person".into(), |p| format!("person:{}", p.id)),
            Kind::Robot => self
                .robots
                .get(i)
                .map_or_else(|| "robot".into(), |r| format!("robot:{}", r.id)),
        }
    }
}

#[cfg(test)]
#[path = "world_tests.rs"]
mod tests;
