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
//!
//! One module per step: [`settings`] (the agent's settings), `inputs` (each input, one step),
//! `requests` (quote, book, cancel), `kbase_replies` (what each KBase answer does), `instance`
//! (the state as a scheduling instance), `solve` (solving it and timing each robot's
//! sequence), `advice` (placing a request, or why it does not fit), `replan` (rescheduling
//! after a change) and `apply` (storing the changes and publishing the plans).

use std::collections::{BTreeMap, HashMap, VecDeque};

use umr_agent::{Core, Declarations, Input, Outputs, QueryId, RequestId};
use umr_msgs::kbase::{KbaseRequest, TravelFit};
use umr_msgs::{
    keys, BookingEvent, BookingRequest, CancelRequest, PlannedCharge, SimTime, TaskSpec,
};

use crate::solve_clock::{SolveClock, WallClock};
use crate::travel::{Calibration, TravelTable};

mod advice;
mod apply;
mod inputs;
mod instance;
mod kbase_replies;
mod replan;
mod requests;
pub mod settings;
mod solve;

pub use settings::{BatteryModel, Settings};

/// A robot the scheduler may give tasks to.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSetup {
    pub id: String,
    /// Its home: where it is assumed to be until its state says otherwise, and where it charges.
    pub dock: String,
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

/// A new booking waiting for the KBase to store it, and the schedule it was placed in (carried
/// out once it is stored).
#[derive(Debug, Clone)]
struct NewBooking {
    query: QueryId,
    active: Active,
    moves: Vec<solve::Move>,
    charges: BTreeMap<String, Vec<PlannedCharge>>,
}

/// What a `get` to the KBase was for.
#[derive(Debug, Clone)]
enum Pending {
    Load,
    Create(NewBooking),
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
    /// Where the advice solvers' deadlines come from (the core reads no clock itself).
    solve_clock: Box<dyn SolveClock>,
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
            solve_clock: Box::new(WallClock),
        }
    }

    /// The same core with its solve deadlines from `clock` instead of the wall clock.
    pub fn with_solve_clock(mut self, clock: impl SolveClock + 'static) -> Self {
        self.solve_clock = Box::new(clock);
        self
    }

    /// The deadline of one advice solve (placing a request, or the fewest to abandon): the
    /// settings' solve budget from now, by the core's solve clock.
    fn advice_deadline(&self) -> std::time::Instant {
        let budget = std::time::Duration::from_secs_f64(self.settings.solve_limit_s());
        self.solve_clock.deadline(budget)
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
        self.on_input(now, input, out);
    }
}
