//! The executing manager's logic, with no I/O.
//!
//! Per robot it holds the latest plan (from the scheduling agent), the latest state (from the
//! robot manager), whether the robot is online, and the task it has sent it. Once a second of
//! sim time it looks at every idle robot: the first planned task is sent when the robot, driving
//! from where it is, would otherwise arrive late — `start − travel − margin`, with the robot's
//! own travel times (the map's, fitted to its recorded legs: the KBase's `legs/fit`, asked
//! again when new legs came in). A charge stop of the plan that comes before the next task is
//! carried out the same way: the robot is sent to its dock ([`TaskCommand::Charge`]) in time to
//! arrive when the stop begins, and charges there until its next task is sent. Everything the
//! robot reports is written to the KBase, and the booking event goes out once it is stored.
//!
//! One module per step: [`settings`], `inputs` (each input, one step), `dispatch` (when a
//! robot is sent its next task or charge stop) and `progress` (following the sent task
//! through the robot's events).

use std::collections::{BTreeMap, BTreeSet, HashMap};

use umr_agent::{Core, Declarations, Input, Output, Outputs, RequestId};
use umr_msgs::kbase::{BookingChange, KbaseRequest, TravelFit, UpdateBooking};
use umr_msgs::{keys, BookingEvent, PlannedCharge, PlannedTask, RobotState, SimTime};
use umr_travel::{Calibration, TravelTable};

mod dispatch;
mod inputs;
mod progress;
pub mod settings;

pub use settings::ExecSettings;

#[derive(Debug, Clone, PartialEq)]
struct Sent {
    task: PlannedTask,
    sent_at: SimTime,
    accepted: bool,
    /// An abort was sent; the robot's Failed / Done event closes it.
    aborting: bool,
}

#[derive(Debug, Clone, Default)]
struct RobotView {
    plan: Vec<PlannedTask>,
    charges: Vec<PlannedCharge>,
    /// When a charge stop was last sent.
    charge_sent: Option<SimTime>,
    /// When the robot was last seen charging (or on its way to charge).
    charging_seen: Option<SimTime>,
    state: Option<RobotState>,
    last_state_at: Option<SimTime>,
    /// Its robot manager's liveliness token is up.
    token: bool,
    /// Token up and reporting its state.
    online: bool,
    sent: Option<Sent>,
}

const TIMER_TICK: u64 = 1;
const TIMER_FIT: u64 = 2;

pub struct ExecutingCore {
    cal: Calibration,
    settings: ExecSettings,
    robots: BTreeMap<String, RobotView>,
    /// Bookings that are over (done, failed, cancelled, aborted): never sent again.
    over: BTreeSet<u64>,
    /// Stored changes whose booking event goes out when the KBase confirms them.
    pending: HashMap<RequestId, BookingEvent>,
    next_request: u64,
    /// The `legs/fit` request in flight.
    fit_request: Option<RequestId>,
    /// Legs came in since the fits were last asked for.
    fits_stale: bool,
}

impl ExecutingCore {
    pub fn new(travel: TravelTable, robots: &[String], settings: ExecSettings) -> Self {
        ExecutingCore {
            cal: Calibration::new(travel, robots),
            settings,
            robots: robots
                .iter()
                .map(|r| (r.clone(), RobotView::default()))
                .collect(),
            over: BTreeSet::new(),
            pending: HashMap::new(),
            next_request: 0,
            fit_request: None,
            fits_stale: true,
        }
    }

    /// The travel-time fit a robot's dispatch times come from, once the KBase sent one.
    pub fn travel_fit(&self, robot: &str) -> Option<&TravelFit> {
        self.cal.fit(robot)
    }

    fn ask_fits(&mut self, out: &mut Outputs) {
        self.fits_stale = false;
        let req = KbaseRequest::FitLegs(self.cal.request());
        self.fit_request = Some(self.kbase(out, req, None));
    }

    /// Sends a KBase query; `event` goes out once the KBase confirms it.
    fn kbase(
        &mut self,
        out: &mut Outputs,
        req: KbaseRequest,
        event: Option<BookingEvent>,
    ) -> RequestId {
        self.next_request += 1;
        let id = RequestId(self.next_request);
        out.0.push(Output::Get {
            request: id,
            selector: keys::kbase(req.suffix()),
            payload: req.body(),
            timeout_ms: self.settings.kbase_timeout_ms,
        });
        if let Some(e) = event {
            self.pending.insert(id, e);
        }
        id
    }

    /// Records a booking's change and, once stored, announces it.
    fn record(
        &mut self,
        robot: &str,
        task: &PlannedTask,
        change: BookingChange,
        detail: Option<String>,
        now: SimTime,
        out: &mut Outputs,
    ) {
        let event = BookingEvent {
            booking_id: task.booking_id,
            user: task.user.clone(),
            status: change.status(),
            robot: Some(robot.to_string()),
            planned_start: Some(task.start),
            planned_end: Some(task.end),
            detail,
            stamp: now,
        };
        if change.status().is_final() {
            self.over.insert(task.booking_id);
        }
        self.kbase(
            out,
            KbaseRequest::UpdateBooking(UpdateBooking {
                booking_id: task.booking_id,
                stamp: Some(now),
                change,
            }),
            Some(event),
        );
    }
}

impl Core for ExecutingCore {
    fn name(&self) -> (&str, &str) {
        ("executing-manager", "main")
    }

    fn declarations(&self) -> Declarations {
        Declarations {
            subscriptions: vec![
                keys::ALL_SCHEDULES.to_string(),
                keys::ALL_ROBOT_STATES.to_string(),
                keys::ALL_TASK_EVENTS.to_string(),
                keys::BOOKING_EVENTS.to_string(),
            ],
            queryables: vec![],
            liveliness_subscriptions: vec![keys::ALL_ROBOT_MANAGERS_ALIVE.to_string()],
        }
    }

    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        self.on_input(now, input, out);
    }
}
