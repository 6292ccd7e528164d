//! The sim agent: the [`World`] on the bus. [`SimAgent`] is its core — bus samples and
//! queries in, publications and replies out, time given to it — and [`run_agent`] the thin
//! runtime that owns the clock: it steps the world at the configured real-time factor and
//! publishes `umr/clock`.
//!
//! On the bus (keys from `umr_msgs::keys`):
//! - subscribes to every robot's `cmd_vel` ([`CmdVel`]) and `elevator` ([`ElevatorRide`]
//!   `request`s; the sim answers `arrived` on the same key), and `nav/excuse` ([`ExcuseMe`]:
//!   people in the robot's way make way);
//! - publishes `umr/clock`, and per robot `odom`, `ground_truth`, `scan`, `laser` (if enabled),
//!   `collision`, `battery`; `umr/sim/stats` once a simulated second;
//! - answers `get`s on `umr/sim/control` ([`SimCommand`] → [`SimReply`]) and on each robot's
//!   `camera` ([`CameraRequest`] → [`CameraImage`], or a [`SimReply`] error).

use std::future::Future;
use std::time::{Duration, Instant};

use tracing::{info, warn};
use umr_bus::{CongestionControl, Session};
use umr_msgs::{
    decode, encode, keys, CameraRequest, ClockTick, CmdVel, ElevatorRide, ExcuseMe, SimCommand,
    SimReply, SimStats,
};

use crate::{SimError, SimOutput, World};

/// A message the agent sends.
#[derive(Debug, Clone, PartialEq)]
pub struct Publication {
    pub key: String,
    pub payload: Vec<u8>,
    /// Commands and events must arrive; sensor streams may drop the oldest.
    pub reliable: bool,
}

/// The sim agent's core.
pub struct SimAgent {
    world: World,
    rtf: f64,
    next_stats_s: f64,
    waits: u64,
    waited_s: f64,
}

/// Keys the agent subscribes to.
pub fn subscriptions() -> [String; 3] {
    [
        keys::robot_cmd_vel(keys::ANY_ROBOT),
        keys::robot_elevator(keys::ANY_ROBOT),
        keys::robot_nav_excuse(keys::ANY_ROBOT),
    ]
}

/// Keys the agent answers `get`s on.
pub fn queryables() -> [String; 2] {
    [
        keys::SIM_CONTROL.to_string(),
        keys::robot_camera(keys::ANY_ROBOT),
    ]
}

impl SimAgent {
    pub fn new(world: World) -> Self {
        let rtf = world.config().rtf;
        Self {
            world,
            rtf,
            next_stats_s: 0.0,
            waits: 0,
            waited_s: 0.0,
        }
    }

    /// The clock as it stands while the sim waits: the time now at a real-time factor of 0,
    /// so that the agents following it do not run their time on past the sim's.
    pub fn standing_clock(&self) -> Publication {
        self.clock(0.0)
    }

    /// `umr/clock` now, announcing real-time factor `rtf`.
    fn clock(&self, rtf: f64) -> Publication {
        Publication {
            key: keys::CLOCK.to_string(),
            payload: encode(&ClockTick {
                now: self.world.now(),
                rtf,
                step: self.world.steps(),
            }),
            reliable: false,
        }
    }

