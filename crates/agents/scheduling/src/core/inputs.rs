//! The scheduling core's inputs, one step each: the start (load the bookings, start the
//! timers), the interface's requests (queued, answered one at a time), the KBase's answers
//! (routed by request id), the robots' states and task events (routed by key), the robot
//! managers' liveliness, and the timers (overruns, republishing, reloading, the offline grace
//! period, travel-time refits).

use umr_agent::{Input, Output, Outputs, QueryId, RequestId};
use umr_msgs::kbase::{BookingFilter, KbaseRequest, ListBookings};
use umr_msgs::{
    decode, keys, BookingRequest, CancelRefusal, CancelReply, CancelRequest, QuoteReply,
    RobotState, SimTime, TaskEvent,
};

use super::{
    Op, Pending, SchedulingCore, TIMER_FIT, TIMER_GRACE, TIMER_OVERRUN, TIMER_RELOAD,
    TIMER_REPUBLISH,
};

/// A message the core subscribes to, told apart by its key.
enum Feed<'a> {
    State { robot: &'a str },
    TaskEvent { robot: &'a str },
}

impl<'a> Feed<'a> {
    fn of(key: &'a str) -> Option<Feed<'a>> {
        if let Some(robot) = keys::robot_task_event_of(key) {
            return Some(Feed::TaskEvent { robot });
        }
        keys::robot_state_of(key).map(|robot| Feed::State { robot })
    }
}

impl SchedulingCore {
    pub(super) fn on_input(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        match input {
            Input::Start => self.on_start(now, out),
            Input::Query { id, key, payload } => self.on_query(id, &key, &payload, now, out),
            Input::Reply {
                request, payload, ..
            } => self.on_answer(request, &payload, now, out),
            Input::RequestDone { request } => {
                // A request that finished without any reply: the KBase did not answer.
                let unavailable =
                    br#"{"error":{"kind":"storage","detail":"the KBase did not answer"}}"#;
                self.on_answer(request, unavailable, now, out);
            }
            Input::Message { key, payload } => self.on_message(&key, &payload, now, out),
            Input::Liveliness { key, alive } => self.on_liveliness(&key, alive, now, out),
            Input::Timer { id } => self.on_timer(id, now, out),
            Input::Stop => {}
        }
    }

    /// Starts (or restarts, when the bookings could not be loaded): robots not yet seen
    /// online start their grace period, the bookings are asked for, the timers started.
    fn on_start(&mut self, now: SimTime, out: &mut Outputs) {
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

    /// Queues a quote, book or cancel request (answering a malformed one at once).
    fn on_query(
        &mut self,
        id: QueryId,
        key: &str,
        payload: &[u8],
        now: SimTime,
        out: &mut Outputs,
    ) {
        let op = match key {
            keys::SCHEDULING_QUOTE => decode::<BookingRequest>(key, payload).map(Op::Quote),
            keys::SCHEDULING_BOOK | keys::SCHEDULING_CONFIRM => {
                decode::<BookingRequest>(key, payload).map(Op::Book)
            }
            keys::SCHEDULING_CANCEL => match decode::<CancelRequest>(key, payload) {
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
                out.0.push(Output::ReplyDone { query: id });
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

    /// A KBase answer, to whichever request it belongs; then the queued requests go on.
    fn on_answer(&mut self, request: RequestId, payload: &[u8], now: SimTime, out: &mut Outputs) {
        if let Some(why) = self.pending.remove(&request) {
            self.on_kbase_reply(why, payload, now, out);
            self.pump(now, out);
        }
    }

    /// A robot's state or task event (of a robot the core schedules).
    fn on_message(&mut self, key: &str, payload: &[u8], now: SimTime, out: &mut Outputs) {
        match Feed::of(key) {
            Some(Feed::TaskEvent { robot }) if self.robots.contains_key(robot) => {
                if let Some(ev) = crate::decode_or_log::<TaskEvent>(key, payload, out) {
                    self.on_task_event(robot, ev, now, out);
                }
            }
            Some(Feed::State { robot }) if self.robots.contains_key(robot) => {
                if let Some(s) = crate::decode_or_log::<RobotState>(key, payload, out) {
                    self.on_robot_state(robot, &s);
                }
            }
            _ => {}
        }
    }

    /// Where a robot is (the nearest named location) and its charge.
    fn on_robot_state(&mut self, robot: &str, s: &RobotState) {
        let loc = self.cal.nominal().nearest(s.floor, s.pose.x, s.pose.y);
        if let Some(r) = self.robots.get_mut(robot) {
            if let Some(loc) = loc {
                r.location = loc;
            }
            r.battery = Some(s.battery);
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

    /// A robot manager's token came or went: a robot gone loses its executing task at once
    /// and its future ones after the grace period; a robot back is scheduled again.
    fn on_liveliness(&mut self, key: &str, alive: bool, now: SimTime, out: &mut Outputs) {
        let Some(robot) = keys::robot_manager_alive_of(key) else {
            return;
        };
        let changed = match self.robots.get_mut(robot) {
            Some(r) if r.online != alive => {
                r.online = alive;
                r.offline_since = (!alive).then_some(now);
                true
            }
            _ => false,
        };
        if changed && !alive {
            // Its executing task is failed by the executing manager (which sees the same token
            // vanish); its future tasks move after the grace period.
            self.active
                .retain(|_, a| !(a.robot.as_deref() == Some(robot) && a.executing_since.is_some()));
            out.timer(
                TIMER_GRACE,
                now.plus_secs(self.settings.offline_grace_s as f64 + 1.0),
            );
        }
        if changed && alive && self.loaded {
            self.replan(now, &format!("{robot} came back online"), out);
        }
    }

    fn on_timer(&mut self, id: u64, now: SimTime, out: &mut Outputs) {
        match id {
            TIMER_OVERRUN => {
                self.check_overruns(now, out);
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
            TIMER_RELOAD => self.on_start(now, out),
            TIMER_FIT => {
                if self.fits_stale {
                    self.ask_fits(out);
                }
                out.timer(TIMER_FIT, now.plus_secs(self.settings.fit_refresh_s as f64));
            }
            TIMER_GRACE if self.loaded => self.grace_over(now, out),
            _ => {}
        }
    }

    /// Reschedules if a task ran over its planned end or a robot's battery drifted from the
    /// charge its schedule was made with.
    fn check_overruns(&mut self, now: SimTime, out: &mut Outputs) {
        let overran = self.active.values().find(|a| {
            a.executing_since.is_some() && a.planned_end().is_some_and(|e| e.plus_secs(30.0) < now)
        });
        let cause = overran
            .map(|a| format!("booking #{} ran over its planned end", a.id))
            .or_else(|| self.battery_drifted());
        if let (Some(cause), true) = (cause, self.loaded) {
            self.replan(now, &cause, out);
        }
    }

    /// An offline robot's grace period is over: its tasks move to the others.
    fn grace_over(&mut self, now: SimTime, out: &mut Outputs) {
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
}
