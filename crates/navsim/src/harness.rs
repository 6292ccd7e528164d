//! The sim in the loop, in process and faster than real time: a [`umr_sim::World`] and one
//! robot's [`NavCore`], wired directly (no bus) in lockstep. The core sees only what the sim
//! publishes on the bus — odometry and scans — and the harness alone reads the ground truth,
//! to score the run: collisions, the true clearance kept, localization error, control time.
//! Used by the sim tests and by `umr nav bench`.

use std::sync::Arc;
use std::time::Instant;

use umr_agent::{Core, Input, Output, Outputs};
use umr_map::{Building, Point, Shape};
use umr_msgs::{
    encode, keys, CmdVel, Localization, NavCommand, NavState, NavStatus, NavTarget, ObstacleShape,
    SimCommand, SimTime, TeleopDrive, Twist,
};
use umr_sim::{SimConfig, SimError, SimOutput, World};

use umr_navigation::{NavConfig, NavCore, Site};

/// Scores of a run so far.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Score {
    pub collisions: u64,
    /// What was hit, first of each.
    pub hit: Vec<String>,
    /// Every collision: sim seconds, contact point (map frame), what was hit.
    pub hit_at: Vec<(f64, f64, f64, String)>,
    /// Smallest true distance from the robot's rim to anything (map obstacles at its height,
    /// placed obstacles, people), metres.
    pub min_clearance_m: f64,
    /// Where the robot was then, and what was nearest ("map", "obstacle", "person").
    pub min_clearance_at: (f64, f64, &'static str),
    /// Localization error against ground truth, at every control step.
    pub loc_errors_m: Vec<f64>,
    /// Wall time of each control step (the core handling one scan), milliseconds.
    pub control_ms: Vec<f64>,
    /// CPU time of the same steps (this thread only), milliseconds.
    pub control_cpu_ms: Vec<f64>,
    /// Where and when the largest localization error was: (seconds, x, y) of the truth.
    pub loc_error_max_at: (f64, f64, f64),
    /// Every status the core published.
    pub statuses: Vec<NavStatus>,
    pub replans: u64,
    /// The robot's true position at each control step: (seconds since start, x, y).
    pub trail: Vec<(f64, f64, f64)>,
    /// The core's log lines, with the simulated second they were written.
    pub logs: Vec<(f64, String)>,
    /// Each time the robot asked to be let by: when, and how many people made way.
    pub excuses: Vec<(f64, usize)>,
}

impl Score {
    pub fn loc_error_mean_m(&self) -> f64 {
        if self.loc_errors_m.is_empty() {
            return 0.0;
        }
        self.loc_errors_m.iter().sum::<f64>() / self.loc_errors_m.len() as f64
    }
    pub fn loc_error_max_m(&self) -> f64 {
        self.loc_errors_m.iter().cloned().fold(0.0, f64::max)
    }
    /// The `q` quantile (0..=1) of the control time (wall clock), milliseconds.
    pub fn control_quantile_ms(&self, q: f64) -> f64 {
        quantile(&self.control_ms, q)
    }
    /// The `q` quantile (0..=1) of the control step's CPU time, milliseconds.
    pub fn control_cpu_quantile_ms(&self, q: f64) -> f64 {
        quantile(&self.control_cpu_ms, q)
    }
}

fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// CPU time this thread has used, nanoseconds.
fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec we pass; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0;
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

impl Score {}

/// How late the bus and a loaded machine make the loop, in simulated seconds: what the sim
/// publishes reaches navigation `sense_s` late, a command reaches the base `act_s` late, and
/// every `stall_every_s` navigation gets nothing for `stall_s` (its process was not run; what
/// came meanwhile arrives at once after). All zero (the default) is the lockstep loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Delays {
    pub sense_s: f64,
    pub act_s: f64,
    pub stall_every_s: f64,
    pub stall_s: f64,
}

impl Delays {
    /// Whether navigation is stalled at `t` (seconds since the trial began).
    fn stalled(&self, t: f64) -> bool {
        self.stall_every_s > 0.0 && self.stall_s > 0.0 && t % self.stall_every_s < self.stall_s
    }
}

/// A placed obstacle the harness knows the shape of (for the true clearance).
struct Placed {
    floor: i32,
    shape: Shape,
}

