//! How the scheduling core carries out a schedule: each moved or abandoned booking's change
//! stored in the KBase (its event goes out once stored), and every robot's plan published on
//! `umr/schedule/{robot}` (and stored for the record).

use umr_agent::{Outputs, RequestId};
use umr_msgs::kbase::{self, Assignment, BookingChange, KbaseRequest, UpdateBooking};
use umr_msgs::{keys, BookingEvent, BookingStatus, FailureReason, PlannedTask, RobotPlan, SimTime};

use super::solve::Move;
use super::{Pending, SchedulingCore};

impl SchedulingCore {
    pub(super) fn abandon(&mut self, id: u64, why: &str, now: SimTime, out: &mut Outputs) {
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

    pub(super) fn apply(&mut self, moves: Vec<Move>, now: SimTime, out: &mut Outputs) {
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

    pub(super) fn plans(&self, now: SimTime) -> Vec<RobotPlan> {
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
    pub(super) fn publish_plans(&mut self, now: SimTime, out: &mut Outputs) {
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
}
