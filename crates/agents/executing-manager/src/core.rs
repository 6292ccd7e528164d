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

use std::collections::{BTreeMap, BTreeSet, HashMap};

use serde::Deserialize;
use umr_agent::decode_or_log;
use umr_agent::{Core, Declarations, Input, Output, Outputs, RequestId};
use umr_msgs::kbase::{BookingChange, KbaseReply, KbaseRequest, NavLeg, TravelFit, UpdateBooking};
use umr_msgs::{
    decode, keys, BookingEvent, BookingStatus, FailureReason, PlannedCharge, PlannedTask,
    RobotPlan, RobotState, RobotStatus, SimTime, TaskCommand, TaskEvent,
};
use umr_travel::{Calibration, TravelTable};

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExecSettings {
    /// Send a task this much earlier than the drive alone needs, seconds.
    pub dispatch_margin_s: f64,
    /// A robot that sends no state for this long is treated as gone, seconds of sim time.
    pub silence_s: f64,
    /// A task the robot has not accepted this long after it was sent fails, seconds.
    pub accept_timeout_s: f64,
    /// How long to wait for the KBase, ms.
    pub kbase_timeout_ms: u64,
    /// How often to ask the KBase for new travel-time fits once legs came in, seconds.
    pub fit_refresh_s: f64,
    /// A charge stop the robot has not begun (it was busy going home, say) is sent again after
    /// this long, seconds.
    pub charge_retry_s: f64,
}

impl ExecSettings {
    pub fn validate(&self) -> Result<(), String> {
        for (name, v, positive) in [
            ("dispatch_margin_s", self.dispatch_margin_s, false),
            ("silence_s", self.silence_s, true),
            ("accept_timeout_s", self.accept_timeout_s, true),
            ("fit_refresh_s", self.fit_refresh_s, true),
            ("charge_retry_s", self.charge_retry_s, true),
        ] {
            if !v.is_finite() || v < 0.0 || (positive && v == 0.0) {
                let want = if positive { "> 0" } else { ">= 0" };
                return Err(format!("{name} must be finite and {want}, got {v}"));
            }
        }
        Ok(())
    }
}

impl Default for ExecSettings {
    fn default() -> Self {
        ExecSettings {
            dispatch_margin_s: 30.0,
            silence_s: 15.0,
            accept_timeout_s: 60.0,
            kbase_timeout_ms: 5_000,
            fit_refresh_s: 30.0,
            charge_retry_s: 30.0,
        }
    }
}