/// One robot driven by navigation in the sim.
pub struct Trial {
    pub world: World,
    pub core: NavCore,
    pub robot: String,
    /// The planner's view of the *simulated* building (may differ from navigation's map,
    /// e.g. a table the map does not have), for the true clearance.
    truth: Arc<Site>,
    placed: Vec<Placed>,
    placed_ids: Vec<String>,
    people: Vec<String>,
    radius_m: f64,
    pub score: Score,
    out: Outputs,
    delays: Delays,
    /// What the sim published that navigation has not had yet: when it is due, key, payload,
    /// whether the handling is timed.
    inbox: std::collections::VecDeque<(SimTime, String, Vec<u8>, bool)>,
    /// Commands on their way to the base, with when they arrive.
    commands: std::collections::VecDeque<(SimTime, Twist)>,
}

/// How a goal ended in [`Trial::drive_to`].
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    /// The final status (Arrived, Blocked, Refused, Cancelled).
    Status(NavState),
    /// No final status within the time limit.
    TimedOut,
}

impl Trial {
    /// The sim of `sim_building` with one robot `robot` at location `start`, driven by a core
    /// navigating on `nav_site` (usually built from the same building).
    pub fn new(
        sim_building: &Building,
        nav_site: Arc<Site>,
        mut sim_cfg: SimConfig,
        nav_cfg: NavConfig,
        robot: &str,
        start: &str,
    ) -> Result<Trial, SimError> {
        sim_cfg.robots = vec![umr_sim::config::RobotSpawn {
            id: robot.to_string(),
            start: start.to_string(),
        }];
        let world = World::new(sim_building, sim_cfg)?;
        let truth = if std::ptr::eq(&nav_site.building, sim_building)
            || nav_site.building == *sim_building
        {
            nav_site.clone()
        } else {
            Arc::new(Site::build(
                sim_building.clone(),
                nav_site.nav.config(),
                &nav_cfg,
            ))
        };
        let radius_m = world.config().robot.radius_m;
        let mut core = NavCore::new(robot, nav_site, nav_cfg);
        let mut out = Outputs::new();
        core.handle(world.now(), Input::Start, &mut out);
        let mut t = Trial {
            world,
            core,
            robot: robot.to_string(),
            truth,
            placed: Vec::new(),
            placed_ids: Vec::new(),
            people: Vec::new(),
            radius_m,
            score: Score {
                min_clearance_m: f64::INFINITY,
                ..Score::default()
            },
            out,
            delays: Delays::default(),
            inbox: Default::default(),
            commands: Default::default(),
        };
        // Let odometry and the first scans arrive, as a robot that was switched on does.
        t.run_for(0.5);
        Ok(t)
    }

    /// Makes the loop late from now on (see [`Delays`]).
    pub fn set_delays(&mut self, delays: Delays) {
        self.delays = delays;
    }

    /// Places a box obstacle (a trolley) in the sim; navigation's map does not have it.
    pub fn place_box(
        &mut self,
        id: &str,
        floor: i32,
        min: (f64, f64),
        max: (f64, f64),
    ) -> Result<(), SimError> {
        let (cx, cy) = ((min.0 + max.0) / 2.0, (min.1 + max.1) / 2.0);
        self.world.command(&SimCommand::PlaceObstacle {
            id: id.to_string(),
            floor,
            shape: ObstacleShape::Box {
                x: cx,
                y: cy,
                half_x: (max.0 - min.0) / 2.0,
                half_y: (max.1 - min.1) / 2.0,
                theta: 0.0,
            },
            height_m: 1.0,
        })?;
        self.placed_ids.push(id.to_string());
        self.placed.push(Placed {
            floor,
            shape: Shape::Rect(umr_map::Rect::from_corners(
                Point::new(min.0, min.1),
                Point::new(max.0, max.1),
            )),
        });
        Ok(())
    }

    /// Takes a placed obstacle away again.
    pub fn remove(&mut self, id: &str) -> Result<(), SimError> {
        self.world
            .command(&SimCommand::RemoveObstacle { id: id.to_string() })?;
        if let Some(k) = self.placed_ids.iter().position(|p| p == id) {
            self.placed_ids.remove(k);
            self.placed.remove(k);
        }
        Ok(())
    }

    /// Adds a person walking `route` (looped) in the sim.
    pub fn add_walker(
        &mut self,
        id: &str,
        floor: i32,
        route: &[(f64, f64)],
    ) -> Result<(), SimError> {
        self.world.command(&SimCommand::AddPerson {
            id: id.to_string(),
            floor,
            route: route
                .iter()
                .map(|&(x, y)| umr_msgs::WalkPoint { x, y, pause_s: 0.0 })
                .collect(),
            looped: true,
            speed_m_s: Some(1.0),
        })?;
        self.people.push(id.to_string());
        Ok(())
    }

