//! The planner's core: takes task commands, navigation statuses, button presses, elevator
//! arrivals, battery and odometry, and executes the current plan one step at a time.
//!
//! Every wait (a navigation leg, an ask, an elevator ride, a telepresence slot) has a timer, so
//! the robot never waits forever. A task ends with `Done` or `Failed(reason)`; afterwards the
//! robot drives home — or, on low battery, to its dock to charge.

use tracing::Level;
use umr_agent::{Core, Declarations, Input, Outputs};
use umr_msgs::{
    decode, keys, BatteryState, ElevatorRide, FailureReason, NavCommand, NavState, NavStatus,
    NavTarget, Odometry, PlanMode, PlanStatus, Pose, SimTime, TaskCommand, TaskEvent, TaskSpec,
    Teleop, TeleopDrive, TeleopRequest, Twist, UiPress, UiShow,
};

use crate::config::PlannerConfig;
use crate::plan::{plan_task, plan_trip, Action, Plan, PlanError, TaskOptions};
use crate::site::Site;

/// Timer id of the periodic status; wait timers count up from 1.
const STATUS_TIMER: u64 = 0;
/// Odometry jumps longer than this between two samples (a teleport, an elevator ride, a
/// relocalization) are not counted as distance driven, metres.
const MAX_ODOM_STEP_M: f64 = 5.0;

/// The keys one robot's planner uses.
#[derive(Debug, Clone)]
struct Keys {
    command: String,
    status: String,
    event: String,
    nav_goal: String,
    nav_status: String,
    nav_teleop: String,
    ui_show: String,
    ui_press: String,
    elevator: String,
    battery: String,
    odom: String,
    teleop: String,
}

