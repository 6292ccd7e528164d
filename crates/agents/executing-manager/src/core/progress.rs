//! How the executing manager follows the task it sent through the robot's events — accepted,
//! each navigation leg, done or failed — recording each in the KBase, and aborts a task whose
//! booking was cancelled or abandoned.

use umr_agent::Outputs;
use umr_msgs::kbase::{BookingChange, KbaseRequest, NavLeg};
use umr_msgs::{keys, BookingEvent, BookingStatus, SimTime, TaskCommand, TaskEvent};

use super::ExecutingCore;

impl ExecutingCore {
    /// An event of robot `id`'s task: the sent task's progress is recorded (a leg as a
    /// navigation leg, the rest as the booking's change); events of other tasks are ignored.
    pub(super) fn on_task_event(
        &mut self,
        id: &str,
        ev: TaskEvent,
        now: SimTime,
        out: &mut Outputs,
    ) {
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
        let aborting = sent.aborting;
        match ev {
            TaskEvent::Accepted { .. } => sent.accepted = true,
            TaskEvent::Done { .. } | TaskEvent::Failed { .. } => view.sent = None,
            TaskEvent::Step { .. } | TaskEvent::Leg { .. } => {}
        }
        if let Some(leg) = nav_leg(id, &ev) {
            self.kbase(out, KbaseRequest::RecordLeg(leg), None);
        }
        if let Some((change, detail)) = booking_change(ev, aborting) {
            self.record(id, &task, change, detail, now, out);
        }
    }

    /// A booking cancelled or abandoned: never sent again, and its robot told to abort it.
    pub(super) fn on_booking_event(&mut self, ev: BookingEvent, out: &mut Outputs) {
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

/// The navigation leg a leg event of robot `id` reports.
fn nav_leg(id: &str, ev: &TaskEvent) -> Option<NavLeg> {
    let TaskEvent::Leg {
        booking_id,
        stamp,
        distance_m,
        duration_s,
        arrived,
    } = *ev
    else {
        return None;
    };
    Some(NavLeg {
        robot: id.to_string(),
        booking_id: Some(booking_id),
        stamp,
        distance_m,
        duration_s,
        arrived,
    })
}

/// What a task event changes in its booking, with the detail its booking event carries: none
/// for a step or a leg, nor for the failure of an abort we asked for (already recorded as
/// cancelled or abandoned).
fn booking_change(ev: TaskEvent, aborting: bool) -> Option<(BookingChange, Option<String>)> {
    match ev {
        TaskEvent::Accepted { stamp, .. } => Some((
            BookingChange::Executing {
                actual_start: stamp,
            },
            None,
        )),
        TaskEvent::Done {
            stamp, distance_m, ..
        } => Some((
            BookingChange::Completed {
                actual_end: stamp,
                distance_m,
            },
            None,
        )),
        TaskEvent::Failed {
            stamp,
            reason,
            detail,
            distance_m,
            ..
        } if !aborting => Some((
            BookingChange::Failed {
                reason,
                detail: detail.clone(),
                actual_end: Some(stamp),
                distance_m: Some(distance_m),
            },
            Some(detail),
        )),
        TaskEvent::Failed { .. } | TaskEvent::Step { .. } | TaskEvent::Leg { .. } => None,
    }
}