    /// Adds a person standing at `at` on `floor` for `secs` in the sim.
    pub fn add_stander(
        &mut self,
        id: &str,
        floor: i32,
        at: (f64, f64),
        secs: f64,
    ) -> Result<(), SimError> {
        self.world.command(&SimCommand::AddPerson {
            id: id.to_string(),
            floor,
            route: vec![umr_msgs::WalkPoint {
                x: at.0,
                y: at.1,
                pause_s: secs,
            }],
            looped: false,
            speed_m_s: Some(1.0),
        })?;
        self.people.push(id.to_string());
        Ok(())
    }

    /// Adds a person wandering between the locations of `floor` in the sim.
    pub fn add_wanderer(&mut self, id: &str, floor: i32) -> Result<(), SimError> {
        self.world.command(&SimCommand::AddWanderer {
            id: id.to_string(),
            floor,
            locations: Vec::new(),
        })?;
        self.people.push(id.to_string());
        Ok(())
    }

    fn feed(&mut self, key: String, payload: Vec<u8>, timed: bool) {
        let now = self.world.now();
        let t0 = Instant::now();
        let c0 = thread_cpu_ns();
        self.core
            .handle(now, Input::Message { key, payload }, &mut self.out);
        if timed {
            let cpu_ns = thread_cpu_ns().saturating_sub(c0);
            self.score.control_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            self.score.control_cpu_ms.push(cpu_ns as f64 / 1e6);
        }
        self.apply_outputs();
    }

    fn apply_outputs(&mut self) {
        let cmd_key = keys::robot_cmd_vel(&self.robot);
        let status_key = keys::robot_nav_status(&self.robot);
        let loc_key = keys::robot_localization(&self.robot);
        let excuse_key = keys::robot_nav_excuse(&self.robot);
        for o in self.out.take() {
            let (key, payload) = match o {
                Output::Publish { key, payload, .. } => (key, payload),
                Output::Log { text, .. } => {
                    self.score.logs.push((self.world.elapsed_s(), text));
                    continue;
                }
                _ => continue,
            };
            if key == cmd_key {
                if let Ok(c) = serde_json::from_slice::<CmdVel>(&payload) {
                    // Applied before the next physics step (`tick`), `act_s` late.
                    let due = self.world.now().plus_secs(self.delays.act_s);
                    self.commands.push_back((due, c.twist));
                }
            } else if key == status_key {
                if let Ok(s) = serde_json::from_slice::<NavStatus>(&payload) {
                    self.score.statuses.push(s);
                }
            } else if key == excuse_key {
                // The people around hear it (the sim agent's part).
                if let Ok(e) = serde_json::from_slice::<umr_msgs::ExcuseMe>(&payload) {
                    let made_way = self
                        .world
                        .excuse_me(&self.robot, e.floor, &e.path)
                        .unwrap_or(0);
                    self.score.excuses.push((self.world.elapsed_s(), made_way));
                }
            } else if key == loc_key {
                if let Ok(l) = serde_json::from_slice::<Localization>(&payload) {
                    if let Some((floor, truth)) = self.world.ground_truth(&self.robot) {
                        if floor == l.floor {
                            let e = (l.pose.x - truth.x).hypot(l.pose.y - truth.y);
                            if e > self.score.loc_error_max_m() {
                                self.score.loc_error_max_at =
                                    (self.world.elapsed_s(), truth.x, truth.y);
                            }
                            self.score.loc_errors_m.push(e);
                        }
                    }
                }
            }
        }
    }

    /// Sends a goal to the core.
    pub fn send_goal(&mut self, goal_id: u64, target: NavTarget, max_speed: Option<f64>) {
        self.send(NavCommand::Go {
            goal_id,
            target,
            max_speed,
            cleared: false,
        });
    }

    /// Sends a goal or a cancel to the core.
    pub fn send(&mut self, cmd: NavCommand) {
        let key = keys::robot_nav_goal(&self.robot);
        self.feed(key, encode(&cmd), false);
    }

    /// Sends a telepresence drive command to the core (as the behaviour planner forwards it).
    pub fn teleop(&mut self, twist: Twist, hold_s: f64) {
        let key = keys::robot_nav_teleop(&self.robot);
        let payload = encode(&TeleopDrive {
            stamp: self.world.now(),
            twist,
            hold_s,
        });
        self.feed(key, payload, false);
    }

    /// Runs the world for `seconds` of simulated time, feeding the core.
    pub fn run_for(&mut self, seconds: f64) {
        let end = self.world.now().plus_secs(seconds);
        while self.world.now() < end {
            self.tick();
        }
    }