impl Keys {
    fn new(id: &str) -> Self {
        Self {
            command: keys::robot_plan_command(id),
            status: keys::robot_plan_status(id),
            event: keys::robot_task_event(id),
            nav_goal: keys::robot_nav_goal(id),
            nav_status: keys::robot_nav_status(id),
            nav_teleop: keys::robot_nav_teleop(id),
            ui_show: keys::robot_ui_show(id),
            ui_press: keys::robot_ui_press(id),
            elevator: keys::robot_elevator(id),
            battery: keys::robot_battery(id),
            odom: keys::robot_odom(id),
            teleop: keys::robot_teleop(id),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Purpose {
    Task { booking_id: u64, user: String },
    Home,
    Charge,
}

#[derive(Debug, Clone, PartialEq)]
enum Wait {
    Nothing,
    Nav {
        goal_id: u64,
        timer: u64,
        since: SimTime,
        odometer_m: f64,
        /// How many times this leg has asked a person to clear the way.
        helps: u32,
    },
    /// The leg ended blocked by something too near to measure: a person is asked to look and
    /// clear the way (Done), and the leg is driven again.
    Help {
        prompt_id: u64,
        timer: u64,
        helps: u32,
        /// Why the leg ended (for the failure if nobody helps).
        detail: String,
        /// The progress text before the ask, shown again when the leg goes on.
        progress: String,
    },
    Ask {
        prompt_id: u64,
        buttons: Vec<String>,
        timer: u64,
        /// Set for the floor-button ask: (elevator, from floor, to floor).
        ride: Option<(String, i32, i32)>,
    },
    Ride {
        elevator: String,
        to_floor: i32,
        timer: u64,
    },
    HandOver {
        user: String,
        timer: u64,
        /// A map-click goal of the user that navigation is driving to.
        goal: Option<u64>,
    },
}

/// What the robot says and shows when something too near to measure blocks its way.
pub const HELP_TEXT: &str = "Something is too close for me to see and I cannot go on. \
If the way around me is clear, please press Done.";

#[derive(Debug, Clone)]
struct Run {
    purpose: Purpose,
    plan: Plan,
    index: usize,
    wait: Wait,
    odometer_at_start_m: f64,
    progress: String,
}

/// A task accepted while the robot rides an elevator on its way home: it starts when the ride
/// ends (a plan made before would start on the wrong floor).
#[derive(Debug, Clone)]
struct Deferred {
    booking_id: u64,
    spec: TaskSpec,
    user: String,
}

#[derive(Debug, Clone)]
enum Phase {
    Idle,
    Run(Box<Run>),
    Charging,
}

/// One robot's behaviour interaction planner.
pub struct BehaviorPlanner {
    cfg: PlannerConfig,
    site: Site,
    keys: Keys,
    phase: Phase,
    floor: i32,
    last_pose: Option<Pose>,
    odometer_m: f64,
    battery: Option<BatteryState>,
    next_id: u64,
    next_timer: u64,
    charge_retry_at: Option<SimTime>,
    /// Why the robot is idle away from home (a trip home failed), for the status.
    stranded: Option<String>,
    deferred: Option<Deferred>,
    last_status: Option<PlanStatus>,
}

impl BehaviorPlanner {
    /// A planner for `cfg.robot`. The configuration must have passed
    /// [`PlannerConfig::validate`]; the robot starts on its home's floor until odometry says
    /// otherwise.
    pub fn new(cfg: PlannerConfig, site: Site) -> Self {
        let floor = site.floor_of(&cfg.home).unwrap_or(0);
        Self {
            keys: Keys::new(&cfg.robot),
            cfg,
            site,
            phase: Phase::Idle,
            floor,
            last_pose: None,
            odometer_m: 0.0,
            battery: None,
            next_id: 1,
            next_timer: 1,
            charge_retry_at: None,
            stranded: None,
            deferred: None,
            last_status: None,
        }
    }

    /// The floor the planner believes the robot is on.
    pub fn floor(&self) -> i32 {
        self.floor
    }

    /// Distance driven since the planner started, metres (from odometry).
    pub fn odometer_m(&self) -> f64 {
        self.odometer_m
    }

    /// What the planner is doing, as it reports it.
    pub fn status(&self, now: SimTime) -> PlanStatus {
        if let (Some(d), Phase::Run(run)) = (&self.deferred, &self.phase) {
            return PlanStatus {
                stamp: now,
                mode: PlanMode::Executing,
                booking_id: Some(d.booking_id),
                step: Some("wait for the elevator ride to end".into()),
                progress: Some(run.progress.clone()).filter(|p| !p.is_empty()),
            };
        }
        let (mode, booking_id, step, progress) = match &self.phase {
            Phase::Idle => (PlanMode::Idle, None, None, self.stranded.clone()),
            Phase::Charging => (
                PlanMode::Charging,
                None,
                None,
                Some(format!("Charging at {}", self.cfg.dock())),
            ),
            Phase::Run(run) => {
                let step = run.plan.steps.get(run.index).map(|s| s.describe());
                let progress = Some(run.progress.clone()).filter(|p| !p.is_empty());
                match &run.purpose {
                    Purpose::Task { booking_id, .. } => {
                        let mode = if matches!(run.wait, Wait::HandOver { .. }) {
                            PlanMode::Teleop
                        } else {
                            PlanMode::Executing
                        };
                        (mode, Some(*booking_id), step, progress)
                    }
                    Purpose::Home => (PlanMode::Homing, None, step, progress),
                    Purpose::Charge => (PlanMode::Charging, None, step, progress),
                }
            }
        };
        PlanStatus {
            stamp: now,
            mode,
            booking_id,
            step,
            progress,
        }
    }

    fn id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    fn timer(&mut self, at: SimTime, out: &mut Outputs) -> u64 {
        let id = self.next_timer;
        self.next_timer += 1;
        out.timer(id, at);
        id
    }

    fn show(&mut self, text: &str, buttons: &[String], speak: bool, out: &mut Outputs) -> u64 {
        let prompt_id = self.id();
        out.publish(
            self.keys.ui_show.clone(),
            &UiShow {
                prompt_id,
                text: text.to_string(),
                speak,
                buttons: buttons.to_vec(),
            },
        );
        prompt_id
    }

    fn event(&self, event: TaskEvent, out: &mut Outputs) {
        out.publish(self.keys.event.clone(), &event);
    }

    /// Reports a task's navigation leg, begun at `since` with the odometer at `odometer_m`, as
    /// over (`arrived` or not). Trips home and to the dock report none.
    fn end_leg(
        &self,
        purpose: &Purpose,
        now: SimTime,
        (since, odometer_m): (SimTime, f64),
        arrived: bool,
        out: &mut Outputs,
    ) {
        if let Purpose::Task { booking_id, .. } = purpose {
            self.event(
                TaskEvent::Leg {
                    booking_id: *booking_id,
                    stamp: now,
                    distance_m: self.odometer_m - odometer_m,
                    duration_s: now.secs_since(since),
                    arrived,
                },
                out,
            );
        }
    }

    fn take_run(&mut self) -> Option<Box<Run>> {
        match std::mem::replace(&mut self.phase, Phase::Idle) {
            Phase::Run(run) => Some(run),
            other => {
                self.phase = other;
                None
            }
        }
    }

    fn publish_status(&mut self, now: SimTime, force: bool, out: &mut Outputs) {
        let status = self.status(now);
        let changed = self.last_status.as_ref().is_none_or(|last| {
            (last.mode, last.booking_id, &last.step, &last.progress)
                != (
                    status.mode,
                    status.booking_id,
                    &status.step,
                    &status.progress,
                )
        });
        if force || changed {
            out.publish(self.keys.status.clone(), &status);
            self.last_status = Some(status);
        }
    }

    // ---- task commands -------------------------------------------------------------------

    fn on_command(&mut self, now: SimTime, cmd: TaskCommand, out: &mut Outputs) {
        match cmd {
            TaskCommand::Start {
                booking_id,
                spec,
                user,
                ..
            } => self.start_task(now, booking_id, &spec, &user, out),
            TaskCommand::Abort { booking_id, reason } => {
                let current = matches!(&self.phase, Phase::Run(r)
                    if matches!(r.purpose, Purpose::Task { booking_id: b, .. } if b == booking_id));
                if self
                    .deferred
                    .as_ref()
                    .is_some_and(|d| d.booking_id == booking_id)
                {
                    self.deferred = None;
                    self.event(
                        TaskEvent::Failed {
                            booking_id,
                            stamp: now,
                            reason: FailureReason::Aborted,
                            detail: reason,
                            distance_m: 0.0,
                        },
                        out,
                    );
                } else if current {
                    let why = format!("This task was aborted: {reason}.");
                    self.fail(now, FailureReason::Aborted, reason, &why, out);
                } else {
                    out.log(
                        Level::INFO,
                        format!("abort of booking {booking_id} ignored: it is not running"),
                    );
                }
            }
            TaskCommand::Charge { reason } => self.on_charge_stop(now, &reason, out),
        }
    }

    /// A charge stop of the schedule: from idle or on the way home, go to the dock and charge
    /// (until `charged`, or until the next task pre-empts it). Never interrupts a task.
    fn on_charge_stop(&mut self, now: SimTime, reason: &str, out: &mut Outputs) {
        let busy = match &self.phase {
            Phase::Run(run) => match run.purpose {
                Purpose::Task { booking_id, .. } => Some(format!("busy with booking {booking_id}")),
                Purpose::Charge => return,
                // Not in the middle of an elevator ride home (it ends on another floor).
                Purpose::Home if matches!(run.wait, Wait::Ride { .. }) => {
                    Some("riding the elevator home".to_string())
                }
                Purpose::Home => None,
            },
            Phase::Charging => return,
            Phase::Idle => None,
        };
        let busy = busy.or_else(|| {
            self.deferred
                .as_ref()
                .map(|d| format!("booking {} waits for the elevator ride", d.booking_id))
        });
        if let Some(busy) = busy {
            out.log(
                Level::WARN,
                format!("charge stop ({reason}) ignored: {busy}"),
            );
            return;
        }
        if let Some(b) = self
            .battery
            .as_ref()
            .filter(|b| b.charge >= self.cfg.charged)
        {
            out.log(
                Level::INFO,
                format!(
                    "charge stop ({reason}) ignored: already charged to {:.0}%",
                    b.charge * 100.0
                ),
            );
            return;
        }
        out.log(Level::INFO, format!("charge stop: {reason}"));
        if let Some(run) = self.take_run() {
            self.stop_wait(now, &run, out);
        }
        self.stranded = None;
        self.go_charge(now, "I need more charge for my next tasks.", out);
    }

    fn refuse(&self, now: SimTime, booking_id: u64, detail: String, out: &mut Outputs) {
        out.log(
            Level::WARN,
            format!("refusing booking {booking_id}: {detail}"),
        );
        self.event(
            TaskEvent::Failed {
                booking_id,
                stamp: now,
                reason: FailureReason::Refused,
                detail,
                distance_m: 0.0,
            },
            out,
        );
    }

    fn start_task(
        &mut self,
        now: SimTime,
        booking_id: u64,
        spec: &TaskSpec,
        user: &str,
        out: &mut Outputs,
    ) {
        if let Phase::Run(run) = &self.phase {
            if let Purpose::Task { booking_id: b, .. } = run.purpose {
                if b == booking_id {
                    out.log(Level::DEBUG, format!("booking {b} is already running"));
                } else {
                    self.refuse(now, booking_id, format!("busy with booking {b}"), out);
                }
                return;
            }
        }
        if let Some(b) = &self.battery {
            if b.charge < self.cfg.min_start_battery {
                let detail = format!(
                    "battery at {:.0}% is below the {:.0}% needed to start a task",
                    (b.charge * 100.0).floor(),
                    self.cfg.min_start_battery * 100.0
                );
                self.refuse(now, booking_id, detail, out);
                return;
            }
        }
        if let Some(d) = &self.deferred {
            if d.booking_id != booking_id {
                let detail = format!("busy with booking {}", d.booking_id);
                self.refuse(now, booking_id, detail, out);
            }
            return;
        }
        // Riding an elevator home: the task starts on the floor the ride ends on.
        let riding_to = match &self.phase {
            Phase::Run(run) => match run.wait {
                Wait::Ride { to_floor, .. } => Some(to_floor),
                _ => None,
            },
            _ => None,
        };
        let plan = match self.plan_for(spec, user, riding_to.unwrap_or(self.floor)) {
            Ok(plan) => plan,
            Err(e) => return self.refuse(now, booking_id, e.to_string(), out),
        };
        self.event(
            TaskEvent::Accepted {
                booking_id,
                stamp: now,
            },
            out,
        );
        if riding_to.is_some() {
            out.log(
                Level::INFO,
                format!("booking {booking_id} starts when the elevator ride ends"),
            );
            self.deferred = Some(Deferred {
                booking_id,
                spec: spec.clone(),
                user: user.to_string(),
            });
            return;
        }
        self.begin_task(now, booking_id, user, plan, out);
    }

    fn plan_for(&self, spec: &TaskSpec, user: &str, floor: i32) -> Result<Plan, PlanError> {
        let opts = TaskOptions {
            escort_speed_mps: self.cfg.escort_speed_mps,
        };
        plan_task(spec, user, floor, &self.site, opts)
    }

    /// Starts an accepted task, cutting short a trip home or to charge.
    fn begin_task(
        &mut self,
        now: SimTime,
        booking_id: u64,
        user: &str,
        plan: Plan,
        out: &mut Outputs,
    ) {
        if let Some(run) = self.take_run() {
            self.stop_wait(now, &run, out);
        }
        self.stranded = None;
        let purpose = Purpose::Task {
            booking_id,
            user: user.to_string(),
        };
        self.run(now, purpose, plan, out);
    }

    /// Starts carrying out `plan`.
    fn run(&mut self, now: SimTime, purpose: Purpose, plan: Plan, out: &mut Outputs) {
        self.phase = Phase::Run(Box::new(Run {
            purpose,
            plan,
            index: 0,
            wait: Wait::Nothing,
            odometer_at_start_m: self.odometer_m,
            progress: String::new(),
        }));
        self.advance(now, out);
    }

    /// Starts the task that waited for an elevator ride, from the floor the robot is on now.
    fn start_deferred(&mut self, now: SimTime, out: &mut Outputs) {
        let Some(d) = self.deferred.take() else {
            return;
        };
        if let Some(b) = self
            .battery
            .as_ref()
            .filter(|b| b.charge < self.cfg.min_start_battery)
        {
            let detail = format!(
                "battery at {:.0}% is below the {:.0}% needed to start a task",
                (b.charge * 100.0).floor(),
                self.cfg.min_start_battery * 100.0
            );
            let failed = TaskEvent::Failed {
                booking_id: d.booking_id,
                stamp: now,
                reason: FailureReason::LowBattery,
                detail,
                distance_m: 0.0,
            };
            return self.event(failed, out);
        }
        match self.plan_for(&d.spec, &d.user, self.floor) {
            Ok(plan) => self.begin_task(now, d.booking_id, &d.user, plan, out),
            Err(e) => self.event(
                TaskEvent::Failed {
                    booking_id: d.booking_id,
                    stamp: now,
                    reason: FailureReason::Refused,
                    detail: e.to_string(),
                    distance_m: 0.0,
                },
                out,
            ),
        }
    }

    // ---- executing the plan --------------------------------------------------------------

    /// Starts steps until one has to wait (or the plan is over).
    fn advance(&mut self, now: SimTime, out: &mut Outputs) {
        let Some(mut run) = self.take_run() else {
            return;
        };
        loop {
            let Some(step) = run.plan.steps.get(run.index).cloned() else {
                return self.finish(now, &run, out);
            };
            if let Purpose::Task { booking_id, .. } = run.purpose {
                self.event(
                    TaskEvent::Step {
                        booking_id,
                        stamp: now,
                        index: run.index as u32,
                        total: run.plan.steps.len() as u32,
                        description: step.describe(),
                    },
                    out,
                );
            }
            match step.action {
                Action::Say { text } => {
                    self.show(&text, &[], true, out);
                    run.progress = text;
                    run.index += 1;
                }
                Action::Navigate {
                    target, max_speed, ..
                } => {
                    run.wait = self.navigate(now, target, max_speed, false, 0, out);
                    break;
                }
                Action::Ask { text, buttons } => {
                    run.wait = self.ask(now, &text, buttons, None, out);
                    run.progress = format!("Waiting for a person: {text}");
                    break;
                }
                Action::Ride {
                    text,
                    elevator,
                    from_floor,
                    to_floor,
                } => {
                    let buttons = vec![crate::plan::DONE.to_string()];
                    let ride = Some((elevator, from_floor, to_floor));
                    run.wait = self.ask(now, &text, buttons, ride, out);
                    run.progress = format!("Waiting for a person: {text}");
                    break;
                }
                Action::HandOver { user, duration_s } => {
                    let timer = self.timer(now.plus_secs(f64::from(duration_s)), out);
                    run.progress = format!("{user} is driving me by telepresence");
                    run.wait = Wait::HandOver {
                        user,
                        timer,
                        goal: None,
                    };
                    break;
                }
            }
        }
        self.phase = Phase::Run(run);
    }

    /// Sends a navigation goal (`cleared`: a person has cleared the way round the robot) and
    /// starts the leg's timeout; the leg's wait.
    fn navigate(
        &mut self,
        now: SimTime,
        target: NavTarget,
        max_speed: Option<f64>,
        cleared: bool,
        helps: u32,
        out: &mut Outputs,
    ) -> Wait {
        let goal_id = self.id();
        out.publish(
            self.keys.nav_goal.clone(),
            &NavCommand::Go {
                goal_id,
                target,
                max_speed,
                cleared,
            },
        );
        let timer = self.timer(now.plus_secs(self.cfg.nav_timeout_s), out);
        Wait::Nav {
            goal_id,
            timer,
            since: now,
            odometer_m: self.odometer_m,
            helps,
        }
    }

    /// The leg ended blocked by something too near to measure (`detail`): ask the people
    /// around to look and clear the way.
    fn ask_help(&mut self, now: SimTime, helps: u32, detail: String, out: &mut Outputs) {
        let buttons = vec![crate::plan::DONE.to_string()];
        let prompt_id = self.show(HELP_TEXT, &buttons, true, out);
        let timer = self.timer(now.plus_secs(self.cfg.ask_timeout_s), out);
        out.log(
            Level::INFO,
            format!(
                "asking for help ({helps} of {}): {detail}",
                self.cfg.helps_per_leg
            ),
        );
        if let Phase::Run(run) = &mut self.phase {
            let progress = std::mem::replace(
                &mut run.progress,
                format!("Waiting for a person: {HELP_TEXT}"),
            );
            run.wait = Wait::Help {
                prompt_id,
                timer,
                helps,
                detail,
                progress,
            };
        }
    }

    /// A person has cleared the way: the leg of the current step is driven again.
    fn helped(&mut self, now: SimTime, out: &mut Outputs) {
        let Phase::Run(run) = &self.phase else {
            return;
        };
        let Wait::Help {
            timer,
            helps,
            progress,
            ..
        } = &run.wait
        else {
            return;
        };
        let (timer, helps, progress) = (*timer, *helps, progress.clone());
        let Some(Action::Navigate {
            target, max_speed, ..
        }) = run.plan.steps.get(run.index).map(|s| s.action.clone())
        else {
            return;
        };
        out.cancel_timer(timer);
        self.show("Thank you!", &[], true, out);
        let wait = self.navigate(now, target, max_speed, true, helps, out);
        if let Phase::Run(run) = &mut self.phase {
            run.wait = wait;
            run.progress = progress;
        }
    }

    fn ask(
        &mut self,
        now: SimTime,
        text: &str,
        buttons: Vec<String>,
        ride: Option<(String, i32, i32)>,
        out: &mut Outputs,
    ) -> Wait {
        let prompt_id = self.show(text, &buttons, true, out);
        let timer = self.timer(now.plus_secs(self.cfg.ask_timeout_s), out);
        Wait::Ask {
            prompt_id,
            buttons,
            timer,
            ride,
        }
    }

    /// The current step is done: go on with the next.
    fn step_done(&mut self, now: SimTime, out: &mut Outputs) {
        if let Phase::Run(run) = &mut self.phase {
            run.wait = Wait::Nothing;
            run.index += 1;
        }
        self.advance(now, out);
    }

    /// The plan is over.
    fn finish(&mut self, now: SimTime, run: &Run, out: &mut Outputs) {
        match run.purpose {
            Purpose::Task { booking_id, .. } => {
                self.event(
                    TaskEvent::Done {
                        booking_id,
                        stamp: now,
                        distance_m: self.odometer_m - run.odometer_at_start_m,
                    },
                    out,
                );
                self.go_home(now, None, out);
            }
            Purpose::Home => {
                self.phase = Phase::Idle;
            }
            Purpose::Charge => {
                self.phase = Phase::Charging;
                self.check_charged(out);
            }
        }
    }

    /// Cancels whatever the run is waiting for (navigation goals, timers, teleop driving).
    fn stop_wait(&self, now: SimTime, run: &Run, out: &mut Outputs) {
        match &run.wait {
            Wait::Nothing => {}
            Wait::Nav {
                goal_id,
                timer,
                since,
                odometer_m,
                ..
            } => {
                out.publish(
                    self.keys.nav_goal.clone(),
                    &NavCommand::Cancel { goal_id: *goal_id },
                );
                out.cancel_timer(*timer);
                self.end_leg(&run.purpose, now, (*since, *odometer_m), false, out);
            }
            Wait::Ask { timer, .. } | Wait::Ride { timer, .. } | Wait::Help { timer, .. } => {
                out.cancel_timer(*timer)
            }
            Wait::HandOver { timer, goal, .. } => {
                out.cancel_timer(*timer);
                if let Some(goal_id) = goal {
                    out.publish(
                        self.keys.nav_goal.clone(),
                        &NavCommand::Cancel { goal_id: *goal_id },
                    );
                }
                self.stop_driving(now, out);
            }
        }
    }

    fn stop_driving(&self, now: SimTime, out: &mut Outputs) {
        out.publish(
            self.keys.nav_teleop.clone(),
            &TeleopDrive {
                stamp: now,
                twist: Twist::default(),
                hold_s: 0.0,
            },
        );
    }

    /// Ends the current run early. A task reports `Failed(reason)`; then the robot says `why`
    /// and goes home, or to charge on low battery. A failed trip home leaves the robot idle
    /// where it is.
    fn fail(
        &mut self,
        now: SimTime,
        reason: FailureReason,
        detail: String,
        why: &str,
        out: &mut Outputs,
    ) {
        let Some(run) = self.take_run() else {
            return;
        };
        self.stop_wait(now, &run, out);
        match run.purpose {
            Purpose::Task { booking_id, .. } => {
                out.log(
                    Level::WARN,
                    format!("booking {booking_id} failed ({reason:?}): {detail}"),
                );
                self.event(
                    TaskEvent::Failed {
                        booking_id,
                        stamp: now,
                        reason: reason.clone(),
                        detail,
                        distance_m: self.odometer_m - run.odometer_at_start_m,
                    },
                    out,
                );
                if reason == FailureReason::LowBattery {
                    self.go_charge(now, why, out);
                } else {
                    self.go_home(now, Some(why), out);
                }
            }
            Purpose::Home | Purpose::Charge => {
                if reason == FailureReason::LowBattery {
                    if let Some(d) = self.deferred.take() {
                        self.event(
                            TaskEvent::Failed {
                                booking_id: d.booking_id,
                                stamp: now,
                                reason: FailureReason::LowBattery,
                                detail: detail.clone(),
                                distance_m: 0.0,
                            },
                            out,
                        );
                    }
                }
                if reason == FailureReason::LowBattery && run.purpose == Purpose::Home {
                    return self.go_charge(now, why, out);
                }
                if run.purpose == Purpose::Charge {
                    self.charge_retry_at = Some(now.plus_secs(self.cfg.charge_retry_s));
                }
                let place = if run.purpose == Purpose::Charge {
                    self.cfg.dock().to_string()
                } else {
                    self.cfg.home.clone()
                };
                out.log(
                    Level::WARN,
                    format!("could not get to {place}: {detail}; waiting here"),
                );
                self.show(
                    &format!("I could not get to {place}. {why}"),
                    &[],
                    true,
                    out,
                );
                self.stranded = Some(format!("Could not get to {place}: {detail}"));
                self.start_deferred(now, out);
            }
        }
    }

    fn go_home(&mut self, now: SimTime, why: Option<&str>, out: &mut Outputs) {
        let announce = match why {
            Some(why) => format!("{why} Going home"),
            None => "Going home".to_string(),
        };
        let home = self.cfg.home.clone();
        self.trip(now, &home, &announce, Purpose::Home, out);
    }

    fn go_charge(&mut self, now: SimTime, why: &str, out: &mut Outputs) {
        let dock = self.cfg.dock().to_string();
        self.trip(
            now,
            &dock,
            &format!("{why} Going to charge"),
            Purpose::Charge,
            out,
        );
    }

    fn trip(
        &mut self,
        now: SimTime,
        place: &str,
        announce: &str,
        purpose: Purpose,
        out: &mut Outputs,
    ) {
        match plan_trip(place, announce, self.floor, &self.site) {
            Ok(plan) => self.run(now, purpose, plan, out),
            Err(e) => {
                out.log(Level::ERROR, format!("cannot plan a trip to {place}: {e}"));
                self.phase = Phase::Idle;
                self.stranded = Some(format!("Cannot plan a trip to {place}: {e}"));
            }
        }
    }

    // ---- what the world says -------------------------------------------------------------

    fn on_nav(&mut self, now: SimTime, status: NavStatus, out: &mut Outputs) {
        let Phase::Run(run) = &mut self.phase else {
            return;
        };
        match &mut run.wait {
            Wait::Nav {
                goal_id,
                timer,
                since,
                odometer_m,
                helps,
            } if *goal_id == status.goal_id => {
                let (timer, leg, helps) = (*timer, (*since, *odometer_m), *helps);
                let purpose = run.purpose.clone();
                let why = match status.state {
                    NavState::Progress { .. } => return,
                    NavState::Arrived => {
                        out.cancel_timer(timer);
                        self.end_leg(&purpose, now, leg, true, out);
                        return self.step_done(now, out);
                    }
                    NavState::Blocked {
                        floor,
                        x,
                        y,
                        detail,
                        too_near,
                    } => {
                        let why = format!("blocked at ({x:.1}, {y:.1}) on floor {floor}: {detail}");
                        if too_near && helps < self.cfg.helps_per_leg {
                            // The leg so far is over (not arrived); it is driven again once
                            // a person has cleared the way.
                            out.cancel_timer(timer);
                            self.end_leg(&purpose, now, leg, false, out);
                            return self.ask_help(now, helps + 1, why, out);
                        }
                        why
                    }
                    NavState::Refused { reason } => {
                        format!("navigation refused the goal: {reason}")
                    }
                    NavState::Cancelled => "navigation cancelled the goal".to_string(),
                };
                self.fail(
                    now,
                    FailureReason::BlockedPath,
                    why,
                    "My path is blocked, so I am stopping this task.",
                    out,
                );
            }
            Wait::HandOver { goal, .. } if *goal == Some(status.goal_id) => {
                let text = match status.state {
                    NavState::Progress { .. } => return,
                    NavState::Arrived => "I have arrived where you clicked".to_string(),
                    NavState::Blocked { detail, .. } => format!("I cannot get there: {detail}"),
                    NavState::Refused { reason } => format!("I cannot go there: {reason}"),
                    NavState::Cancelled => return,
                };
                *goal = None;
                self.show(&text, &[], false, out);
            }
            _ => {}
        }
    }

    fn on_press(&mut self, now: SimTime, press: UiPress, out: &mut Outputs) {
        let Phase::Run(run) = &mut self.phase else {
            return;
        };
        if let Wait::Help { prompt_id, .. } = &run.wait {
            if *prompt_id == press.prompt_id && press.button == crate::plan::DONE {
                return self.helped(now, out);
            }
        }
        let Wait::Ask {
            prompt_id,
            buttons,
            timer,
            ride,
        } = &run.wait
        else {
            return;
        };
        if *prompt_id != press.prompt_id || !buttons.contains(&press.button) {
            out.log(
                Level::DEBUG,
                format!(
                    "press of `{}` on prompt {} ignored",
                    press.button, press.prompt_id
                ),
            );
            return;
        }
        out.cancel_timer(*timer);
        match ride.clone() {
            None => self.step_done(now, out),
            Some((elevator, from_floor, to_floor)) => {
                out.publish(
                    self.keys.elevator.clone(),
                    &ElevatorRide::Request {
                        elevator: elevator.clone(),
                        from_floor,
                        to_floor,
                    },
                );
                let text = format!("Riding elevator {elevator} to floor {to_floor}");
                self.show(&text, &[], false, out);
                let timer = self.timer(now.plus_secs(self.cfg.ride_timeout_s), out);
                if let Phase::Run(run) = &mut self.phase {
                    run.progress = text;
                    run.wait = Wait::Ride {
                        elevator,
                        to_floor,
                        timer,
                    };
                }
            }
        }
    }

    fn on_elevator(&mut self, now: SimTime, ride: ElevatorRide, out: &mut Outputs) {
        let ElevatorRide::Arrived { elevator, floor } = ride else {
            return; // our own request, echoed
        };
        let Phase::Run(run) = &self.phase else {
            return;
        };
        if let Wait::Ride {
            elevator: e,
            to_floor,
            timer,
        } = &run.wait
        {
            if *e == elevator && *to_floor == floor {
                out.cancel_timer(*timer);
                self.floor = floor;
                self.last_pose = None;
                if self.deferred.is_some() {
                    if let Phase::Run(run) = &mut self.phase {
                        run.wait = Wait::Nothing;
                    }
                    return self.start_deferred(now, out);
                }
                self.step_done(now, out);
            }
        }
    }

    fn on_timer(&mut self, now: SimTime, id: u64, out: &mut Outputs) {
        let Phase::Run(run) = &self.phase else {
            return;
        };
        let (reason, detail, why) = match &run.wait {
            Wait::Nav { timer, .. } if *timer == id => (
                FailureReason::BlockedPath,
                format!(
                    "navigation did not arrive within {:.0} s",
                    self.cfg.nav_timeout_s
                ),
                "I could not get there in time, so I am stopping this task.",
            ),
            Wait::Help { timer, detail, .. } if *timer == id => (
                FailureReason::BlockedPath,
                format!(
                    "{detail}; nobody cleared the way within {:.0} s",
                    self.cfg.ask_timeout_s
                ),
                "My path is blocked, so I am stopping this task.",
            ),
            Wait::Ask { timer, .. } if *timer == id => (
                FailureReason::NoResponse,
                format!("nobody answered within {:.0} s", self.cfg.ask_timeout_s),
                "Nobody answered, so I am stopping this task.",
            ),
            Wait::Ride {
                timer, to_floor, ..
            } if *timer == id => (
                FailureReason::NoResponse,
                format!(
                    "the elevator ride to floor {to_floor} did not end within {:.0} s",
                    self.cfg.ride_timeout_s
                ),
                "The elevator did not arrive, so I am stopping this task.",
            ),
            Wait::HandOver { timer, goal, .. } if *timer == id => {
                // The slot is over: that is the normal end of the hand-over.
                if let Some(goal_id) = goal {
                    out.publish(
                        self.keys.nav_goal.clone(),
                        &NavCommand::Cancel { goal_id: *goal_id },
                    );
                }
                self.stop_driving(now, out);
                return self.step_done(now, out);
            }
            _ => return, // a timer of a wait that is over
        };
        self.fail(now, reason, detail, why, out);
    }

    fn on_battery(&mut self, now: SimTime, battery: BatteryState, out: &mut Outputs) {
        let charge = battery.charge;
        self.battery = Some(battery);
        if matches!(self.phase, Phase::Charging) {
            return self.check_charged(out);
        }
        if charge >= self.cfg.low_battery {
            return;
        }
        if self.charge_retry_at.is_some_and(|t| now < t) {
            return;
        }
        let why = "My battery is low, so I am stopping and going to charge.";
        let detail = format!(
            "battery at {:.0}% is below the {:.0}% reserve",
            // Rounded down: 14.97 % is "14 %", never "15 % is below the 15 %".
            (charge * 100.0).floor(),
            self.cfg.low_battery * 100.0
        );
        match &self.phase {
            Phase::Run(run) => match run.purpose {
                Purpose::Charge => {}
                Purpose::Task { .. } | Purpose::Home => {
                    self.fail(now, FailureReason::LowBattery, detail, why, out)
                }
            },
            Phase::Idle => {
                self.stranded = None;
                self.go_charge(now, "My battery is low.", out);
            }
            Phase::Charging => {}
        }
    }

    fn check_charged(&mut self, out: &mut Outputs) {
        if let Some(b) = &self.battery {
            if b.charge >= self.cfg.charged {
                out.log(Level::INFO, format!("charged to {:.0}%", b.charge * 100.0));
                self.phase = Phase::Idle;
            }
        }
    }

    fn on_odom(&mut self, odom: Odometry) {
        if odom.floor == self.floor {
            if let Some(prev) = self.last_pose {
                let d = (odom.pose.x - prev.x).hypot(odom.pose.y - prev.y);
                if d <= MAX_ODOM_STEP_M {
                    self.odometer_m += d;
                }
            }
        }
        self.floor = odom.floor;
        self.last_pose = Some(odom.pose);
    }

    fn on_teleop(&mut self, now: SimTime, req: TeleopRequest, out: &mut Outputs) {
        let owner = match &self.phase {
            Phase::Run(run) => match &run.wait {
                Wait::HandOver { user, .. } => Some(user.clone()),
                _ => None,
            },
            _ => None,
        };
        if owner.as_deref() != Some(req.user.as_str()) {
            let why = match owner {
                Some(owner) => format!("the slot belongs to {owner}"),
                None => "no telepresence session is running".to_string(),
            };
            out.log(
                Level::WARN,
                format!("teleop from `{}` ignored: {why}", req.user),
            );
            return;
        }
        let active_goal = match &self.phase {
            Phase::Run(run) => match run.wait {
                Wait::HandOver { goal, .. } => goal,
                _ => None,
            },
            _ => None,
        };
        let mut new_goal = active_goal;
        match req.command {
            Teleop::Drive { twist } => {
                if let Some(goal_id) = active_goal {
                    out.publish(self.keys.nav_goal.clone(), &NavCommand::Cancel { goal_id });
                    new_goal = None;
                }
                out.publish(
                    self.keys.nav_teleop.clone(),
                    &TeleopDrive {
                        stamp: now,
                        twist,
                        hold_s: self.cfg.teleop_hold_s,
                    },
                );
            }
            Teleop::GoTo { floor, x, y } => {
                if floor != self.floor {
                    let text = format!("I can only drive on this floor ({})", self.floor);
                    self.show(&text, &[], false, out);
                } else {
                    let goal_id = self.id();
                    let theta = self.last_pose.map_or(0.0, |p| p.theta);
                    out.publish(
                        self.keys.nav_goal.clone(),
                        &NavCommand::Go {
                            goal_id,
                            target: NavTarget::Pose {
                                floor,
                                pose: Pose { x, y, theta },
                            },
                            max_speed: None,
                            cleared: false,
                        },
                    );
                    new_goal = Some(goal_id);
                }
            }
            Teleop::Say { text } => {
                self.show(&text, &[], true, out);
            }
            Teleop::Camera { .. } => {
                // The interface points the camera in its own camera requests.
            }
            Teleop::Release => {
                if let Some(goal_id) = active_goal {
                    out.publish(self.keys.nav_goal.clone(), &NavCommand::Cancel { goal_id });
                }
                if let Phase::Run(run) = &self.phase {
                    if let Wait::HandOver { timer, .. } = run.wait {
                        out.cancel_timer(timer);
                    }
                }
                self.stop_driving(now, out);
                return self.step_done(now, out);
            }
        }
        if let Phase::Run(run) = &mut self.phase {
            if let Wait::HandOver { goal, .. } = &mut run.wait {
                *goal = new_goal;
            }
        }
    }

    fn on_message(&mut self, now: SimTime, key: &str, payload: &[u8], out: &mut Outputs) {
        let k = &self.keys;
        let result = if key == k.command {
            decode(key, payload).map(|m| self.on_command(now, m, out))
        } else if key == k.nav_status {
            decode(key, payload).map(|m| self.on_nav(now, m, out))
        } else if key == k.ui_press {
            decode(key, payload).map(|m| self.on_press(now, m, out))
        } else if key == k.elevator {
            decode(key, payload).map(|m| self.on_elevator(now, m, out))
        } else if key == k.battery {
            decode(key, payload).map(|m| self.on_battery(now, m, out))
        } else if key == k.odom {
            decode(key, payload).map(|m| self.on_odom(m))
        } else if key == k.teleop {
            decode(key, payload).map(|m| self.on_teleop(now, m, out))
        } else {
            Ok(())
        };
        if let Err(e) = result {
            out.log(Level::WARN, e.to_string());
        }
    }
}

impl Core for BehaviorPlanner {
    fn name(&self) -> (&str, &str) {
        ("behavior-planner", &self.cfg.robot)
    }

    fn declarations(&self) -> Declarations {
        let k = &self.keys;
        Declarations {
            subscriptions: vec![
                k.command.clone(),
                k.nav_status.clone(),
                k.ui_press.clone(),
                k.elevator.clone(),
                k.battery.clone(),
                k.odom.clone(),
                k.teleop.clone(),
            ],
            ..Declarations::default()
        }
    }

    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        match input {
            Input::Start => {
                // Ids from the start time, so that a restarted planner does not reuse the
                // goal and prompt ids of its previous life.
                self.next_id = (now.0.max(0) as u64).saturating_mul(1000) + 1;
                out.timer(STATUS_TIMER, now.plus_secs(self.cfg.status_period_s));
                return self.publish_status(now, true, out);
            }
            Input::Message { key, payload } => self.on_message(now, &key, &payload, out),
            Input::Timer { id: STATUS_TIMER } => {
                out.timer(STATUS_TIMER, now.plus_secs(self.cfg.status_period_s));
                return self.publish_status(now, true, out);
            }
            Input::Timer { id } => self.on_timer(now, id, out),
            Input::Stop => {
                if let Some(run) = self.take_run() {
                    self.stop_wait(now, &run, out);
                }
            }
            _ => {}
        }
        self.publish_status(now, false, out);
    }
}

#[cfg(test)]
#[path = "core_tests.rs"]
mod tests;
