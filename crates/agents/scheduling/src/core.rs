//! The scheduling agent's logic, with no I/O.
//!
//! It keeps every accepted booking that is not over yet ("active"), the robots it can give them
//! to (online while their robot manager's liveliness token is up), and where each robot is.
//! Every change — a booking, a cancel, a task that ends or overruns, a robot that comes or goes —
//! rebuilds one scheduling instance over all robots and all active bookings and solves it with
//! the exact solver (the heuristic backs it up if the exact one runs out of time). A booking is
//! answered `fits` only once the KBase has durably stored it; book and cancel requests are
//! handled one at a time so that two requests never take the same slot.
//!
//! Times in an instance are whole seconds from "now"; a robot that is executing a task becomes
//! free where that task ends, when it is expected to end (its plan, or later if it overran).

use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};

use serde::Deserialize;
use umr_agent::{Core, Declarations, Input, Outputs, QueryId, RequestId};
use umr_msgs::kbase::{
    self, Assignment, Booking, BookingChange, BookingFilter, BookingRecord, CreateBooking,
    GetBooking, KbaseReply, KbaseRequest, ListBookings, UpdateBooking,
};
use umr_msgs::{
    decode, keys, BookingEvent, BookingRequest, BookingStatus, CancelRefusal, CancelReply,
    CancelRequest, FailureReason, PlannedTask, QuoteReply, RobotPlan, RobotState, SimTime,
    TaskEvent, TaskSpec,
};
use umr_schedule::{Instance, Limits, Objective, Robot, SolverKind, Status, Task};

use crate::tasks::{self, Durations};
use crate::travel::TravelTable;

/// A robot the scheduler may give tasks to.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSetup {
    pub id: String,
    /// Its home: where it is assumed to be until its state says otherwise.
    pub dock: String,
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
    /// How long to wait for the KBase, ms.
    pub kbase_timeout_ms: u64,
    /// How long a robot that went offline keeps its tasks before they are moved, seconds.
    pub offline_grace_s: i64,
    pub durations: Durations,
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
            kbase_timeout_ms: 5_000,
            offline_grace_s: 60,
            durations: Durations::default(),
        }
    }
}

/// A booking that is not over yet.
#[derive(Debug, Clone, PartialEq)]
struct Active {
    id: u64,
    user: String,
    spec: TaskSpec,
    window: (SimTime, SimTime),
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
}

/// A new assignment of an active booking.
#[derive(Debug, Clone, PartialEq)]
struct Move {
    booking_id: u64,
    robot: String,
    start: SimTime,
}

