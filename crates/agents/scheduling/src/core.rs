//! The scheduling agent's logic, with no I/O.
//!
//! It keeps every accepted booking that is not over yet ("active"), the robots it can give them
//! to (online while their robot manager's liveliness token is up), where each robot is and its
//! battery charge (from the robot states), and each robot's travel-time table (the map's, fitted
//! to the robot's recorded navigation legs: [`Calibration`]). Every change — a booking, a
//! cancel, a task that ends or overruns, a robot that comes or goes, a new travel-time fit —
//! rebuilds one scheduling instance over all robots and all active bookings and solves it with
//! the exact solver (the heuristic backs it up if the exact one runs out of time). A request is
//! placed with `umr_schedule::advice::place_request` (it fits with every accepted booking, or
//! the bookings it collides with and the earliest times it would fit); a schedule that became
//! impossible loses the fewest bookings `umr_schedule::advice::fewest_to_abandon` finds, and
//! their owners are told why. A booking is answered `fits` only once the KBase has durably
//! stored it; book and cancel requests are handled one at a time so that two requests never
//! take the same slot.
//!
//! Times in an instance are whole seconds from "now"; a robot that is executing a task becomes
//! free where that task ends, when it is expected to end (its plan, or later if it overran).
//!
//! One instance has one travel matrix, while each robot has its own: the instance uses the
//! entry-wise slowest table of all robots (so no robot is planned to arrive sooner than it can),
//! and once tasks are placed, each robot's sequence is timed again with its own table (its tasks
//! as early as their windows allow; never later than the solved times, so nothing that fitted
//! stops fitting). The published plans and the quotes carry those per-robot times.

use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::time::{Duration, Instant};

use serde::Deserialize;
use umr_agent::{Core, Declarations, Input, Outputs, QueryId, RequestId};
use umr_msgs::kbase::{
    self, Assignment, Booking, BookingChange, BookingFilter, BookingRecord, CreateBooking,
    GetBooking, KbaseReply, KbaseRequest, ListBookings, TravelFit, UpdateBooking,
};
use umr_msgs::{
    decode, keys, BookingEvent, BookingRequest, BookingStatus, CancelRefusal, CancelReply,
    CancelRequest, FailureReason, PlannedCharge, PlannedTask, QuoteReply, RobotPlan, RobotState,
    SimTime, TaskEvent, TaskSpec,
};
use umr_schedule::advice::{self, AdviceError, RequestAnswer};
use umr_schedule::{
    Battery, ChargeStop, Instance, Limits, Objective, Robot, SolverKind, Status, Task,
};

use crate::tasks::{self, Durations};
use crate::travel::{Calibration, TravelTable};

mod solve;

/// A robot the scheduler may give tasks to.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSetup {
    pub id: String,
    /// Its home: where it is assumed to be until its state says otherwise, and where it charges.
    pub dock: String,
}

/// How the schedule keeps the robots' batteries above their reserve (`[agents.scheduling.
/// battery]`). Charges are fractions of a full battery, as the robots report them. The rates
/// default to the sim's battery (1e-4 per metre driven at 0.6 m/s plus 0.125 per hour of
/// electronics; 0.5 per hour on the dock, less that drain).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BatteryModel {
    /// Plan charge stops from the charge the robots report (off: batteries are left to the
    /// robots, which go to charge by themselves when low).
    pub enabled: bool,
    /// The charge a robot keeps at all times (at least the planner's `min_start_battery`).
    pub reserve: f64,
    /// What a charge stop charges to (the planner's `charged`).
    pub capacity: f64,
    /// Used per second of driving between tasks.
    pub drive_per_s: f64,
    /// Used per second of a task.
    pub task_per_s: f64,
    /// Gained per second on the dock.
    pub charge_per_s: f64,
    /// A robot's charge moving this far from the one its schedule was made with reschedules
    /// (checked with the overruns).
    pub replan_delta: f64,
}

impl Default for BatteryModel {
    fn default() -> Self {
        BatteryModel {
            enabled: true,
            reserve: 0.3,
            capacity: 0.95,
            drive_per_s: 1.0e-4,
            task_per_s: 5.0e-5,
            charge_per_s: 1.0e-4,
            replan_delta: 0.05,
        }
    }
}

impl BatteryModel {
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("reserve", self.reserve),
            ("capacity", self.capacity),
            ("drive_per_s", self.drive_per_s),
            ("task_per_s", self.task_per_s),
            ("charge_per_s", self.charge_per_s),
            ("replan_delta", self.replan_delta),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(format!("battery.{name} must be finite and >= 0, got {v}"));
            }
        }
        if !(self.reserve <= self.capacity && self.capacity <= 1.0) {
            return Err(format!(
                "battery: 0 <= reserve ({}) <= capacity ({}) <= 1 does not hold",
                self.reserve, self.capacity
            ));
        }
        if self.charge_per_s <= 0.0 {
            return Err("battery.charge_per_s must be > 0".into());
        }
        Ok(())
    }
}