/// The task a robot was sent.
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

    /// Seconds robot `id` needs to drive from where it is to `location`, with its own
    /// travel times.
    fn drive_s(&self, id: &str, view: &RobotView, location: &str) -> f64 {
        let table: &TravelTable = self.cal.robot(id);
        let Some(to) = table.index(location) else {
            return 0.0;
        };
        let from = view
            .state
            .as_ref()
            .and_then(|s| table.nearest(s.floor, s.pose.x, s.pose.y));
        from.map(|f| table.secs(f, to) as f64).unwrap_or(0.0)
    }

    fn tick(&mut self, now: SimTime, out: &mut Outputs) {
        let ids: Vec<String> = self.robots.keys().cloned().collect();
        for id in ids {
            self.check_silence(&id, now, out);
            self.check_accept(&id, now, out);
            self.maybe_dispatch(&id, now, out);
        }
    }

    fn check_silence(&mut self, id: &str, now: SimTime, out: &mut Outputs) {
        let silence = self.settings.silence_s;
        let view = &self.robots[id];
        let silent = view.online
            && view
                .last_state_at
                .is_some_and(|t| now.secs_since(t) > silence);
        if silent {
            out.log(
                tracing::Level::WARN,
                format!("{id} sent no state for over {silence} s: treating it as offline"),
            );
            self.robot_gone(id, "the robot stopped reporting its state", now, out);
        }
    }

    fn check_accept(&mut self, id: &str, now: SimTime, out: &mut Outputs) {
        let timeout = self.settings.accept_timeout_s;
        let view = self.robots.get_mut(id).expect("known robot");
        let Some(sent) = &view.sent else { return };
        if sent.accepted || now.secs_since(sent.sent_at) < timeout {
            return;
        }
        let task = sent.task.clone();
        view.sent = None;
        self.record(
            id,
            &task,
            BookingChange::Failed {
                reason: FailureReason::Refused,
                detail: format!("the robot did not accept the task within {timeout} s"),
                actual_end: None,
                distance_m: None,
            },
            Some("the robot did not accept the task".into()),
            now,
            out,
        );
    }

    fn maybe_dispatch(&mut self, id: &str, now: SimTime, out: &mut Outputs) {
        let view = &self.robots[id];
        if !view.online || view.sent.is_some() {
            return;
        }
        // The robot manager takes a new task as soon as the last one ended (even on its way
        // home); only a robot whose planner is down is left alone.
        let usable = view
            .state
            .as_ref()
            .is_some_and(|s| s.status != RobotStatus::Offline);
        if !usable {
            return;
        }
        let next = view
            .plan
            .iter()
            .find(|t| !self.over.contains(&t.booking_id))
            .cloned();
        self.maybe_charge(id, next.as_ref(), now, out);
        let view = &self.robots[id];
        let Some(next) = next else {
            return;
        };
        let leave_at = next.start.plus_secs(
            -(self.drive_s(id, view, &next.start_location) + self.settings.dispatch_margin_s),
        );
        if now < leave_at {
            return;
        }
        out.publish(
            keys::robot_task(id),
            &TaskCommand::Start {
                booking_id: next.booking_id,
                spec: next.spec.clone(),
                user: next.user.clone(),
                planned_start: next.start,
                planned_end: next.end,
            },
        );
        out.log(
            tracing::Level::INFO,
            format!("sent booking #{} to {id}", next.booking_id),
        );
        self.robots.get_mut(id).expect("known robot").sent = Some(Sent {
            task: next,
            sent_at: now,
            accepted: false,
            aborting: false,
        });
    }

    /// Sends an idle robot to its dock for the plan's charge stop that comes before `next`,
    /// in time to arrive when the stop begins (unless it is charging already).
    fn maybe_charge(
        &mut self,
        id: &str,
        next: Option<&PlannedTask>,
        now: SimTime,
        out: &mut Outputs,
    ) {
        let view = &self.robots[id];
        let Some(stop) = view
            .charges
            .iter()
            .find(|c| c.end > now && next.is_none_or(|t| c.start <= t.start))
        else {
            return;
        };
        let charging = view
            .state
            .as_ref()
            .is_some_and(|s| s.status == RobotStatus::Charging);
        let recently = view
            .charge_sent
            .is_some_and(|t| now.secs_since(t) < self.settings.charge_retry_s);
        if charging || recently {
            return;
        }
        let leave_at = stop
            .start
            .plus_secs(-(self.drive_s(id, view, &stop.dock) + self.settings.dispatch_margin_s));
        // Charged already since it was due (faster than planned): the stop is done.
        let carried_out = view.charging_seen.is_some_and(|t| t >= leave_at);
        if now < leave_at || carried_out {
            return;
        }
        let reason = match next {
            Some(t) => format!(
                "the schedule plans a charge at {} before booking #{}",
                stop.dock, t.booking_id
            ),
            None => format!("the schedule plans a charge at {}", stop.dock),
        };
        out.log(
            tracing::Level::INFO,
            format!("sent {id} to charge: {reason}"),
        );
        out.publish(keys::robot_task(id), &TaskCommand::Charge { reason });
        self.robots.get_mut(id).expect("known robot").charge_sent = Some(now);
    }

    /// The robot is gone (token vanished, or silent): its task fails with that reason.
    fn robot_gone(&mut self, id: &str, why: &str, now: SimTime, out: &mut Outputs) {
        let view = self.robots.get_mut(id).expect("known robot");
        view.online = false;
        if let Some(sent) = view.sent.take() {
            self.record(
                id,
                &sent.task,
                BookingChange::Failed {
                    reason: FailureReason::RobotOffline,
                    detail: why.to_string(),
                    actual_end: Some(now),
                    distance_m: None,
                },
                Some(why.to_string()),
                now,
                out,
            );
        }
    }

    fn on_task_event(&mut self, id: &str, ev: TaskEvent, now: SimTime, out: &mut Outputs) {
        if matches!(ev, TaskEvent::Leg { .. }) {
            self.fits_stale = true;
        }
        let Some(view) = self.robots.get_mut(id) else {
            return;
        };
        let Some(sent) = view.sent.as_mut() else {
            return;
        };
        if sent.task.booking_id != ev.booking_id() {
            return;
        }
        let task = sent.task.clone();
        match ev {
            TaskEvent::Accepted { stamp, .. } => {
                sent.accepted = true;
                self.record(
                    id,
                    &task,
                    BookingChange::Executing {
                        actual_start: stamp,
                    },
                    None,
                    now,
                    out,
                );
            }
            TaskEvent::Step { .. } => {}
            TaskEvent::Leg {
                booking_id,
                stamp,
                distance_m,
                duration_s,
                arrived,
            } => {
                self.kbase(
                    out,
                    KbaseRequest::RecordLeg(NavLeg {
                        robot: id.to_string(),
                        booking_id: Some(booking_id),
                        stamp,
                        distance_m,
                        duration_s,
                        arrived,
                    }),
                    None,
                );
            }
            TaskEvent::Done {
                stamp, distance_m, ..
            } => {
                view.sent = None;
                self.record(
                    id,
                    &task,
                    BookingChange::Completed {
                        actual_end: stamp,
                        distance_m,
                    },
                    None,
                    now,
                    out,
                );
            }
            TaskEvent::Failed {
                stamp,
                reason,
                detail,
                distance_m,
                ..
            } => {
                let aborting = sent.aborting;
                view.sent = None;
                // An abort we asked for was already recorded (cancelled or abandoned).
                if !aborting {
                    self.record(
                        id,
                        &task,
                        BookingChange::Failed {
                            reason,
                            detail: detail.clone(),
                            actual_end: Some(stamp),
                            distance_m: Some(distance_m),
                        },
                        Some(detail),
                        now,
                        out,
                    );
                }
            }
        }
    }

    fn on_booking_event(&mut self, ev: BookingEvent, out: &mut Outputs) {
        if !matches!(ev.status, BookingStatus::Cancelled | BookingStatus::Aborted) {
            return;
        }
        self.over.insert(ev.booking_id);
        for (id, view) in self.robots.iter_mut() {
            let Some(sent) = view.sent.as_mut() else {
                continue;
            };
            if sent.task.booking_id != ev.booking_id || sent.aborting {
                continue;
            }
            sent.aborting = true;
            let reason = ev
                .detail
                .clone()
                .unwrap_or_else(|| format!("the booking was {:?}", ev.status).to_lowercase());
            out.publish(
                keys::robot_task(id),
                &TaskCommand::Abort {
                    booking_id: ev.booking_id,
                    reason,
                },
            );
        }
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
        match input {
            Input::Start | Input::Timer { id: TIMER_TICK } => {
                if matches!(input, Input::Start) {
                    self.ask_fits(out);
                    out.timer(TIMER_FIT, now.plus_secs(self.settings.fit_refresh_s));
                }
                self.tick(now, out);
                out.timer(TIMER_TICK, now.plus_secs(1.0));
            }
            Input::Timer { id: TIMER_FIT } => {
                if self.fits_stale && self.fit_request.is_none() {
                    self.ask_fits(out);
                }
                out.timer(TIMER_FIT, now.plus_secs(self.settings.fit_refresh_s));
            }
            Input::Message { key, payload } => {
                if key == keys::BOOKING_EVENTS {
                    if let Some(ev) = decode_or_log::<BookingEvent>(&key, &payload, out) {
                        self.on_booking_event(ev, out);
                    }
                    return;
                }
                if let Some(robot) = key.strip_prefix("umr/schedule/") {
                    if let (Some(view), Some(plan)) = (
                        self.robots.get_mut(robot),
                        decode_or_log::<RobotPlan>(&key, &payload, out),
                    ) {
                        view.plan = plan.tasks;
                        view.charges = plan.charges;
                    }
                    return;
                }
                let Some(robot) = keys::robot_id_of(&key).map(str::to_string) else {
                    return;
                };
                if !self.robots.contains_key(&robot) {
                    return;
                }
                if key.ends_with("/task/event") {
                    if let Some(ev) = decode_or_log::<TaskEvent>(&key, &payload, out) {
                        self.on_task_event(&robot, ev, now, out);
                    }
                } else if key.ends_with("/state") {
                    if let Some(s) = decode_or_log::<RobotState>(&key, &payload, out) {
                        let view = self.robots.get_mut(&robot).expect("known robot");
                        if s.status == RobotStatus::Charging {
                            view.charging_seen = Some(now);
                        }
                        view.state = Some(s);
                        view.last_state_at = Some(now);
                        // A robot that fell silent and speaks again is back.
                        view.online = view.token;
                    }
                }
            }
            Input::Liveliness { key, alive } => {
                let Some(robot) = key.rsplit('/').next().map(str::to_string) else {
                    return;
                };
                if !self.robots.contains_key(&robot) {
                    return;
                }
                self.robots.get_mut(&robot).expect("known robot").token = alive;
                if alive {
                    let view = self.robots.get_mut(&robot).expect("known robot");
                    view.online = true;
                    view.last_state_at = Some(now);
                } else {
                    self.robot_gone(&robot, "the robot went offline", now, out);
                }
            }
            Input::Reply {
                request, payload, ..
            } => {
                if self.fit_request == Some(request) {
                    self.fit_request = None;
                    match decode::<KbaseReply<Vec<TravelFit>>>("kbase", &payload) {
                        Ok(KbaseReply::Ok(fits)) => {
                            if self.cal.update(fits) {
                                out.log(tracing::Level::INFO, "travel times refitted");
                            }
                        }
                        Ok(KbaseReply::Error(e)) => {
                            self.fits_stale = true;
                            out.log(
                                tracing::Level::WARN,
                                format!("cannot get the travel-time fits: {e}"),
                            );
                        }
                        Err(e) => {
                            self.fits_stale = true;
                            out.log(tracing::Level::WARN, format!("bad KBase reply: {e}"));
                        }
                    }
                    return;
                }
                if let Some(event) = self.pending.remove(&request) {
                    match decode::<KbaseReply<serde_json::Value>>("kbase", &payload) {
                        Ok(KbaseReply::Ok(_)) => out.publish(keys::BOOKING_EVENTS, &event),
                        Ok(KbaseReply::Error(e)) => out.log(
                            tracing::Level::WARN,
                            format!(
                                "the KBase refused {:?} of booking #{}: {e}",
                                event.status, event.booking_id
                            ),
                        ),
                        Err(e) => out.log(tracing::Level::WARN, format!("bad KBase reply: {e}")),
                    }
                }
            }
            Input::RequestDone { request } => {
                if self.fit_request == Some(request) {
                    // Ended without a reply: ask again at the next refresh.
                    self.fit_request = None;
                    self.fits_stale = true;
                }
                if let Some(event) = self.pending.remove(&request) {
                    out.log(
                        tracing::Level::WARN,
                        format!(
                            "the KBase did not answer; {:?} of booking #{} is not stored",
                            event.status, event.booking_id
                        ),
                    );
                }
            }
            _ => {}
        }
    }
}