/// The outcome of one solve.
enum Fit {
    /// Every task placed: task key → (robot, start).
    Placed(BTreeMap<Key, (String, SimTime)>),
    /// No schedule exists (or none was found in time).
    Impossible(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Key {
    Booking(u64),
    New,
}

/// The candidate request being evaluated.
struct Candidate {
    window: (SimTime, SimTime),
    duration_s: i64,
    start_loc: usize,
    end_loc: usize,
}

const TIMER_OVERRUN: u64 = 1;
const TIMER_REPUBLISH: u64 = 2;
const TIMER_RELOAD: u64 = 3;
const TIMER_GRACE: u64 = 4;

pub struct SchedulingCore {
    travel: TravelTable,
    settings: Settings,
    robots: BTreeMap<String, RobotInfo>,
    active: BTreeMap<u64, Active>,
    loaded: bool,
    queue: VecDeque<(QueryId, Op)>,
    /// A book or cancel waiting for the KBase: nothing else is booked meanwhile.
    busy: bool,
    pending: HashMap<RequestId, Pending>,
    next_request: u64,
}

impl SchedulingCore {
    pub fn new(travel: TravelTable, robots: &[RobotSetup], settings: Settings) -> Self {
        let robots = robots
            .iter()
            .map(|r| {
                let location = travel.index(&r.dock).unwrap_or(0);
                (
                    r.id.clone(),
                    RobotInfo {
                        location,
                        online: false,
                        offline_since: None,
                    },
                )
            })
            .collect();
        SchedulingCore {
            travel,
            settings,
            robots,
            active: BTreeMap::new(),
            loaded: false,
            queue: VecDeque::new(),
            busy: false,
            pending: HashMap::new(),
            next_request: 0,
        }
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

    // ----- solving -----

    fn rel(now: SimTime, t: SimTime) -> i64 {
        (t.0 - now.0).div_euclid(1000)
    }

    fn abs(now: SimTime, s: i64) -> SimTime {
        // Instance times are whole seconds from `now` rounded down; map back exactly.
        SimTime(now.0.div_euclid(1000) * 1000 + s * 1000)
    }

    /// Solves for every active booking not in `skip`, plus `extra`.
    fn solve(
        &self,
        now: SimTime,
        extra: Option<&Candidate>,
        skip: &BTreeSet<u64>,
        time_limit_s: f64,
    ) -> Fit {
        let mut robots = Vec::new();
        let mut robot_ids = Vec::new();
        for (id, info) in &self.robots {
            if !self.schedulable(info, now) {
                continue;
            }
            let (location, available) = match self
                .active
                .values()
                .find(|a| a.executing_since.is_some() && a.robot.as_deref() == Some(id))
            {
                Some(a) => {
                    // Expected end: the plan, or a minute from now if it overran.
                    let end = a.planned_end().unwrap_or(now).max(now.plus_secs(60.0));
                    (a.end_loc, Self::rel(now, end).max(0))
                }
                None => (info.location, 0),
            };
            robots.push(Robot {
                id: id.clone(),
                location,
                available_s: available,
                battery: None,
            });
            robot_ids.push(id.clone());
        }
        if robots.is_empty() {
            return Fit::Impossible("no robot is online".into());
        }
        let mut tasks = Vec::new();
        let mut keys_of = Vec::new();
        let mut push = |key: Key, window: (SimTime, SimTime), d: i64, s: usize, e: usize| {
            let lo = ((window.0 .0 - now.0).max(0) + 999) / 1000;
            let hi = Self::rel(now, window.1);
            tasks.push(Task {
                id: format!("{key:?}"),
                window_s: [lo, hi.max(lo - 1)],
                duration_s: d,
                start: s,
                end: e,
                fixed: None,
            });
            keys_of.push(key);
            hi >= lo
        };
        let mut all_open = true;
        for a in self.active.values() {
            if a.executing_since.is_some() || skip.contains(&a.id) {
                continue;
            }
            all_open &= push(
                Key::Booking(a.id),
                a.window,
                a.duration_s,
                a.start_loc,
                a.end_loc,
            );
        }
        if let Some(c) = extra {
            all_open &= push(Key::New, c.window, c.duration_s, c.start_loc, c.end_loc);
        }
        if !all_open {
            return Fit::Impossible("a booking's window has passed".into());
        }
        if tasks.is_empty() {
            return Fit::Placed(BTreeMap::new());
        }
        let inst = Instance {
            name: None,
            locations: self.travel.names().to_vec(),
            travel_s: self.travel.matrix().to_vec(),
            robots: Some(robots),
            tasks,
            objective: Objective::SumStart,
        };
        let mut sol = umr_schedule::solve(&inst, SolverKind::Exact, Limits::seconds(time_limit_s));
        if matches!(&sol, Ok(s) if s.status == Status::Unknown) {
            sol = umr_schedule::solve(&inst, SolverKind::Heuristic, Limits::seconds(time_limit_s));
        }
        match sol {
            Ok(s) if matches!(s.status, Status::Optimal | Status::Feasible) => {
                let mut placed = BTreeMap::new();
                for asg in s.schedule {
                    let Some(i) = inst.tasks.iter().position(|t| t.id == asg.task) else {
                        continue;
                    };
                    let robot = asg.robot.unwrap_or_else(|| robot_ids[0].clone());
                    placed.insert(keys_of[i], (robot, Self::abs(now, asg.start_s)));
                }
                Fit::Placed(placed)
            }
            Ok(s) if s.status == Status::Infeasible => {
                Fit::Impossible("no schedule fits every booking".into())
            }
            Ok(_) => Fit::Impossible("no schedule was found in time".into()),
            Err(e) => Fit::Impossible(format!("the scheduling problem was refused: {e}")),
        }
    }

    /// The moves of active bookings that a placement implies.
    fn moves(&self, placed: &BTreeMap<Key, (String, SimTime)>) -> Vec<Move> {
        placed
            .iter()
            .filter_map(|(k, (robot, start))| match k {
                Key::Booking(id) => {
                    let a = self.active.get(id)?;
                    let same = a.robot.as_deref() == Some(robot.as_str())
                        && a.planned_start == Some(*start);
                    (!same).then(|| Move {
                        booking_id: *id,
                        robot: robot.clone(),
                        start: *start,
                    })
                }
                Key::New => None,
            })
            .collect()
    }

    fn candidate(&self, req: &BookingRequest, now: SimTime) -> Result<Candidate, String> {
        let (start_loc, end_loc, duration_s) =
            tasks::shape(&req.spec, &self.travel, &self.settings.durations).map_err(|r| r.0)?;
        let window = tasks::window(
            &req.when,
            now,
            self.settings.lead_s,
            self.settings.asap_horizon_s,
        )
        .map_err(|r| r.0)?;
        Ok(Candidate {
            window,
            duration_s,
            start_loc,
            end_loc,
        })
    }

    /// Quotes a request: it fits (robot, start, end, and the moves it implies), or why not.
    fn evaluate(
        &self,
        req: &BookingRequest,
        now: SimTime,
    ) -> Result<(String, SimTime, SimTime, Vec<Move>, i64), QuoteReply> {
        let c = self
            .candidate(req, now)
            .map_err(|error| QuoteReply::Invalid { error })?;
        match self.solve(
            now,
            Some(&c),
            &BTreeSet::new(),
            self.settings.solve_time_limit_s,
        ) {
            Fit::Placed(placed) => {
                let (robot, start) = placed
                    .get(&Key::New)
                    .cloned()
                    .expect("the new task is placed");
                let end = start.plus_secs(c.duration_s as f64);
                Ok((robot, start, end, self.moves(&placed), c.duration_s))
            }
            Fit::Impossible(why) => Err(self.does_not_fit(&c, now, why)),
        }
    }

    fn does_not_fit(&self, c: &Candidate, now: SimTime, why: String) -> QuoteReply {
        let reach_end = c.window.1.plus_secs(c.duration_s as f64);
        let conflicts: Vec<u64> = self
            .active
            .values()
            .filter(|a| match (a.planned_start, a.planned_end()) {
                (Some(s), Some(e)) => s < reach_end && c.window.0 < e,
                _ => false,
            })
            .map(|a| a.id)
            .collect();
        let online = self.robots.values().any(|r| self.schedulable(r, now));
        let reason = if !online {
            "no robot is online to take it".to_string()
        } else if conflicts.is_empty() {
            format!("it cannot fit in the requested time ({why})")
        } else {
            let list: Vec<String> = conflicts.iter().map(|id| format!("#{id}")).collect();
            format!(
                "every robot is busy then: it collides with booking{} {}",
                if list.len() == 1 { "" } else { "s" },
                list.join(", ")
            )
        };
        let proposals = if online {
            self.proposals(c, now)
        } else {
            Vec::new()
        };
        QuoteReply::DoesNotFit {
            reason,
            conflicts,
            proposals,
        }
    }

    /// The earliest start times on the proposal grid at which the request would fit.
    fn proposals(&self, c: &Candidate, now: SimTime) -> Vec<SimTime> {
        let step_ms = self.settings.proposal_step_s.max(60) * 1000;
        let earliest = now.plus_secs(self.settings.lead_s as f64).max(c.window.0);
        let mut t = SimTime((earliest.0 + step_ms - 1).div_euclid(step_ms) * step_ms);
        let last = now.plus_secs(self.settings.proposal_horizon_s as f64);
        let mut found = Vec::new();
        while t <= last && found.len() < self.settings.proposals {
            let probe = Candidate {
                window: (t, t),
                duration_s: c.duration_s,
                start_loc: c.start_loc,
                end_loc: c.end_loc,
            };
            let limit = (self.settings.solve_time_limit_s / 5.0).max(0.05);
            if let Fit::Placed(_) = self.solve(now, Some(&probe), &BTreeSet::new(), limit) {
                found.push(t);
            }
            t = SimTime(t.0 + step_ms);
        }
        found
    }

    // ----- applying schedules -----

    /// Reschedules every active booking. When no schedule fits, abandons as few bookings as
    /// it can (the newest first among equals) and tells their owners why.
    fn replan(&mut self, now: SimTime, out: &mut Outputs) {
        if !self.robots.values().any(|r| self.schedulable(r, now)) {
            // No robot at all: keep every booking as it is until one comes back (or its window
            // passes, which the next replan with a robot will tell its owner).
            self.publish_plans(now, out);
            return;
        }
        let none = BTreeSet::new();
        let placed = match self.solve(now, None, &none, self.settings.solve_time_limit_s) {
            Fit::Placed(p) => p,
            Fit::Impossible(why) => {
                let (dropped, placed) = self.fewest_to_abandon(now);
                for id in dropped {
                    self.abandon(id, &why, now, out);
                }
                placed
            }
        };
        let moves = self.moves(&placed);
        self.apply(moves, now, out);
        self.publish_plans(now, out);
    }

    fn fewest_to_abandon(&self, now: SimTime) -> (Vec<u64>, BTreeMap<Key, (String, SimTime)>) {
        let limit = (self.settings.solve_time_limit_s / 4.0).max(0.05);
        let mut ids: Vec<u64> = self
            .active
            .values()
            .filter(|a| a.executing_since.is_none())
            .map(|a| a.id)
            .collect();
        ids.reverse(); // newest first
        let try_skip = |skip: &BTreeSet<u64>| match self.solve(now, None, skip, limit) {
            Fit::Placed(p) => Some(p),
            Fit::Impossible(_) => None,
        };
        // Exhaustive over one and two bookings (bounded), then greedy, newest first.
        for &a in &ids {
            let skip = BTreeSet::from([a]);
            if let Some(p) = try_skip(&skip) {
                return (vec![a], p);
            }
        }
        let mut tried = 0;
        for (i, &a) in ids.iter().enumerate() {
            for &b in &ids[i + 1..] {
                tried += 1;
                if tried > 200 {
                    break;
                }
                let skip = BTreeSet::from([a, b]);
                if let Some(p) = try_skip(&skip) {
                    return (vec![a, b], p);
                }
            }
        }
        let mut skip = BTreeSet::new();
        for &a in &ids {
            skip.insert(a);
            if let Some(p) = try_skip(&skip) {
                return (skip.into_iter().collect(), p);
            }
        }
        (ids, BTreeMap::new())
    }

    fn abandon(&mut self, id: u64, why: &str, now: SimTime, out: &mut Outputs) {
        let Some(a) = self.active.remove(&id) else {
            return;
        };
        let detail = format!("abandoned when the schedule became impossible: {why}");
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
                            start_location: self.travel.names()[a.start_loc].clone(),
                            end_location: self.travel.names()[a.end_loc].clone(),
                        })
                    })
                    .collect();
                tasks.sort_by_key(|t| (t.start, t.booking_id));
                RobotPlan {
                    robot: robot.clone(),
                    stamp: now,
                    tasks,
                }
            })
            .collect()
    }

    fn publish_plans(&mut self, now: SimTime, out: &mut Outputs) {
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
                    let reply = match self.evaluate(&req, now) {
                        Ok((robot, start, end, _, _)) => QuoteReply::Fits {
                            booking_id: None,
                            robot,
                            start,
                            end,
                        },
                        Err(r) => r,
                    };
                    out.reply_once(query, keys::SCHEDULING_QUOTE, &reply);
                }
                Op::Book(req) => match self.evaluate(&req, now) {
                    Ok((robot, start, end, moves, duration_s)) => {
                        let c = self.candidate(&req, now).expect("evaluated already");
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
                            },
                        );
                    }
                    Err(reply) => out.reply_once(query, keys::SCHEDULING_BOOK, &reply),
                },
                Op::Cancel(req) => self.cancel(query, req, now, out),
            }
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
                    self.replan(now, out);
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
                        self.replan(now, out);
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
            let Ok((start_loc, end_loc, duration_s)) =
                tasks::shape(&b.spec, &self.travel, &self.settings.durations)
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
                let done = matches!(ev, TaskEvent::Done { .. });
                if let Some(a) = self.active.remove(&booking_id) {
                    if done {
                        if let Some(r) = self.robots.get_mut(robot) {
                            r.location = a.end_loc;
                        }
                    }
                    self.replan(now, out);
                }
            }
            TaskEvent::Step { .. } | TaskEvent::Leg { .. } => {}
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
                    if let Ok(ev) = decode::<TaskEvent>(&key, &payload) {
                        self.on_task_event(&robot, ev, now, out);
                    }
                } else if key.ends_with("/state") {
                    if let Ok(s) = decode::<RobotState>(&key, &payload) {
                        if let Some(loc) = self.travel.nearest(s.floor, s.pose.x, s.pose.y) {
                            if let Some(r) = self.robots.get_mut(&robot) {
                                r.location = loc;
                            }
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
                    self.replan(now, out);
                }
            }
            Input::Timer { id } => match id {
                TIMER_OVERRUN => {
                    let overran = self.active.values().any(|a| {
                        a.executing_since.is_some()
                            && a.planned_end().is_some_and(|e| e.plus_secs(30.0) < now)
                    });
                    if overran && self.loaded {
                        self.replan(now, out);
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
                TIMER_GRACE if self.loaded => self.replan(now, out),
                _ => {}
            },
            Input::Stop => {}
        }
    }
}