/// The agent's settings (`[agents.scheduling]` in the system config).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// The soonest a task may start after it is booked, seconds.
    pub lead_s: i64,
    /// How far ahead "as soon as possible" may go, seconds.
    pub asap_horizon_s: i64,
    /// Time limit of one solve, seconds.
    pub solve_time_limit_s: f64,
    /// How many start times to propose when a request does not fit.
    pub proposals: usize,
    /// Proposed start times lie on this grid (the web's 10-minute steps), seconds.
    pub proposal_step_s: i64,
    /// How far ahead to look for proposals, seconds.
    pub proposal_horizon_s: i64,
    /// How often to look for overrunning tasks, seconds of sim time.
    pub overrun_check_s: i64,
    /// How often every plan is published again (for late subscribers), seconds of sim time.
    pub plan_republish_s: i64,
    /// How often to ask the KBase for new travel-time fits once robots have driven new legs,
    /// seconds of sim time.
    pub fit_refresh_s: i64,
    /// How long to wait for the KBase, ms.
    pub kbase_timeout_ms: u64,
    /// How long a robot that went offline keeps its tasks before they are moved, seconds.
    pub offline_grace_s: i64,
    pub durations: Durations,
    pub battery: BatteryModel,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            lead_s: 30,
            asap_horizon_s: 4 * 3600,
            solve_time_limit_s: 1.0,
            proposals: 3,
            proposal_step_s: 600,
            proposal_horizon_s: 8 * 3600,
            overrun_check_s: 30,
            plan_republish_s: 10,
            fit_refresh_s: 30,
            kbase_timeout_ms: 5_000,
            offline_grace_s: 60,
            durations: Durations::default(),
            battery: BatteryModel::default(),
        }
    }
}

impl Settings {
    pub fn validate(&self) -> Result<(), String> {
        self.battery.validate()?;
        if !(self.solve_time_limit_s.is_finite() && self.solve_time_limit_s > 0.0) {
            return Err(format!(
                "solve_time_limit_s must be > 0, got {}",
                self.solve_time_limit_s
            ));
        }
        for (name, v) in [
            ("overrun_check_s", self.overrun_check_s),
            ("plan_republish_s", self.plan_republish_s),
            ("fit_refresh_s", self.fit_refresh_s),
        ] {
            if v <= 0 {
                return Err(format!("{name} must be > 0, got {v}"));
            }
        }
        Ok(())
    }
}

/// A booking that is not over yet.
#[derive(Debug, Clone, PartialEq)]
struct Active {
    id: u64,
    user: String,
    spec: TaskSpec,
    window: (SimTime, SimTime),
    /// On its robot (with that robot's travel times), seconds.
    duration_s: i64,
    start_loc: usize,
    end_loc: usize,
    /// Current assignment: robot and planned start.
    robot: Option<String>,
    planned_start: Option<SimTime>,
    /// Set once the robot accepted it: it is fixed to that robot from then on.
    executing_since: Option<SimTime>,
}

impl Active {
    fn planned_end(&self) -> Option<SimTime> {
        self.planned_start
            .map(|s| s.plus_secs(self.duration_s as f64))
    }
}

#[derive(Debug, Clone)]
struct RobotInfo {
    location: usize,
    dock: usize,
    /// The charge its latest state reported.
    battery: Option<f64>,
    /// The charge its current schedule was made with.
    planned_battery: Option<f64>,
    online: bool,
    /// When it was last seen going offline (or when the agent started, before its first
    /// liveliness news). Within the grace period it keeps its tasks: a robot manager that
    /// restarts must not scatter the robot's schedule.
    offline_since: Option<SimTime>,
}

/// A request not yet answered.
#[derive(Debug, Clone)]
enum Op {
    Quote(BookingRequest),
    Book(BookingRequest),
    Cancel(CancelRequest),
}

/// What a `get` to the KBase was for.
#[derive(Debug, Clone)]
enum Pending {
    Load,
    Create {
        query: QueryId,
        active: Active,
        moves: Vec<Move>,
        charges: BTreeMap<String, Vec<PlannedCharge>>,
    },
    CancelLookup {
        query: QueryId,
        req: CancelRequest,
    },
    CancelWrite {
        query: QueryId,
        booking_id: u64,
        was_executing: bool,
    },
    /// A status change of an existing booking; its event goes out once it is stored.
    Update {
        event: BookingEvent,
    },
    /// Every robot's travel-time fit.
    Fits,
}

/// A new assignment of an active booking.
#[derive(Debug, Clone, PartialEq)]
struct Move {
    booking_id: u64,
    robot: String,
    start: SimTime,
    duration_s: i64,
}

/// Where every task of an instance went, timed on each robot's own travel table.
#[derive(Debug, Clone, Default)]
struct Placement {
    /// Task key → (robot, start, duration on that robot).
    tasks: BTreeMap<Key, (String, SimTime, i64)>,
    /// Each robot's charge stops.
    charges: BTreeMap<String, Vec<PlannedCharge>>,
}

