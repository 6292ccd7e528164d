//! The robot manager's core.

use serde::{Deserialize, Serialize};
use tracing::Level;
use umr_agent::{Core, Declarations, Input, Outputs};
use umr_msgs::{
    decode, keys, BatteryState, FailureReason, Localization, Odometry, PlanMode, PlanStatus,
    RobotState, RobotStatus, SimTime, TaskCommand, TaskEvent,
};

const STATE_TIMER: u64 = 0;
const ACCEPT_TIMER: u64 = 1;
/// Navigation's pose estimate is used while it is at most this old; odometry otherwise.
const LOCALIZATION_FRESH_S: f64 = 2.0;

/// Settings of one robot's manager.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManagerConfig {
    pub robot: String,
    /// Period of the state publication, seconds.
    #[serde(default = "d_period")]
    pub state_period_s: f64,
    /// How long the planner has to accept (or refuse) a forwarded start, seconds.
    #[serde(default = "d_accept")]
    pub accept_timeout_s: f64,
    /// The robot counts as offline when the planner's status is older than this, seconds.
    #[serde(default = "d_silence")]
    pub planner_silence_s: f64,
}

fn d_period() -> f64 {
    0.25
}
fn d_accept() -> f64 {
    5.0
}
fn d_silence() -> f64 {
    3.0
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("robot manager config: {0}")]
pub struct ConfigError(pub String);

impl umr_agent::Settings for ManagerConfig {
    fn check(&self) -> Result<(), String> {
        self.validate().map_err(|e| e.0)
    }
}

impl ManagerConfig {
    pub fn new(robot: &str) -> Self {
        Self {
            robot: robot.to_string(),
            state_period_s: d_period(),
            accept_timeout_s: d_accept(),
            planner_silence_s: d_silence(),
        }
    }

