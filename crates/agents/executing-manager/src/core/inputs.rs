//! The executing manager's inputs, one step each: the tick (and the start), the fit refresh,
//! the messages it follows (booking events, plans, robot states and task events, routed by
//! key), the robot managers' liveliness, and the KBase's answers.

use umr_agent::decode_or_log;
use umr_agent::{Input, Outputs, RequestId};
use umr_msgs::kbase::{KbaseReply, TravelFit};
use umr_msgs::{
    decode, keys, BookingEvent, RobotPlan, RobotState, RobotStatus, SimTime, TaskEvent,
};

use super::{ExecutingCore, TIMER_FIT, TIMER_TICK};

/// A message the executing manager follows, told apart by its key.
enum Feed<'a> {
    BookingEvent,
    Plan { robot: &'a str },
    TaskEvent { robot: &'a str },
    State { robot: &'a str },
}

impl<'a> Feed<'a> {
    fn of(key: &'a str) -> Option<Feed<'a>> {
        if key == keys::BOOKING_EVENTS {
            return Some(Feed::BookingEvent);
        }
        if let Some(robot) = keys::schedule_of(key) {
            return Some(Feed::Plan { robot });
        }
        if let Some(robot) = keys::robot_task_event_of(key) {
            return Some(Feed::TaskEvent { robot });
        }
        keys::robot_state_of(key).map(|robot| Feed::State { robot })
    }
}

impl ExecutingCore {
    pub(super) fn on_input(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        match input {
            Input::Start => {
                self.ask_fits(out);
                out.timer(TIMER_FIT, now.plus_secs(self.settings.fit_refresh_s));
                self.on_tick(now, out);
            }
            Input::Timer { id: TIMER_TICK } => self.on_tick(now, out),
            Input::Timer { id: TIMER_FIT } => {
                if self.fits_stale && self.fit_request.is_none() {
                    self.ask_fits(out);
                }
                out.timer(TIMER_FIT, now.plus_secs(self.settings.fit_refresh_s));
            }
            Input::Message { key, payload } => self.on_message(&key, &payload, now, out),
            Input::Liveliness { key, alive } => self.on_liveliness(&key, alive, now, out),
            Input::Reply {
                request, payload, ..
            } => self.on_reply(request, &payload, out),
            Input::RequestDone { request } => self.on_request_done(request, out),
            _ => {}
        }
    }

    /// Once a second: every robot looked at, and the next tick.
    fn on_tick(&mut self, now: SimTime, out: &mut Outputs) {
        self.tick(now, out);
        out.timer(TIMER_TICK, now.plus_secs(1.0));
    }

    fn on_message(&mut self, key: &str, payload: &[u8], now: SimTime, out: &mut Outputs) {
        match Feed::of(key) {
            Some(Feed::BookingEvent) => {
                if let Some(ev) = decode_or_log::<BookingEvent>(key, payload, out) {
                    self.on_booking_event(ev, out);
                }
            }
            Some(Feed::Plan { robot }) => {
                let plan = decode_or_log::<RobotPlan>(key, payload, out);
                if let (Some(view), Some(plan)) = (self.robots.get_mut(robot), plan) {
                    view.plan = plan.tasks;
                    view.charges = plan.charges;
                }
            }
            Some(Feed::TaskEvent { robot }) if self.robots.contains_key(robot) => {
                if let Some(ev) = decode_or_log::<TaskEvent>(key, payload, out) {
                    self.on_task_event(robot, ev, now, out);
                }
            }
            Some(Feed::State { robot }) if self.robots.contains_key(robot) => {
                if let Some(s) = decode_or_log::<RobotState>(key, payload, out) {
                    self.on_robot_state(robot, s, now);
                }
            }
            _ => {}
        }
    }

    fn on_robot_state(&mut self, robot: &str, s: RobotState, now: SimTime) {
        let view = self.robots.get_mut(robot).expect("known robot");
        if s.status == RobotStatus::Charging {
            view.charging_seen = Some(now);
        }
        view.state = Some(s);
        view.last_state_at = Some(now);
        // A robot that fell silent and speaks again is back.
        view.online = view.token;
    }

    /// A robot manager's token came (the robot is online) or went (its task fails).
    fn on_liveliness(&mut self, key: &str, alive: bool, now: SimTime, out: &mut Outputs) {
        let Some(robot) = keys::robot_manager_alive_of(key) else {
            return;
        };
        let Some(view) = self.robots.get_mut(robot) else {
            return;
        };
        view.token = alive;
        if alive {
            view.online = true;
            view.last_state_at = Some(now);
        } else {
            self.robot_gone(robot, "the robot went offline", now, out);
        }
    }

    /// A KBase answer: the travel-time fits, or a stored change whose event now goes out.
    fn on_reply(&mut self, request: RequestId, payload: &[u8], out: &mut Outputs) {
        if self.fit_request == Some(request) {
            self.fit_request = None;
            self.on_fits(payload, out);
            return;
        }
        if let Some(event) = self.pending.remove(&request) {
            match decode::<KbaseReply<serde_json::Value>>("kbase", payload) {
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

    fn on_fits(&mut self, payload: &[u8], out: &mut Outputs) {
        match decode::<KbaseReply<Vec<TravelFit>>>("kbase", payload) {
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
    }

    /// A KBase request that ended without an answer.
    fn on_request_done(&mut self, request: RequestId, out: &mut Outputs) {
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
}