/// The outcome of one solve.
enum Fit {
    Placed(Placement),
    /// No schedule exists (or none was found in time).
    Impossible(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Key {
    Booking(u64),
    New,
}

impl Key {
    fn id(self) -> String {
        match self {
            Key::Booking(b) => format!("b{b}"),
            Key::New => "new".to_string(),
        }
    }
}

/// The candidate request being evaluated.
#[derive(Debug, Clone)]
struct Candidate {
    spec: TaskSpec,
    window: (SimTime, SimTime),
    /// With the slowest robot's travel times, seconds.
    duration_s: i64,
    start_loc: usize,
    end_loc: usize,
}

/// A scheduling instance built from the agent's state, and what its tasks stand for.
struct Built {
    /// The travel table the instance uses: the slowest of its robots'.
    table: TravelTable,
    inst: Instance,
    keys: Vec<Key>,
    specs: Vec<TaskSpec>,
}

impl Built {
    fn push(
        &mut self,
        key: Key,
        window_s: [i64; 2],
        duration_s: i64,
        start: usize,
        end: usize,
        spec: &TaskSpec,
    ) {
        self.inst.tasks.push(Task {
            id: key.id(),
            window_s,
            duration_s,
            start,
            end,
            fixed: None,
        });
        self.keys.push(key);
        self.specs.push(spec.clone());
    }

    fn push_request(&mut self, task: Task, spec: &TaskSpec) {
        self.inst.tasks.push(task);
        self.keys.push(Key::New);
        self.specs.push(spec.clone());
    }
}

/// Why a request could not be evaluated against the current bookings.
enum Refused {
    Reply(QuoteReply),
    /// The accepted bookings themselves no longer fit: reschedule first.
    NeedsReplan,
}

const TIMER_OVERRUN: u64 = 1;
const TIMER_REPUBLISH: u64 = 2;
const TIMER_RELOAD: u64 = 3;
const TIMER_GRACE: u64 = 4;
const TIMER_FIT: u64 = 5;

pub struct SchedulingCore {
    cal: Calibration,
    settings: Settings,
    robots: BTreeMap<String, RobotInfo>,
    active: BTreeMap<u64, Active>,
    /// Each robot's charge stops of the current schedule.
    charges: BTreeMap<String, Vec<PlannedCharge>>,
    loaded: bool,
    queue: VecDeque<(QueryId, Op)>,
    /// A book or cancel waiting for the KBase: nothing else is booked meanwhile.
    busy: bool,
    pending: HashMap<RequestId, Pending>,
    next_request: u64,
    /// A robot drove a leg since the fits were last asked for.
    fits_stale: bool,
}

impl SchedulingCore {
    pub fn new(travel: TravelTable, robots: &[RobotSetup], settings: Settings) -> Self {
        let ids: Vec<String> = robots.iter().map(|r| r.id.clone()).collect();
        let robots_info = robots
            .iter()
            .map(|r| {
                let dock = travel.index(&r.dock).unwrap_or(0);
                (
                    r.id.clone(),
                    RobotInfo {
                        location: dock,
                        dock,
                        battery: None,
                        planned_battery: None,
                        online: false,
                        offline_since: None,
                    },
                )
            })
            .collect();
        SchedulingCore {
            cal: Calibration::new(travel, &ids),
            settings,
            robots: robots_info,
            active: BTreeMap::new(),
            charges: BTreeMap::new(),
            loaded: false,
            queue: VecDeque::new(),
            busy: false,
            pending: HashMap::new(),
            next_request: 0,
            fits_stale: true,
        }
    }

    /// The travel-time fit the robot's table comes from, once the KBase sent one.
    pub fn travel_fit(&self, robot: &str) -> Option<&TravelFit> {
        self.cal.fit(robot)
    }

    /// A robot with tasks whose reported charge differs from the one its schedule was made
    /// with by more than `battery.replan_delta` (a schedule made on a full battery may need a
    /// charge stop now), said as a cause of rescheduling.
    fn battery_drifted(&self) -> Option<String> {
        let bm = &self.settings.battery;
        if !bm.enabled {
            return None;
        }
        self.robots.iter().find_map(|(id, r)| {
            let has_tasks = self
                .active
                .values()
                .any(|a| a.robot.as_deref() == Some(id.as_str()));
            let drifted = match (r.battery, r.planned_battery) {
                (Some(b), Some(p)) => (b - p).abs() > bm.replan_delta,
                (Some(_), None) => true,
                _ => false,
            };
            let charge = r.battery?;
            (has_tasks && drifted).then(|| format!("{id}'s battery is at {:.0}%", charge * 100.0))
        })
    }

    /// Whether a robot may be given tasks: online, or offline for less than the grace period.
    fn schedulable(&self, r: &RobotInfo, now: SimTime) -> bool {
        r.online
            || r.offline_since
                .is_some_and(|t| now.secs_since(t) < self.settings.offline_grace_s as f64)
    }

    fn kbase(&mut self, out: &mut Outputs, req: KbaseRequest, why: Pending) {
        self.next_request += 1;
        let id = RequestId(self.next_request);
        out.0.push(umr_agent::Output::Get {
            request: id,
            selector: keys::kbase(req.suffix()),
            payload: req.body(),
            timeout_ms: self.settings.kbase_timeout_ms,
        });
        self.pending.insert(id, why);
    }

    fn ask_fits(&mut self, out: &mut Outputs) {
        self.fits_stale = false;
        let req = KbaseRequest::FitLegs(self.cal.request());
        self.kbase(out, req, Pending::Fits);
    }

    // ----- applying schedules -----

    fn abandon(&mut self, id: u64, why: &str, now: SimTime, out: &mut Outputs) {
        let Some(a) = self.active.remove(&id) else {
            return;
        };
        let detail = format!("abandoned: {why}");
        let change = BookingChange::Aborted {
            reason: FailureReason::Aborted,
            detail: detail.clone(),
            actual_end: None,
            distance_m: None,
        };
        let event = BookingEvent {
            booking_id: id,
            user: a.user.clone(),
            status: BookingStatus::Aborted,
            robot: a.robot.clone(),
            planned_start: a.planned_start,
            planned_end: a.planned_end(),
            detail: Some(detail),
            stamp: now,
        };
        self.kbase(
            out,
            KbaseRequest::UpdateBooking(UpdateBooking {
                booking_id: id,
                stamp: Some(now),
                change,
            }),
            Pending::Update { event },
        );
    }

    fn apply(&mut self, moves: Vec<Move>, now: SimTime, out: &mut Outputs) {
        for m in moves {
            let Some(a) = self.active.get_mut(&m.booking_id) else {
                continue;
            };
            a.robot = Some(m.robot.clone());
            a.planned_start = Some(m.start);
            a.duration_s = m.duration_s;
            let end = m.start.plus_secs(a.duration_s as f64);
            let event = BookingEvent {
                booking_id: a.id,
                user: a.user.clone(),
                status: BookingStatus::Scheduled,
                robot: Some(m.robot.clone()),
                planned_start: Some(m.start),
                planned_end: Some(end),
                detail: None,
                stamp: now,
            };
            let change = BookingChange::Scheduled {
                assignment: Assignment {
                    robot: m.robot,
                    planned_start: m.start,
                    planned_end: end,
                },
            };
            self.kbase(
                out,
                KbaseRequest::UpdateBooking(UpdateBooking {
                    booking_id: m.booking_id,
                    stamp: Some(now),
                    change,
                }),
                Pending::Update { event },
            );
        }
    }

    fn plans(&self, now: SimTime) -> Vec<RobotPlan> {
        self.robots
            .keys()
            .map(|robot| {
                let mut tasks: Vec<PlannedTask> = self
                    .active
                    .values()
                    .filter(|a| a.robot.as_deref() == Some(robot.as_str()))
                    .filter_map(|a| {
                        Some(PlannedTask {
                            booking_id: a.id,
                            user: a.user.clone(),
                            spec: a.spec.clone(),
                            start: a.planned_start?,
                            end: a.planned_end()?,
                            start_location: self.cal.nominal().names()[a.start_loc].clone(),
                            end_location: self.cal.nominal().names()[a.end_loc].clone(),
                        })
                    })
                    .collect();
                tasks.sort_by_key(|t| (t.start, t.booking_id));
                let charges = self
                    .charges
                    .get(robot)
                    .map(|cs| cs.iter().filter(|c| c.end > now).cloned().collect())
                    .unwrap_or_default();
                RobotPlan {
                    robot: robot.clone(),
                    stamp: now,
                    tasks,
                    charges,
                }
            })
            .collect()
    }

    /// Publishes (and stores) every robot's plan, just made with the robots' latest charges.
    fn publish_plans(&mut self, now: SimTime, out: &mut Outputs) {
        for r in self.robots.values_mut() {
            r.planned_battery = r.battery;
        }
        for plan in self.plans(now) {
            out.publish(keys::schedule(&plan.robot), &plan);
            self.next_request += 1;
            // Stored for the record; nothing waits on it.
            out.0.push(umr_agent::Output::Get {
                request: RequestId(self.next_request),
                selector: keys::kbase(kbase::SCHEDULE_SET),
                payload: umr_msgs::encode(&plan),
                timeout_ms: self.settings.kbase_timeout_ms,
            });
        }
    }

    // ----- requests -----

    fn pump(&mut self, now: SimTime, out: &mut Outputs) {
        while self.loaded && !self.busy {
            let Some((query, op)) = self.queue.pop_front() else {
                return;
            };
            match op {
                Op::Quote(req) => {
                    let reply = match self.evaluate_now(&req, now, out) {
                        Ok((_, placed)) => match placed.tasks.get(&Key::New) {
                            Some((robot, start, d)) => QuoteReply::Fits {
                                booking_id: None,
                                robot: robot.clone(),
                                start: *start,
                                end: start.plus_secs(*d as f64),
                            },
                            None => Self::unplaced(),
                        },
                        Err(r) => r,
                    };
                    out.reply_once(query, keys::SCHEDULING_QUOTE, &reply);
                }
                Op::Book(req) => match self.evaluate_now(&req, now, out) {
                    Ok((c, placed)) => {
                        let Some((robot, start, duration_s)) = placed.tasks.get(&Key::New).cloned()
                        else {
                            out.reply_once(query, keys::SCHEDULING_BOOK, &Self::unplaced());
                            continue;
                        };
                        let end = start.plus_secs(duration_s as f64);
                        let moves = self.moves(&placed);
                        let active = Active {
                            id: 0,
                            user: req.user.clone(),
                            spec: req.spec.clone(),
                            window: c.window,
                            duration_s,
                            start_loc: c.start_loc,
                            end_loc: c.end_loc,
                            robot: Some(robot.clone()),
                            planned_start: Some(start),
                            executing_since: None,
                        };
                        let create = CreateBooking {
                            user: req.user,
                            spec: req.spec,
                            when: req.when,
                            window_start: c.window.0,
                            window_end: c.window.1,
                            schedule: Some(Assignment {
                                robot,
                                planned_start: start,
                                planned_end: end,
                            }),
                            stamp: Some(now),
                        };
                        self.busy = true;
                        self.kbase(
                            out,
                            KbaseRequest::CreateBooking(create),
                            Pending::Create {
                                query,
                                active,
                                moves,
                                charges: placed.charges,
                            },
                        );
                    }
                    Err(reply) => out.reply_once(query, keys::SCHEDULING_BOOK, &reply),
                },
                Op::Cancel(req) => self.cancel(query, req, now, out),
            }
        }
    }

    fn unplaced() -> QuoteReply {
        QuoteReply::DoesNotFit {
            reason: "the scheduler placed every booking but this one; ask again".into(),
            conflicts: Vec::new(),
            proposals: Vec::new(),
        }
    }

    fn cancel(&mut self, query: QueryId, req: CancelRequest, now: SimTime, out: &mut Outputs) {
        let Some(a) = self.active.get(&req.booking_id) else {
            // Not active here: ask the KBase whether it exists and is over, or is unknown.
            self.busy = true;
            self.kbase(
                out,
                KbaseRequest::GetBooking(GetBooking {
                    booking_id: req.booking_id,
                }),
                Pending::CancelLookup { query, req },
            );
            return;
        };
        if a.user != req.user && !req.admin {
            let reply = CancelReply::Refused {
                error: format!("booking #{} is not yours", req.booking_id),
                kind: CancelRefusal::Forbidden,
            };
            out.reply_once(query, keys::SCHEDULING_CANCEL, &reply);
            return;
        }
        let was_executing = a.executing_since.is_some();
        let detail = if req.admin && a.user != req.user {
            format!("cancelled by the administrator {}", req.user)
        } else {
            "cancelled by the user".to_string()
        };
        self.busy = true;
        self.kbase(
            out,
            KbaseRequest::UpdateBooking(UpdateBooking {
                booking_id: req.booking_id,
                stamp: Some(now),
                change: BookingChange::Cancelled {
                    detail,
                    actual_end: was_executing.then_some(now),
                    distance_m: None,
                },
            }),
            Pending::CancelWrite {
                query,
                booking_id: req.booking_id,
                was_executing,
            },
        );
    }

    fn on_kbase_reply(&mut self, why: Pending, payload: &[u8], now: SimTime, out: &mut Outputs) {
        match why {
            Pending::Load => match decode::<KbaseReply<Vec<Booking>>>("kbase", payload)
                .map_err(|e| e.to_string())
                .and_then(|r| r.into_result().map_err(|e| e.to_string()))
            {
                Ok(bookings) => {
                    self.load(bookings);
                    self.loaded = true;
                    out.log(
                        tracing::Level::INFO,
                        format!("loaded {} active bookings", self.active.len()),
                    );
                    self.replan(now, "the scheduler restarted", out);
                }
                Err(e) => {
                    out.log(tracing::Level::WARN, format!("cannot load bookings: {e}"));
                    out.timer(TIMER_RELOAD, now.plus_secs(2.0));
                }
            },
            Pending::Create {
                query,
                mut active,
                moves,
                charges,
            } => {
                self.busy = false;
                match decode::<KbaseReply<Booking>>("kbase", payload)
                    .map_err(|e| e.to_string())
                    .and_then(|r| r.into_result().map_err(|e| e.to_string()))
                {
                    Ok(stored) => {
                        active.id = stored.id;
                        let reply = QuoteReply::Fits {
                            booking_id: Some(stored.id),
                            robot: active.robot.clone().unwrap_or_default(),
                            start: active.planned_start.unwrap_or(now),
                            end: active.planned_end().unwrap_or(now),
                        };
                        out.publish(
                            keys::BOOKING_EVENTS,
                            &BookingEvent {
                                booking_id: stored.id,
                                user: active.user.clone(),
                                status: BookingStatus::Scheduled,
                                robot: active.robot.clone(),
                                planned_start: active.planned_start,
                                planned_end: active.planned_end(),
                                detail: None,
                                stamp: now,
                            },
                        );
                        self.active.insert(stored.id, active);
                        self.charges = charges;
                        self.apply(moves, now, out);
                        self.publish_plans(now, out);
                        out.reply_once(query, keys::SCHEDULING_BOOK, &reply);
                    }
                    Err(e) => {
                        let reply = QuoteReply::Invalid {
                            error: format!("the booking could not be stored: {e}"),
                        };
                        out.reply_once(query, keys::SCHEDULING_BOOK, &reply);
                    }
                }
            }
            Pending::CancelLookup { query, req } => {
                self.busy = false;
                let reply = match decode::<KbaseReply<BookingRecord>>("kbase", payload) {
                    Ok(KbaseReply::Ok(rec)) => {
                        if rec.booking.user != req.user && !req.admin {
                            CancelReply::Refused {
                                error: format!("booking #{} is not yours", req.booking_id),
                                kind: CancelRefusal::Forbidden,
                            }
                        } else {
                            CancelReply::Refused {
                                error: format!(
                                    "booking #{} is already {:?}",
                                    req.booking_id, rec.booking.status
                                )
                                .to_lowercase(),
                                kind: CancelRefusal::AlreadyOver,
                            }
                        }
                    }
                    Ok(KbaseReply::Error(e)) if e.kind == kbase::KbaseErrorKind::NotFound => {
                        CancelReply::Refused {
                            error: format!("there is no booking #{}", req.booking_id),
                            kind: CancelRefusal::NotFound,
                        }
                    }
                    Ok(KbaseReply::Error(e)) => CancelReply::Refused {
                        error: e.to_string(),
                        kind: CancelRefusal::Unavailable,
                    },
                    Err(e) => CancelReply::Refused {
                        error: e.to_string(),
                        kind: CancelRefusal::Unavailable,
                    },
                };
                out.reply_once(query, keys::SCHEDULING_CANCEL, &reply);
            }
            Pending::CancelWrite {
                query,
                booking_id,
                was_executing,
            } => {
                self.busy = false;
                match decode::<KbaseReply<Booking>>("kbase", payload)
                    .map_err(|e| e.to_string())
                    .and_then(|r| r.into_result().map_err(|e| e.to_string()))
                {
                    Ok(stored) => {
                        let a = self.active.remove(&booking_id);
                        out.publish(
                            keys::BOOKING_EVENTS,
                            &BookingEvent {
                                booking_id,
                                user: stored.user.clone(),
                                status: BookingStatus::Cancelled,
                                robot: a.as_ref().and_then(|a| a.robot.clone()),
                                planned_start: a.as_ref().and_then(|a| a.planned_start),
                                planned_end: a.as_ref().and_then(|a| a.planned_end()),
                                detail: stored.failure_detail.clone(),
                                stamp: now,
                            },
                        );
                        self.replan(now, &format!("booking #{booking_id} was cancelled"), out);
                        out.reply_once(
                            query,
                            keys::SCHEDULING_CANCEL,
                            &CancelReply::Cancelled {
                                booking_id,
                                was_executing,
                            },
                        );
                    }
                    Err(e) => out.reply_once(
                        query,
                        keys::SCHEDULING_CANCEL,
                        &CancelReply::Refused {
                            error: format!("the cancel could not be stored: {e}"),
                            kind: CancelRefusal::Unavailable,
                        },
                    ),
                }
            }
            Pending::Fits => match decode::<KbaseReply<Vec<TravelFit>>>("kbase", payload)
                .map_err(|e| e.to_string())
                .and_then(|r| r.into_result().map_err(|e| e.to_string()))
            {
                Ok(fits) => {
                    let summary: Vec<String> = fits
                        .iter()
                        .map(|f| {
                            format!(
                                "{} {:?} {:.2} m/s + {:.1} s",
                                f.robot, f.method, f.speed_mps, f.intercept_s
                            )
                        })
                        .collect();
                    if self.cal.update(fits) {
                        out.log(
                            tracing::Level::INFO,
                            format!("travel times refitted: {}", summary.join("; ")),
                        );
                        if self.loaded {
                            let cause = "the robots' travel times were refitted from their legs";
                            self.replan(now, cause, out);
                        }
                    }
                }
                Err(e) => {
                    out.log(
                        tracing::Level::WARN,
                        format!("cannot get the travel-time fits: {e}"),
                    );
                    self.fits_stale = true;
                }
            },
            Pending::Update { event } => {
                if matches!(
                    decode::<KbaseReply<Booking>>("kbase", payload),
                    Ok(KbaseReply::Ok(_))
                ) {
                    out.publish(keys::BOOKING_EVENTS, &event);
                } else {
                    out.log(
                        tracing::Level::WARN,
                        format!(
                            "the KBase did not store {:?} of booking #{}",
                            event.status, event.booking_id
                        ),
                    );
                }
            }
        }
    }

    fn load(&mut self, bookings: Vec<Booking>) {
        for b in bookings {
            if b.status.is_final() {
                continue;
            }
            let table = match &b.robot {
                Some(r) => self.cal.robot(r),
                None => self.cal.slowest(),
            };
            let Ok((start_loc, end_loc, duration_s)) =
                tasks::shape(&b.spec, table, &self.settings.durations)
            else {
                continue;
            };
            let executing = b.status == BookingStatus::Executing;
            self.active.insert(
                b.id,
                Active {
                    id: b.id,
                    user: b.user,
                    spec: b.spec,
                    window: (b.window_start, b.window_end),
                    duration_s,
                    start_loc,
                    end_loc,
                    robot: b.robot,
                    planned_start: b.planned_start,
                    executing_since: if executing {
                        Some(b.actual_start.or(b.planned_start).unwrap_or(b.updated))
                    } else {
                        None
                    },
                },
            );
        }
    }

    fn on_task_event(&mut self, robot: &str, ev: TaskEvent, now: SimTime, out: &mut Outputs) {
        match ev {
            TaskEvent::Accepted { booking_id, stamp } => {
                if let Some(a) = self.active.get_mut(&booking_id) {
                    a.executing_since = Some(stamp);
                    a.robot = Some(robot.to_string());
                    if a.planned_start.is_none() {
                        a.planned_start = Some(stamp);
                    }
                }
            }
            TaskEvent::Done { booking_id, .. } | TaskEvent::Failed { booking_id, .. } => {
                self.fits_stale = true;
                let done = matches!(ev, TaskEvent::Done { .. });
                if let Some(a) = self.active.remove(&booking_id) {
                    if done {
                        if let Some(r) = self.robots.get_mut(robot) {
                            r.location = a.end_loc;
                        }
                    }
                    self.replan(now, &format!("booking #{booking_id} ended"), out);
                }
            }
            // The executing manager records the leg; the next fit refresh picks it up.
            TaskEvent::Leg { .. } => self.fits_stale = true,
            TaskEvent::Step { .. } => {}
        }
    }
}

impl Core for SchedulingCore {
    fn name(&self) -> (&str, &str) {
        ("scheduling", "main")
    }

    fn declarations(&self) -> Declarations {
        Declarations {
            subscriptions: vec![
                keys::ALL_ROBOT_STATES.to_string(),
                keys::ALL_TASK_EVENTS.to_string(),
            ],
            queryables: vec![
                keys::SCHEDULING_QUOTE.to_string(),
                keys::SCHEDULING_BOOK.to_string(),
                keys::SCHEDULING_CONFIRM.to_string(),
                keys::SCHEDULING_CANCEL.to_string(),
            ],
            liveliness_subscriptions: vec![keys::ALL_ROBOT_MANAGERS_ALIVE.to_string()],
        }
    }

    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        match input {
            Input::Start => {
                for r in self.robots.values_mut() {
                    if !r.online {
                        r.offline_since = Some(now);
                    }
                }
                out.timer(
                    TIMER_GRACE,
                    now.plus_secs(self.settings.offline_grace_s as f64 + 1.0),
                );
                self.kbase(
                    out,
                    KbaseRequest::ListBookings(ListBookings {
                        user: None,
                        filter: BookingFilter::Current,
                        limit: None,
                    }),
                    Pending::Load,
                );
                out.timer(
                    TIMER_OVERRUN,
                    now.plus_secs(self.settings.overrun_check_s as f64),
                );
                out.timer(
                    TIMER_REPUBLISH,
                    now.plus_secs(self.settings.plan_republish_s as f64),
                );
                self.ask_fits(out);
                out.timer(TIMER_FIT, now.plus_secs(self.settings.fit_refresh_s as f64));
            }
            Input::Query { id, key, payload } => {
                let op = match key.as_str() {
                    keys::SCHEDULING_QUOTE => {
                        decode::<BookingRequest>(&key, &payload).map(Op::Quote)
                    }
                    keys::SCHEDULING_BOOK | keys::SCHEDULING_CONFIRM => {
                        decode::<BookingRequest>(&key, &payload).map(Op::Book)
                    }
                    keys::SCHEDULING_CANCEL => match decode::<CancelRequest>(&key, &payload) {
                        Ok(req) => Ok(Op::Cancel(req)),
                        Err(e) => {
                            let reply = CancelReply::Refused {
                                error: e.to_string(),
                                kind: CancelRefusal::NotFound,
                            };
                            out.reply_once(id, key, &reply);
                            return;
                        }
                    },
                    _ => {
                        out.0.push(umr_agent::Output::ReplyDone { query: id });
                        return;
                    }
                };
                match op {
                    Ok(op) => {
                        self.queue.push_back((id, op));
                        self.pump(now, out);
                    }
                    Err(e) => out.reply_once(
                        id,
                        key,
                        &QuoteReply::Invalid {
                            error: e.to_string(),
                        },
                    ),
                }
            }
            Input::Reply {
                request, payload, ..
            } => {
                if let Some(why) = self.pending.remove(&request) {
                    self.on_kbase_reply(why, &payload, now, out);
                    self.pump(now, out);
                }
            }
            Input::RequestDone { request } => {
                // A request that finished without any reply: the KBase did not answer.
                if let Some(why) = self.pending.remove(&request) {
                    let unavailable =
                        br#"{"error":{"kind":"storage","detail":"the KBase did not answer"}}"#;
                    self.on_kbase_reply(why, unavailable, now, out);
                    self.pump(now, out);
                }
            }
            Input::Message { key, payload } => {
                let Some(robot) = keys::robot_id_of(&key).map(str::to_string) else {
                    return;
                };
                if !self.robots.contains_key(&robot) {
                    return;
                }
                if key.ends_with("/task/event") {
                    if let Some(ev) = crate::decode_or_log::<TaskEvent>(&key, &payload, out) {
                        self.on_task_event(&robot, ev, now, out);
                    }
                } else if key.ends_with("/state") {
                    if let Some(s) = crate::decode_or_log::<RobotState>(&key, &payload, out) {
                        let loc = self.cal.nominal().nearest(s.floor, s.pose.x, s.pose.y);
                        if let Some(r) = self.robots.get_mut(&robot) {
                            if let Some(loc) = loc {
                                r.location = loc;
                            }
                            r.battery = Some(s.battery);
                        }
                    }
                }
            }
            Input::Liveliness { key, alive } => {
                let Some(robot) = key.rsplit('/').next().map(str::to_string) else {
                    return;
                };
                let changed = match self.robots.get_mut(&robot) {
                    Some(r) if r.online != alive => {
                        r.online = alive;
                        r.offline_since = (!alive).then_some(now);
                        true
                    }
                    _ => false,
                };
                if changed && !alive {
                    // Its executing task is failed by the executing manager (which sees the
                    // same token vanish); its future tasks move after the grace period.
                    let stale: Vec<u64> = self
                        .active
                        .values()
                        .filter(|a| {
                            a.robot.as_deref() == Some(robot.as_str())
                                && a.executing_since.is_some()
                        })
                        .map(|a| a.id)
                        .collect();
                    for id in stale {
                        self.active.remove(&id);
                    }
                    out.timer(
                        TIMER_GRACE,
                        now.plus_secs(self.settings.offline_grace_s as f64 + 1.0),
                    );
                }
                if changed && alive && self.loaded {
                    self.replan(now, &format!("{robot} came back online"), out);
                }
            }
            Input::Timer { id } => match id {
                TIMER_OVERRUN => {
                    let overran = self.active.values().find(|a| {
                        a.executing_since.is_some()
                            && a.planned_end().is_some_and(|e| e.plus_secs(30.0) < now)
                    });
                    let cause = overran
                        .map(|a| format!("booking #{} ran over its planned end", a.id))
                        .or_else(|| self.battery_drifted());
                    if let (Some(cause), true) = (cause, self.loaded) {
                        self.replan(now, &cause, out);
                    }
                    out.timer(
                        TIMER_OVERRUN,
                        now.plus_secs(self.settings.overrun_check_s as f64),
                    );
                }
                TIMER_REPUBLISH => {
                    if self.loaded {
                        for plan in self.plans(now) {
                            out.publish(keys::schedule(&plan.robot), &plan);
                        }
                    }
                    out.timer(
                        TIMER_REPUBLISH,
                        now.plus_secs(self.settings.plan_republish_s as f64),
                    );
                }
                TIMER_RELOAD => self.handle(now, Input::Start, out),
                TIMER_FIT => {
                    if self.fits_stale {
                        self.ask_fits(out);
                    }
                    out.timer(TIMER_FIT, now.plus_secs(self.settings.fit_refresh_s as f64));
                }
                TIMER_GRACE if self.loaded => {
                    let gone: Vec<&str> = self
                        .robots
                        .iter()
                        .filter(|(_, r)| !self.schedulable(r, now))
                        .map(|(id, _)| id.as_str())
                        .collect();
                    let cause = match gone.as_slice() {
                        [] => "a robot came back".to_string(),
                        [one] => format!("{one} went offline"),
                        many => format!("{} went offline", many.join(" and ")),
                    };
                    self.replan(now, &cause, out);
                }
                _ => {}
            },
            Input::Stop => {}
        }
    }
}