    /// The config of robot `robot`, tuned by the `[agents.robot-manager]` settings of the
    /// launch config (unknown keys are refused by name).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !keys::valid_id(&self.robot) {
            return Err(ConfigError(format!(
                "robot id `{}` is not a valid key chunk",
                self.robot
            )));
        }
        for (what, v) in [
            ("state_period_s", self.state_period_s),
            ("accept_timeout_s", self.accept_timeout_s),
            ("planner_silence_s", self.planner_silence_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError(format!(
                    "{what} must be a positive number, got {v}"
                )));
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
struct Keys {
    task: String,
    event: String,
    state: String,
    plan_command: String,
    plan_status: String,
    odom: String,
    localization: String,
    battery: String,
}

/// One robot's manager.
pub struct RobotManager {
    cfg: ManagerConfig,
    keys: Keys,
    odom: Option<Odometry>,
    localization: Option<(Localization, SimTime)>,
    battery: Option<BatteryState>,
    plan: Option<(PlanStatus, SimTime)>,
    /// A start forwarded to the planner, not yet accepted or refused.
    pending: Option<u64>,
    /// The booking the planner is executing.
    current: Option<u64>,
    /// Whether the "no pose/battery yet" note was logged.
    noted_missing: bool,
}

impl RobotManager {
    pub fn new(cfg: ManagerConfig) -> Self {
        let id = cfg.robot.clone();
        Self {
            keys: Keys {
                task: keys::robot_task(&id),
                event: keys::robot_task_event(&id),
                state: keys::robot_state(&id),
                plan_command: keys::robot_plan_command(&id),
                plan_status: keys::robot_plan_status(&id),
                odom: keys::robot_odom(&id),
                localization: keys::robot_localization(&id),
                battery: keys::robot_battery(&id),
            },
            cfg,
            odom: None,
            localization: None,
            battery: None,
            plan: None,
            pending: None,
            current: None,
            noted_missing: false,
        }
    }

    fn planner_alive(&self, now: SimTime) -> bool {
        self.plan
            .as_ref()
            .is_some_and(|(_, at)| now.secs_since(*at) <= self.cfg.planner_silence_s)
    }

    /// The robot's state now, if its pose and battery are known. The pose is navigation's
    /// estimate (with the path it follows) while that is fresh, odometry otherwise.
    pub fn state(&self, now: SimTime) -> Option<RobotState> {
        let fresh = self
            .localization
            .as_ref()
            .filter(|(_, at)| now.secs_since(*at) <= LOCALIZATION_FRESH_S)
            .map(|(l, _)| l);
        let (floor, pose, path) = match (fresh, &self.odom) {
            (Some(l), _) => (l.floor, l.pose, l.path.clone()),
            (None, Some(o)) => (o.floor, o.pose, vec![]),
            (None, None) => return None,
        };
        let battery = self.battery.as_ref()?;
        let plan = self.plan.as_ref().map(|(p, _)| p);
        let status = if !self.planner_alive(now) {
            RobotStatus::Offline
        } else {
            match plan.map(|p| p.mode) {
                Some(PlanMode::Executing | PlanMode::Teleop) => RobotStatus::Executing,
                Some(PlanMode::Charging) => RobotStatus::Charging,
                _ => RobotStatus::Idle,
            }
        };
        Some(RobotState {
            robot: self.cfg.robot.clone(),
            stamp: now,
            floor,
            pose,
            battery: battery.charge,
            status,
            booking_id: plan.and_then(|p| p.booking_id).or(self.current),
            step: plan.and_then(|p| p.step.clone()),
            progress: plan.and_then(|p| p.progress.clone()),
            path,
        })
    }

    fn refuse(&self, now: SimTime, booking_id: u64, detail: String, out: &mut Outputs) {
        out.log(
            Level::WARN,
            format!("refusing booking {booking_id}: {detail}"),
        );
        out.publish(
            self.keys.event.clone(),
            &TaskEvent::Failed {
                booking_id,
                stamp: now,
                reason: FailureReason::Refused,
                detail,
                distance_m: 0.0,
            },
        );
    }

    fn on_command(&mut self, now: SimTime, cmd: TaskCommand, out: &mut Outputs) {
        match &cmd {
            TaskCommand::Start { booking_id, .. } => {
                let b = *booking_id;
                if self.current == Some(b) || self.pending == Some(b) {
                    out.log(Level::DEBUG, format!("booking {b} was already started"));
                    return;
                }
                if let Some(busy) = self.current.or(self.pending) {
                    return self.refuse(now, b, format!("busy with booking {busy}"), out);
                }
                if !self.planner_alive(now) {
                    let detail = "the behaviour planner is not running".to_string();
                    return self.refuse(now, b, detail, out);
                }
                self.pending = Some(b);
                out.timer(ACCEPT_TIMER, now.plus_secs(self.cfg.accept_timeout_s));
                out.publish(self.keys.plan_command.clone(), &cmd);
            }
            TaskCommand::Abort { .. } => out.publish(self.keys.plan_command.clone(), &cmd),
            TaskCommand::Charge { reason } => {
                // A charge stop of the schedule: only between tasks, never cutting one short.
                if let Some(busy) = self.current.or(self.pending) {
                    out.log(
                        Level::WARN,
                        format!("charge stop ({reason}) ignored: busy with booking {busy}"),
                    );
                } else if !self.planner_alive(now) {
                    out.log(
                        Level::WARN,
                        format!(
                            "charge stop ({reason}) ignored: the behaviour planner is not running"
                        ),
                    );
                } else {
                    out.publish(self.keys.plan_command.clone(), &cmd);
                }
            }
        }
    }

    fn on_event(&mut self, event: TaskEvent, out: &mut Outputs) {
        let b = event.booking_id();
        match event {
            TaskEvent::Accepted { .. } if self.pending == Some(b) => {
                self.pending = None;
                self.current = Some(b);
                out.cancel_timer(ACCEPT_TIMER);
            }
            TaskEvent::Done { .. } | TaskEvent::Failed { .. } => {
                if self.current == Some(b) {
                    self.current = None;
                }
                if self.pending == Some(b) {
                    self.pending = None;
                    out.cancel_timer(ACCEPT_TIMER);
                }
            }
            _ => {}
        }
    }

    fn on_plan_status(&mut self, now: SimTime, status: PlanStatus) {
        // The planner knows best what it runs (it may have restarted and lost its task).
        if self.pending.is_none() {
            self.current = status.booking_id;
        }
        self.plan = Some((status, now));
    }

    fn on_message(&mut self, now: SimTime, key: &str, payload: &[u8], out: &mut Outputs) {
        let k = &self.keys;
        let result = if key == k.task {
            decode(key, payload).map(|m| self.on_command(now, m, out))
        } else if key == k.event {
            decode(key, payload).map(|m| self.on_event(m, out))
        } else if key == k.plan_status {
            decode(key, payload).map(|m| self.on_plan_status(now, m))
        } else if key == k.odom {
            decode(key, payload).map(|m| self.odom = Some(m))
        } else if key == k.localization {
            decode(key, payload).map(|m| self.localization = Some((m, now)))
        } else if key == k.battery {
            decode(key, payload).map(|m| self.battery = Some(m))
        } else {
            Ok(())
        };
        if let Err(e) = result {
            out.log(Level::WARN, e.to_string());
        }
    }

    fn publish_state(&mut self, now: SimTime, out: &mut Outputs) {
        match self.state(now) {
            Some(state) => out.publish_lossy(self.keys.state.clone(), &state),
            None if !self.noted_missing => {
                self.noted_missing = true;
                let pose = self.odom.is_some() || self.localization.is_some();
                let missing = match (pose, &self.battery) {
                    (false, None) => "a pose and the battery are",
                    (false, _) => "a pose is",
                    _ => "the battery is",
                };
                out.log(
                    Level::INFO,
                    format!("no robot state published until {missing} heard"),
                );
            }
            None => {}
        }
    }
}

impl Core for RobotManager {
    fn name(&self) -> (&str, &str) {
        ("robot-manager", &self.cfg.robot)
    }

    fn declarations(&self) -> Declarations {
        let k = &self.keys;
        Declarations {
            subscriptions: vec![
                k.task.clone(),
                k.event.clone(),
                k.plan_status.clone(),
                k.odom.clone(),
                k.localization.clone(),
                k.battery.clone(),
            ],
            ..Declarations::default()
        }
    }

    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        match input {
            Input::Start => out.timer(STATE_TIMER, now.plus_secs(self.cfg.state_period_s)),
            Input::Message { key, payload } => self.on_message(now, &key, &payload, out),
            Input::Timer { id: STATE_TIMER } => {
                out.timer(STATE_TIMER, now.plus_secs(self.cfg.state_period_s));
                self.publish_state(now, out);
            }
            Input::Timer { id: ACCEPT_TIMER } => {
                if let Some(b) = self.pending.take() {
                    let detail = format!(
                        "the behaviour planner did not accept it within {:.0} s",
                        self.cfg.accept_timeout_s
                    );
                    self.refuse(now, b, detail, out);
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Serialize;
    use umr_agent::Output;
    use umr_msgs::{Pose, TaskSpec, Twist};

    const R: &str = "cobot2";

    struct H {
        m: RobotManager,
        now: SimTime,
    }

    impl H {
        fn new() -> Self {
            let mut h = H {
                m: RobotManager::new(ManagerConfig::new(R)),
                now: SimTime(5_000),
            };
            h.input(Input::Start);
            h
        }
        fn input(&mut self, input: Input) -> Outputs {
            let mut out = Outputs::new();
            self.m.handle(self.now, input, &mut out);
            out
        }
        fn send<T: Serialize>(&mut self, key: String, msg: &T) -> Outputs {
            self.input(Input::Message {
                key,
                payload: umr_msgs::encode(msg),
            })
        }
        fn plan(&mut self, mode: PlanMode, booking_id: Option<u64>) -> Outputs {
            let status = PlanStatus {
                stamp: self.now,
                mode,
                booking_id,
                step: booking_id.map(|_| "navigate to 7705".to_string()),
                progress: booking_id.map(|_| "Going to 7705".to_string()),
            };
            self.send(keys::robot_plan_status(R), &status)
        }
        fn start(&mut self, booking_id: u64) -> Outputs {
            let cmd = TaskCommand::Start {
                booking_id,
                spec: TaskSpec::GoToRoom {
                    room: "7705".into(),
                },
                user: "alice".into(),
                planned_start: self.now,
                planned_end: self.now,
            };
            self.send(keys::robot_task(R), &cmd)
        }
        fn event(&mut self, e: TaskEvent) -> Outputs {
            self.send(keys::robot_task_event(R), &e)
        }
        fn sensors(&mut self) {
            let odom = Odometry {
                stamp: self.now,
                floor: 7,
                pose: Pose {
                    x: 1.0,
                    y: 2.0,
                    theta: 0.5,
                },
                velocity: Twist::default(),
            };
            self.send(keys::robot_odom(R), &odom);
            let b = BatteryState {
                stamp: self.now,
                charge: 0.8,
                charging: false,
            };
            self.send(keys::robot_battery(R), &b);
        }
        fn tick(&mut self, secs: f64) -> Outputs {
            self.now = self.now.plus_secs(secs);
            self.input(Input::Timer { id: STATE_TIMER })
        }
    }

    fn refused(out: &Outputs) -> Vec<(u64, String)> {
        out.published::<TaskEvent>(&keys::robot_task_event(R))
            .into_iter()
            .filter_map(|e| match e {
                TaskEvent::Failed {
                    booking_id,
                    reason: FailureReason::Refused,
                    detail,
                    ..
                } => Some((booking_id, detail)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn forwards_a_charge_stop_only_between_tasks() {
        let mut h = H::new();
        let charge = TaskCommand::Charge {
            reason: "a charge stop before booking #2".into(),
        };
        // No planner heard from yet: not forwarded.
        let out = h.send(keys::robot_task(R), &charge);
        assert!(out
            .published::<TaskCommand>(&keys::robot_plan_command(R))
            .is_empty());
        h.plan(PlanMode::Idle, None);
        let out = h.send(keys::robot_task(R), &charge);
        assert_eq!(
            out.published::<TaskCommand>(&keys::robot_plan_command(R)),
            std::slice::from_ref(&charge)
        );
        // With a task pending (or running) it is ignored, and nothing is refused.
        h.start(1);
        let out = h.send(keys::robot_task(R), &charge);
        assert!(out
            .published::<TaskCommand>(&keys::robot_plan_command(R))
            .is_empty());
        assert!(refused(&out).is_empty());
    }

    #[test]
    fn forwards_a_start_and_refuses_another_while_busy() {
        let mut h = H::new();
        h.plan(PlanMode::Idle, None);
        let out = h.start(1);
        let fwd: Vec<TaskCommand> = out.published(&keys::robot_plan_command(R));
        assert!(matches!(
            fwd[..],
            [TaskCommand::Start { booking_id: 1, .. }]
        ));
        // Busy while pending…
        let out = h.start(2);
        assert_eq!(refused(&out), [(2, "busy with booking 1".to_string())]);
        assert!(out
            .published::<TaskCommand>(&keys::robot_plan_command(R))
            .is_empty());
        // …and while executing.
        h.event(TaskEvent::Accepted {
            booking_id: 1,
            stamp: h.now,
        });
        h.plan(PlanMode::Executing, Some(1));
        assert_eq!(refused(&h.start(3)).len(), 1);
        // A repeat of the running booking is not a conflict.
        let out = h.start(1);
        assert!(out
            .published::<TaskCommand>(&keys::robot_plan_command(R))
            .is_empty());
        assert!(refused(&out).is_empty());
        // Aborts always pass.
        let abort = TaskCommand::Abort {
            booking_id: 1,
            reason: "cancelled".into(),
        };
        let out = h.send(keys::robot_task(R), &abort);
        assert_eq!(
            out.published::<TaskCommand>(&keys::robot_plan_command(R)),
            [abort]
        );
        // Once done, it takes the next.
        h.event(TaskEvent::Done {
            booking_id: 1,
            stamp: h.now,
            distance_m: 3.0,
        });
        h.plan(PlanMode::Homing, None);
        let out = h.start(4);
        assert_eq!(
            out.published::<TaskCommand>(&keys::robot_plan_command(R))
                .len(),
            1
        );
    }

    #[test]
    fn refuses_when_the_planner_is_silent_or_never_answers() {
        let mut h = H::new();
        let out = h.start(1);
        assert_eq!(
            refused(&out),
            [(1, "the behaviour planner is not running".to_string())]
        );
        h.plan(PlanMode::Idle, None);
        h.start(2);
        h.now = h.now.plus_secs(5.0);
        let out = h.input(Input::Timer { id: ACCEPT_TIMER });
        assert_eq!(refused(&out).len(), 1);
        assert!(refused(&out)[0].1.contains("did not accept"));
        // No longer busy.
        h.plan(PlanMode::Idle, None);
        assert!(refused(&h.start(3)).is_empty());
    }

    #[test]
    fn publishes_state_a_few_times_a_second_once_sensors_are_heard() {
        let mut h = H::new();
        let out = h.tick(0.25);
        assert!(out
            .published::<RobotState>(&keys::robot_state(R))
            .is_empty());
        assert!(out.0.iter().any(
            |o| matches!(o, Output::Log { text, .. } if text.contains("until a pose and the battery are heard"))
        ));
        assert!(out.0.contains(&Output::SetTimer {
            id: STATE_TIMER,
            at: h.now.plus_secs(0.25)
        }));
        h.sensors();
        h.plan(PlanMode::Executing, Some(9));
        let out = h.tick(0.25);
        let states: Vec<RobotState> = out.published(&keys::robot_state(R));
        let s = &states[0];
        assert_eq!(s.robot, R);
        assert_eq!((s.floor, s.pose.x, s.battery), (7, 1.0, 0.8));
        assert_eq!(s.status, RobotStatus::Executing);
        assert_eq!(s.booking_id, Some(9));
        assert_eq!(s.step.as_deref(), Some("navigate to 7705"));
        assert_eq!(s.progress.as_deref(), Some("Going to 7705"));
        // Navigation's estimate wins while fresh, with its path.
        let loc = Localization {
            stamp: h.now,
            floor: 7,
            pose: Pose {
                x: 1.5,
                y: 2.0,
                theta: 0.5,
            },
            std_xy_m: 0.05,
            std_theta_rad: 0.01,
            path: vec![[2.0, 2.0], [3.0, 2.0]],
        };
        h.send(keys::robot_localization(R), &loc);
        let s = h
            .tick(0.25)
            .published::<RobotState>(&keys::robot_state(R))
            .remove(0);
        assert_eq!((s.pose.x, s.path.len()), (1.5, 2));
        let s = h
            .tick(2.0)
            .published::<RobotState>(&keys::robot_state(R))
            .remove(0);
        assert_eq!((s.pose.x, s.path.len()), (1.0, 0), "stale: odometry");
        h.plan(PlanMode::Charging, None);
        let s = h
            .tick(0.25)
            .published::<RobotState>(&keys::robot_state(R))
            .remove(0);
        assert_eq!((s.status, s.booking_id), (RobotStatus::Charging, None));
        // The planner goes silent: offline.
        let s = h
            .tick(3.5)
            .published::<RobotState>(&keys::robot_state(R))
            .remove(0);
        assert_eq!(s.status, RobotStatus::Offline);
    }

    #[test]
    fn bad_payloads_are_logged() {
        let mut h = H::new();
        let out = h.input(Input::Message {
            key: keys::robot_task(R),
            payload: br#"{"command":"start","booking_id":1}"#.to_vec(),
        });
        assert!(out.0.iter().any(|o| matches!(o, Output::Log { level, text } if *level == Level::WARN && text.contains("umr/robot/cobot2/task"))));
        assert!(ManagerConfig::new("a b").validate().is_err());
        let t: toml::Table = toml::from_str("state_period_s = 0.5").unwrap();
        let parse = |t: &toml::Table| {
            umr_agent::settings::parse::<ManagerConfig>("robot-manager", t, &[("robot", R)])
        };
        assert_eq!(parse(&t).unwrap().state_period_s, 0.5);
        let t: toml::Table = toml::from_str("state_period = 0.5").unwrap();
        let err = parse(&t).unwrap_err();
        assert!(err.to_string().contains("state_period"), "{err}");
    }
}