    /// How much simulated time the next batch of physics steps covers, `wall_s` of wall time
    /// after the last batch; or `None`: wait, and ask again soon. `waited_s` is how long (wall)
    /// this batch has been waited for already.
    ///
    /// A batch covers the wall time since the last one at the real-time factor, but at most
    /// [`MAX_CHUNK_S`], and never takes a robot past `control_wait_s` on one velocity
    /// command. A robot driving at a command that old makes the sim wait for its controller,
    /// up to [`MAX_WAIT_S`] of wall time (a controller that is gone is not waited for: the
    /// base's command timeout stops the robot).
    pub fn pace(&mut self, wall_s: f64, waited_s: f64) -> Option<f64> {
        let mut dt = if self.rtf > 0.0 {
            (wall_s * self.rtf).min(MAX_CHUNK_S)
        } else {
            FAST_CHUNK_S
        };
        let budget = self.world.config().control_wait_s;
        if budget > 0.0 && waited_s < MAX_WAIT_S {
            if let Some(age) = self.world.driving_command_age_s() {
                let left = budget - age;
                if left < self.world.config().physics_dt_s - 1e-9 {
                    return None;
                }
                dt = dt.min(left);
            }
        }
        if waited_s > 0.0 {
            self.waits += 1;
            self.waited_s += waited_s;
        }
        Some(dt)
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The real-time factor the runtime should run at (0 = as fast as possible).
    pub fn rtf(&self) -> f64 {
        self.rtf
    }

    /// A sample on one of [`subscriptions`]. Bad ones are refused, counted and logged.
    pub fn on_sample(&mut self, key: &str, payload: &[u8]) {
        if let Err(e) = self.apply_sample(key, payload) {
            warn!("sim: refused a message on {key}: {e}");
        }
    }

    fn apply_sample(&mut self, key: &str, payload: &[u8]) -> Result<(), String> {
        let Some(robot) = keys::robot_id_of(key) else {
            self.world.count_refused();
            return Err("not a robot key".into());
        };
        if key == keys::robot_cmd_vel(robot) {
            let cmd: CmdVel = decode(key, payload).map_err(|e| {
                self.world.count_refused();
                e.to_string()
            })?;
            return self
                .world
                .set_cmd_vel(robot, &cmd.twist)
                .map_err(|e| e.to_string());
        }
        if key == keys::robot_elevator(robot) {
            let ride: ElevatorRide = decode(key, payload).map_err(|e| {
                self.world.count_refused();
                e.to_string()
            })?;
            // `arrived` is the sim's own answer, echoed back to it.
            if let ElevatorRide::Request {
                elevator,
                from_floor,
                to_floor,
            } = ride
            {
                if let Some((floor, _)) = self.world.ground_truth(robot) {
                    if floor != from_floor {
                        self.world.count_refused();
                        return Err(format!(
                            "ride from floor {from_floor} asked, but {robot} is on floor {floor}"
                        ));
                    }
                }
                let at = self
                    .world
                    .ride_elevator(robot, &elevator, to_floor)
                    .map_err(|e| e.to_string())?;
                info!(
                    "sim: {robot} rides elevator {elevator} to floor {to_floor}, arriving at {}",
                    at.0
                );
            }
            return Ok(());
        }
        if key == keys::robot_nav_excuse(robot) {
            let ask: ExcuseMe = decode(key, payload).map_err(|e| {
                self.world.count_refused();
                e.to_string()
            })?;
            let n = self
                .world
                .excuse_me(robot, ask.floor, &ask.path)
                .map_err(|e| e.to_string())?;
            if n > 0 {
                info!("sim: {n} person(s) make way for {robot}");
            }
            return Ok(());
        }
        self.world.count_refused();
        Err("not a key the sim listens to".into())
    }

    /// A `get` on one of [`queryables`]: the reply payload, `Ok` for a normal reply and `Err`
    /// for an error reply (a [`SimReply`] saying why).
    pub fn on_query(&mut self, key: &str, payload: &[u8]) -> Result<Vec<u8>, Vec<u8>> {
        let refuse = |detail: String| encode(&SimReply { ok: false, detail });
        if key == keys::SIM_CONTROL {
            let cmd: SimCommand = decode(key, payload).map_err(|e| {
                self.world.count_refused();
                refuse(e.to_string())
            })?;
            if let SimCommand::SetRtf { rtf } = cmd {
                self.rtf = rtf;
                return Ok(encode(&SimReply {
                    ok: true,
                    detail: format!("real-time factor set to {rtf}"),
                }));
            }
            return match self.world.command(&cmd) {
                Ok(detail) => Ok(encode(&SimReply { ok: true, detail })),
                Err(e) => Err(refuse(e.to_string())),
            };
        }
        if let Some(robot) = keys::robot_id_of(key).filter(|r| key == keys::robot_camera(r)) {
            // An empty body asks for the default picture.
            let req: CameraRequest = if payload.is_empty() {
                CameraRequest::default()
            } else {
                decode(key, payload).map_err(|e| {
                    self.world.count_refused();
                    refuse(e.to_string())
                })?
            };
            return match self.world.camera_image(robot, &req) {
                Ok(img) => Ok(encode(&img)),
                Err(e) => {
                    if matches!(e, SimError::UnknownRobot(_) | SimError::BadCommand { .. }) {
                        self.world.count_refused();
                    }
                    Err(refuse(e.to_string()))
                }
            };
        }
        self.world.count_refused();
        Err(refuse(format!("the sim answers no queries on {key}")))
    }

    /// Advances the world by `dt_s` simulated seconds; appends what to publish (the sensors'
    /// and events' messages, then the clock; the stats once a simulated second). `achieved_rtf`
    /// is what the runtime measured, for the stats.
    pub fn advance(&mut self, dt_s: f64, achieved_rtf: f64, out: &mut Vec<Publication>) {
        self.world.step(dt_s);
        for o in self.world.drain_outputs() {
            out.push(publication(o));
        }
        out.push(self.clock(self.rtf));
        if self.world.elapsed_s() >= self.next_stats_s {
            self.next_stats_s = self.world.elapsed_s() + 1.0;
            out.push(Publication {
                key: keys::SIM_STATS.to_string(),
                payload: encode(&SimStats {
                    waits: self.waits,
                    waited_s: self.waited_s,
                    ..self.world.stats(achieved_rtf)
                }),
                reliable: false,
            });
        }
    }
}

fn publication(o: SimOutput) -> Publication {
    let (key, payload, reliable) = match o {
        SimOutput::Odometry { robot, odom } => (keys::robot_odom(&robot), encode(&odom), false),
        SimOutput::GroundTruth { robot, odom } => {
            (keys::robot_ground_truth(&robot), encode(&odom), false)
        }
        SimOutput::Scan { robot, scan } => (keys::robot_scan(&robot), encode(&scan), false),
        SimOutput::Laser { robot, scan } => (keys::robot_laser(&robot), encode(&scan), false),
        SimOutput::Collision { robot, collision } => {
            (keys::robot_collision(&robot), encode(&collision), true)
        }
        SimOutput::Battery { robot, state } => (keys::robot_battery(&robot), encode(&state), false),
        SimOutput::Elevator { robot, ride } => (keys::robot_elevator(&robot), encode(&ride), true),
    };
    Publication {
        key,
        payload,
        reliable,
    }
}

/// Wall time between two batches of physics steps, at most.
const TICK: Duration = Duration::from_millis(20);
/// Simulated time a batch covers at most when the sim keeps up: at a high real-time factor
/// the batches come more often than [`TICK`] (the robots' controllers see every scan as
/// soon as at a low one).
const NOMINAL_CHUNK_S: f64 = 0.05;
/// How often a waiting sim looks again whether the late controller has answered.
const WAIT_POLL: Duration = Duration::from_millis(2);
/// Simulated time per batch when running as fast as possible.
const FAST_CHUNK_S: f64 = 0.1;
/// The most simulated time one batch may cover: a sim that cannot keep up with its real-time
/// factor runs slower rather than taking larger batches (robots would run on for the whole
/// batch at commands their controllers have not seen the outcome of).
const MAX_CHUNK_S: f64 = 0.2;
/// The longest a batch waits (wall seconds) for a robot controller that has not answered.
const MAX_WAIT_S: f64 = 1.0;

/// Runs the sim agent on `session` until `stop` completes: steps the world at the agent's
/// real-time factor, publishes everything the world produces and the clock, answers queries.
/// Holds the liveliness token `umr/alive/sim/main` while it runs.
pub async fn run_agent(
    mut agent: SimAgent,
    session: Session,
    stop: impl Future<Output = ()>,
) -> anyhow::Result<()> {
    let [cmd_key, elevator_key, excuse_key] = subscriptions();
    let [control_key, camera_key] = queryables();
    let cmd_sub = session
        .declare_subscriber(cmd_key.as_str())
        .await
        .map_err(|e| anyhow::anyhow!("sim: cannot subscribe to {cmd_key}: {e}"))?;
    let elevator_sub = session
        .declare_subscriber(elevator_key.as_str())
        .await
        .map_err(|e| anyhow::anyhow!("sim: cannot subscribe to {elevator_key}: {e}"))?;
    let excuse_sub = session
        .declare_subscriber(excuse_key.as_str())
        .await
        .map_err(|e| anyhow::anyhow!("sim: cannot subscribe to {excuse_key}: {e}"))?;
    let control = session
        .declare_queryable(control_key.as_str())
        .await
        .map_err(|e| anyhow::anyhow!("sim: cannot declare {control_key}: {e}"))?;
    let camera = session
        .declare_queryable(camera_key.as_str())
        .await
        .map_err(|e| anyhow::anyhow!("sim: cannot declare {camera_key}: {e}"))?;
    let _alive = session
        .liveliness()
        .declare_token(keys::alive("sim", "main"))
        .await
        .map_err(|e| anyhow::anyhow!("sim: cannot declare its liveliness token: {e}"))?;
    info!(
        "sim: running {} robots at real-time factor {}",
        agent.world().robot_ids().count(),
        agent.rtf()
    );

    tokio::pin!(stop);
    let mut out = Vec::new();
    let mut last = Instant::now();
    let mut achieved = 0.0;
    let mut next_batch = tokio::time::Instant::now();
    let mut waiting_since: Option<Instant> = None;
    loop {
        tokio::select! {
            biased;
            () = &mut stop => break,
            s = cmd_sub.recv_async() => match s {
                Ok(s) => agent.on_sample(s.key_expr().as_str(), s.payload()),
                Err(_) => anyhow::bail!("sim: the cmd_vel subscription closed"),
            },
            s = elevator_sub.recv_async() => match s {
                Ok(s) => agent.on_sample(s.key_expr().as_str(), s.payload()),
                Err(_) => anyhow::bail!("sim: the elevator subscription closed"),
            },
            s = excuse_sub.recv_async() => match s {
                Ok(s) => agent.on_sample(s.key_expr().as_str(), s.payload()),
                Err(_) => anyhow::bail!("sim: the excuse-me subscription closed"),
            },
            q = control.recv_async() => match q {
                Ok(q) => answer(&mut agent, &q).await,
                Err(_) => anyhow::bail!("sim: the control queryable closed"),
            },
            q = camera.recv_async() => match q {
                Ok(q) => answer(&mut agent, &q).await,
                Err(_) => anyhow::bail!("sim: the camera queryable closed"),
            },
            () = tokio::time::sleep_until(next_batch) => {
                let wall = last.elapsed().as_secs_f64();
                let waited = waiting_since.map_or(0.0, |w: Instant| w.elapsed().as_secs_f64());
                let Some(dt) = agent.pace(wall, waited) else {
                    // A controller is behind: stand the clock (no agent runs its time on
                    // meanwhile), let the command in, then ask again.
                    if waiting_since.is_none() {
                        waiting_since = Some(Instant::now());
                        let p = agent.standing_clock();
                        if let Err(e) = session.put(p.key.as_str(), p.payload).congestion_control(CongestionControl::Drop).await {
                            warn!("sim: could not publish on {}: {e}", p.key);
                        }
                    }
                    next_batch = tokio::time::Instant::now() + WAIT_POLL;
                    continue;
                };
                waiting_since = None;
                let pause = if agent.rtf() > 0.0 {
                    TICK.min(Duration::from_secs_f64(NOMINAL_CHUNK_S / agent.rtf()))
                } else {
                    Duration::ZERO
                };
                next_batch = tokio::time::Instant::now() + pause;
                last = Instant::now();
                let started = Instant::now();
                agent.advance(dt, achieved, &mut out);
                achieved = dt / wall.max(started.elapsed().as_secs_f64()).max(1e-6);
                for p in out.drain(..) {
                    let cc = if p.reliable {
                        CongestionControl::Block
                    } else {
                        CongestionControl::Drop
                    };
                    if let Err(e) = session.put(p.key.as_str(), p.payload).congestion_control(cc).await {
                        warn!("sim: could not publish on {}: {e}", p.key);
                    }
                }
            }
        }
    }
    info!("sim: stopping at {}", agent.world().now().0);
    Ok(())
}

async fn answer(agent: &mut SimAgent, q: &umr_bus::Query) {
    let key = q.key_expr().as_str().to_string();
    let payload = q.payload().map(|p| p.to_vec()).unwrap_or_default();
    let result = match agent.on_query(&key, &payload) {
        Ok(reply) => q.reply(key.as_str(), reply).await,
        Err(reply) => q.reply_err(reply).await,
    };
    if let Err(e) = result {
        warn!("sim: could not answer the query on {key}: {e}");
    }
}

/// The sim agent a system config describes: its map, robots at their docks, the config's people
/// wandering, seed, rate and start time (`wall_now` when the config names none).
pub fn from_system(
    cfg: &umr_config::SystemConfig,
    wall_now: umr_msgs::SimTime,
) -> anyhow::Result<SimAgent> {
    let building = umr_map::load(cfg.map_path())
        .map_err(|e| anyhow::anyhow!("sim: cannot load the map: {e}"))?;
    let settings = cfg.agent("sim").settings;
    let mut sc: crate::SimConfig =
        toml::Value::Table(settings)
            .try_into()
            .map_err(|e: toml::de::Error| {
                anyhow::anyhow!("{}: [agents.sim]: {}", cfg.source.display(), e.message())
            })?;
    sc.start_ms = cfg.start_time(wall_now).0;
    sc.rtf = cfg.system.rtf;
    sc.seed = cfg.sim.seed;
    sc.depth_camera.rate_hz = cfg.sim.sensor_hz;
    sc.robots = cfg
        .robots
        .iter()
        .map(|r| crate::config::RobotSpawn {
            id: r.id.clone(),
            start: r.dock.clone(),
        })
        .collect();
    sc.check().map_err(|e| anyhow::anyhow!("sim: {e}"))?;
    let mut world = crate::World::new(&building, sc)?;
    for r in &cfg.robots {
        world.set_battery(&r.id, r.battery)?;
        world.set_battery_capacity(&r.id, r.battery_capacity)?;
    }
    // People wander the floor of the first robot's dock.
    let floor = cfg
        .robots
        .first()
        .and_then(|r| building.location(&r.dock))
        .map(|l| l.floor)
        .unwrap_or(0);
    for i in 0..cfg.sim.people {
        world
            .command(&umr_msgs::sim::SimCommand::AddWanderer {
                id: format!("person{}", i + 1),
                floor,
                locations: vec![],
            })
            .map_err(|e| anyhow::anyhow!("sim: cannot add a walking person: {e}"))?;
    }
    Ok(SimAgent::new(world))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RobotSpawn;
    use crate::SimConfig;
    use umr_msgs::{CameraImage, Odometry, SimTime, Twist};

    fn agent() -> SimAgent {
        agent_waiting(SimConfig::default().control_wait_s)
    }

    fn agent_waiting(control_wait_s: f64) -> SimAgent {
        let building = umr_map::Building::from_toml_str(
            include_str!("../tests/fixtures/two_floors.toml"),
            "two_floors.toml",
        )
        .unwrap();
        let cfg = SimConfig {
            robots: vec![RobotSpawn {
                id: "r1".into(),
                start: "lobby-1".into(),
            }],
            control_wait_s,
            ..SimConfig::default()
        };
        SimAgent::new(World::new(&building, cfg).unwrap())
    }

    fn on(out: &[Publication], key: &str) -> Vec<Vec<u8>> {
        out.iter()
            .filter(|p| p.key == key)
            .map(|p| p.payload.clone())
            .collect()
    }

    #[test]
    fn commands_in_sensor_messages_and_the_clock_out() {
        let mut a = agent();
        let cmd = CmdVel {
            stamp: SimTime(0),
            twist: Twist {
                vx: -0.5,
                vy: 0.0,
                omega: 0.0,
            },
        };
        let mut out = Vec::new();
        for _ in 0..20 {
            a.on_sample(&keys::robot_cmd_vel("r1"), &encode(&cmd));
            a.advance(0.1, 0.0, &mut out);
        }
        let ticks = on(&out, keys::CLOCK);
        assert_eq!(ticks.len(), 20);
        let last: ClockTick = decode(keys::CLOCK, ticks.last().unwrap()).unwrap();
        assert_eq!(last.step, 100);
        let odom = on(&out, &keys::robot_odom("r1"));
        assert!(odom.len() >= 39, "{} odometry messages", odom.len());
        let o: Odometry = decode("k", odom.last().unwrap()).unwrap();
        assert!(o.pose.x < 7.5, "drove west: {:?}", o.pose);
        assert!(!on(&out, &keys::robot_scan("r1")).is_empty());
        assert!(!on(&out, &keys::robot_ground_truth("r1")).is_empty());
        assert!(!on(&out, &keys::robot_battery("r1")).is_empty());
        assert_eq!(on(&out, keys::SIM_STATS).len(), 2);
    }

    #[test]
    fn the_sim_waits_for_a_controller_that_has_not_answered() {
        let mut a = agent();
        a.rtf = 5.0;
        // Nobody driven: a batch covers the wall time at the real-time factor, capped.
        assert_eq!(a.pace(0.02, 0.0), Some(0.1));
        assert_eq!(a.pace(3.0, 0.0), Some(MAX_CHUNK_S));
        let drive = CmdVel {
            stamp: SimTime(0),
            twist: Twist {
                vx: 0.5,
                vy: 0.0,
                omega: 0.0,
            },
        };
        let mut out = Vec::new();
        a.on_sample(&keys::robot_cmd_vel("r1"), &encode(&drive));
        // A fresh command: a whole batch.
        let dt = a.pace(0.02, 0.0).unwrap();
        assert!((dt - 0.1).abs() < 1e-9, "{dt}");
        a.advance(dt, 5.0, &mut out);
        // No answer since: only up to the wait budget (0.15 s) on that command ...
        let dt = a.pace(0.02, 0.0).unwrap();
        assert!((dt - 0.05).abs() < 1e-9, "{dt}");
        a.advance(dt, 5.0, &mut out);
        // ... then the sim waits, however much wall time went by ...
        assert_eq!(a.pace(0.02, 0.0), None);
        assert_eq!(a.pace(0.5, 0.3), None);
        let before = a.world().elapsed_s();
        // ... until the controller answers,
        a.on_sample(&keys::robot_cmd_vel("r1"), &encode(&drive));
        assert_eq!(a.pace(0.3, 0.3), Some(MAX_CHUNK_S.min(0.15)));
        assert_eq!(a.waits, 1);
        // or for a second at most: a controller that is gone is not waited for.
        a.advance(0.15, 5.0, &mut out);
        assert!(a.world().elapsed_s() > before);
        assert_eq!(a.pace(0.02, 0.0), None);
        assert_eq!(a.pace(1.0, MAX_WAIT_S), Some(MAX_CHUNK_S));
        a.advance(MAX_CHUNK_S, 5.0, &mut out);
        a.advance(0.5, 5.0, &mut out);
        // The base's command timeout stopped the robot: nothing is driven, nothing waited for.
        assert_eq!(a.world().driving_command_age_s(), None);
        assert_eq!(a.pace(0.02, 0.0), Some(0.1));
        // A stopping command is not waited on either.
        a.on_sample(
            &keys::robot_cmd_vel("r1"),
            &encode(&CmdVel {
                stamp: SimTime(0),
                twist: Twist::default(),
            }),
        );
        a.advance(0.4, 5.0, &mut out);
        assert_eq!(a.pace(0.02, 0.0), Some(0.1));
        // Waiting can be switched off.
        let mut b = agent_waiting(0.0);
        b.on_sample(&keys::robot_cmd_vel("r1"), &encode(&drive));
        b.advance(0.4, 5.0, &mut out);
        assert!(b.pace(0.02, 0.0).is_some());
    }

    #[test]
    fn bad_samples_and_queries_are_refused_and_counted() {
        let mut a = agent();
        a.on_sample(&keys::robot_cmd_vel("r1"), b"not json");
        a.on_sample(
            &keys::robot_cmd_vel("r1"),
            br#"{"stamp":0,"twist":{"vx":1}}"#,
        );
        a.on_sample(
            &keys::robot_cmd_vel("ghost"),
            &encode(&CmdVel {
                stamp: SimTime(0),
                twist: Twist::default(),
            }),
        );
        a.on_sample(&keys::robot_elevator("r1"), br#"{"event":"request"}"#);
        assert!(a.on_query(keys::SIM_CONTROL, b"{}").is_err());
        assert!(a.on_query(&keys::robot_camera("ghost"), b"").is_err());
        assert!(a.on_query("umr/robot/r1/nothing", b"").is_err());
        let mut out = Vec::new();
        a.advance(1.0, 0.0, &mut out);
        let stats: SimStats = decode("k", &on(&out, keys::SIM_STATS)[0]).unwrap();
        assert_eq!(stats.refused_commands, 7);
    }

    #[test]
    fn elevator_requests_ride_and_arrivals_are_published() {
        let mut a = agent();
        let request = ElevatorRide::Request {
            elevator: "A".into(),
            from_floor: 1,
            to_floor: 2,
        };
        a.on_sample(&keys::robot_elevator("r1"), &encode(&request));
        // The sim hears its own `arrived` back: ignored.
        let mut out = Vec::new();
        a.advance(8.1, 0.0, &mut out);
        let rides = on(&out, &keys::robot_elevator("r1"));
        assert_eq!(rides.len(), 1);
        a.on_sample(&keys::robot_elevator("r1"), &rides[0]);
        let arrived: ElevatorRide = decode("k", &rides[0]).unwrap();
        assert_eq!(
            arrived,
            ElevatorRide::Arrived {
                elevator: "A".into(),
                floor: 2
            }
        );
        assert_eq!(a.world().ground_truth("r1").unwrap().0, 2);
        assert_eq!(a.world().stats(0.0).refused_commands, 0);
    }

    #[test]
    fn control_and_camera_queries_are_answered() {
        let mut a = agent();
        let reply = a
            .on_query(
                keys::SIM_CONTROL,
                br#"{"command":"place_obstacle","id":"trolley","floor":1,"shape":"disc","x":5,"y":5,"radius":0.3}"#,
            )
            .unwrap();
        let reply: SimReply = decode("k", &reply).unwrap();
        assert!(reply.ok, "{reply:?}");
        let reply = a
            .on_query(keys::SIM_CONTROL, br#"{"command":"set_rtf","rtf":50}"#)
            .unwrap();
        assert!(decode::<SimReply>("k", &reply).unwrap().ok);
        assert_eq!(a.rtf(), 50.0);
        let img = a
            .on_query(
                &keys::robot_camera("r1"),
                br#"{"width":32,"height":24,"format":"jpeg"}"#,
            )
            .unwrap();
        let img: CameraImage = decode("k", &img).unwrap();
        assert_eq!(
            (img.width, img.height, img.format.as_str()),
            (32, 24, "jpeg")
        );
        let default = a.on_query(&keys::robot_camera("r1"), b"").unwrap();
        let default: CameraImage = decode("k", &default).unwrap();
        assert_eq!((default.width, default.format.as_str()), (320, "png"));
    }
}
