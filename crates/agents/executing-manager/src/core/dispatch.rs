//! When the executing manager sends each robot its next task or charge stop: once a second it
//! looks at every robot, notices one that went silent or did not accept its task in time, and
//! sends an idle robot the first planned task (or the charge stop before it) when, driving from
//! where it is with its own travel times, it would otherwise arrive late.

use umr_agent::Outputs;
use umr_msgs::kbase::BookingChange;
use umr_msgs::{keys, FailureReason, PlannedTask, RobotStatus, SimTime, TaskCommand};

use super::{ExecutingCore, RobotView, Sent};
use umr_travel::TravelTable;

impl ExecutingCore {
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

    pub(super) fn tick(&mut self, now: SimTime, out: &mut Outputs) {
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
    pub(super) fn robot_gone(&mut self, id: &str, why: &str, now: SimTime, out: &mut Outputs) {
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
}