    /// One physics step and whatever it produced.
    fn tick(&mut self) {
        let dt = self.world.config().physics_dt_s;
        let now = self.world.now();
        while let Some((_, twist)) = self.commands.pop_front_if(|(at, _)| *at <= now) {
            // A refused command is counted by the sim; the test sees it in stats.
            let _ = self.world.set_cmd_vel(&self.robot, &twist);
        }
        self.world.step(dt);
        let odom_key = keys::robot_odom(&self.robot);
        let scan_key = keys::robot_scan(&self.robot);
        let laser_key = keys::robot_laser(&self.robot);
        let due = self.world.now().plus_secs(self.delays.sense_s);
        for o in self.world.drain_outputs() {
            let sensed = match o {
                SimOutput::Odometry { robot, odom } if robot == self.robot => {
                    Some((odom_key.clone(), encode(&odom), false))
                }
                SimOutput::Scan { robot, scan } if robot == self.robot => {
                    self.measure_clearance();
                    Some((scan_key.clone(), encode(&scan), true))
                }
                SimOutput::Laser { robot, scan } if robot == self.robot => {
                    Some((laser_key.clone(), encode(&scan), true))
                }
                SimOutput::Collision { robot, collision } if robot == self.robot => {
                    self.score.collisions += 1;
                    self.score.hit_at.push((
                        self.world.elapsed_s(),
                        collision.x,
                        collision.y,
                        collision.with.clone(),
                    ));
                    if !self.score.hit.contains(&collision.with) {
                        self.score.hit.push(collision.with);
                    }
                    None
                }
                _ => None,
            };
            if let Some((key, payload, timed)) = sensed {
                self.inbox.push_back((due, key, payload, timed));
            }
        }
        if !self.delays.stalled(self.world.elapsed_s()) {
            let now = self.world.now();
            while let Some((_, key, payload, timed)) =
                self.inbox.pop_front_if(|(at, ..)| *at <= now)
            {
                self.feed(key, payload, timed);
            }
        }
        self.score.replans = self.core.last_step().replans;
    }

    /// The true distance from the robot's rim to the nearest thing, now.
    fn measure_clearance(&mut self) {
        let Some((floor, p)) = self.world.ground_truth(&self.robot) else {
            return;
        };
        let at = Point::new(p.x, p.y);
        let mut d = self.truth.nav.exact_clearance_m(floor, at);
        let mut what = "map";
        for o in self.placed.iter().filter(|o| o.floor == floor) {
            if o.shape.distance(at) < d {
                d = o.shape.distance(at);
                what = "obstacle";
            }
        }
        let person_r = self.world.config().people.radius_m;
        for id in &self.people {
            if let Some((f, x, y)) = self.world.person_position(id) {
                if f == floor && (x - p.x).hypot(y - p.y) - person_r < d {
                    d = (x - p.x).hypot(y - p.y) - person_r;
                    what = "person";
                }
            }
        }
        self.score.trail.push((self.world.elapsed_s(), p.x, p.y));
        let gap = d - self.radius_m;
        if gap < self.score.min_clearance_m {
            self.score.min_clearance_m = gap;
            self.score.min_clearance_at = (p.x, p.y, what);
        }
    }

    /// Sends goal `goal_id` and runs until it ends or `limit_s` of simulated time passed.
    pub fn drive_to(&mut self, goal_id: u64, target: NavTarget, limit_s: f64) -> Ending {
        let from = self.score.statuses.len();
        self.send_goal(goal_id, target, None);
        self.wait_for(goal_id, from, limit_s)
    }

    /// Runs until goal `goal_id` ends (a status after the first `from` recorded ones) or
    /// `limit_s` of simulated time passed.
    pub fn wait_for(&mut self, goal_id: u64, from: usize, limit_s: f64) -> Ending {
        let end = self.world.now().plus_secs(limit_s);
        loop {
            if let Some(s) = self.score.statuses[from..]
                .iter()
                .find(|s| s.goal_id == goal_id && !matches!(s.state, NavState::Progress { .. }))
            {
                return Ending::Status(s.state.clone());
            }
            if self.world.now() >= end {
                return Ending::TimedOut;
            }
            self.tick();
        }
    }

    /// The robot's true floor and position.
    pub fn truth(&self) -> (i32, Point) {
        let (f, p) = self
            .world
            .ground_truth(&self.robot)
            .expect("the trial's robot exists");
        (f, Point::new(p.x, p.y))
    }

    pub fn now(&self) -> SimTime {
        self.world.now()
    }
}
