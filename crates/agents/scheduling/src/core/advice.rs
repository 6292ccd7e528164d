//! How the scheduling core answers a request: the request as a candidate task, placed among
//! the accepted bookings with `umr_schedule::advice::place_request` (where it and every booking
//! go), or why it does not fit — the bookings it collides with, and start times on the
//! proposal grid at which it would.

use std::collections::BTreeSet;

use umr_agent::Outputs;
use umr_msgs::{BookingRequest, QuoteReply, SimTime};
use umr_schedule::advice::{self, AdviceError, RequestAnswer};

use super::instance::{abs, booking_of, Candidate};
use super::solve::{Fit, Placement};
use super::SchedulingCore;
use crate::tasks;

/// Why a request could not be evaluated against the current bookings.
enum Refused {
    Reply(QuoteReply),
    /// The accepted bookings themselves no longer fit: reschedule first.
    NeedsReplan,
}

impl SchedulingCore {
    fn candidate(&self, req: &BookingRequest, now: SimTime) -> Result<Candidate, String> {
        let (start_loc, end_loc, duration_s) =
            tasks::shape(&req.spec, self.cal.slowest(), &self.settings.durations)
                .map_err(|r| r.0)?;
        let window = tasks::window(
            &req.when,
            now,
            self.settings.lead_s,
            self.settings.asap_horizon_s,
        )
        .map_err(|r| r.0)?;
        Ok(Candidate {
            spec: req.spec.clone(),
            window,
            duration_s,
            start_loc,
            end_loc,
        })
    }

    /// Places a request among the accepted bookings (`advice::place_request`): where it and
    /// every booking go, or why it does not fit — the bookings it collides with, and start
    /// times on the proposal grid from the earliest one at which it would fit.
    fn evaluate(
        &self,
        req: &BookingRequest,
        now: SimTime,
    ) -> Result<(Candidate, Placement), Refused> {
        let c = self
            .candidate(req, now)
            .map_err(|error| Refused::Reply(QuoteReply::Invalid { error }))?;
        if !self.robots.values().any(|r| self.schedulable(r, now)) {
            return Err(Refused::Reply(QuoteReply::DoesNotFit {
                reason: "no robot is online to take it".into(),
                conflicts: Vec::new(),
                proposals: Vec::new(),
            }));
        }
        let none = BTreeSet::new();
        let refuse = |why: String| Refused::Reply(self.does_not_fit(&c, now, why));
        let accepted = self.build(now, None, &none).map_err(refuse)?;
        let request = self.request_task(&c, now, &accepted).map_err(refuse)?;
        match advice::place_request(&accepted.inst, &request, self.advice_deadline()) {
            Ok(RequestAnswer::Fits { plan, .. }) => {
                let mut joint = accepted;
                joint.push_request(request, &c.spec);
                let (schedule, charges) = plan.to_assignments(&joint.inst);
                let placed = self.place(now, &joint, &schedule, &charges);
                Ok((c, placed))
            }
            Ok(RequestAnswer::DoesNotFit {
                collides_with,
                proposals_s,
            }) => Err(Refused::Reply(self.collides(
                &c,
                now,
                &collides_with,
                &proposals_s,
            ))),
            Err(AdviceError::AcceptedInfeasible) => Err(Refused::NeedsReplan),
            Ok(RequestAnswer::Undecided) | Err(AdviceError::Undecided) => {
                // Undecided in time: one solve with the request (exact, then heuristic).
                match self.solve(now, Some(&c), &none, self.settings.solve_limit_s()) {
                    Fit::Placed(placed) => Ok((c, placed)),
                    Fit::Impossible(why) => Err(refuse(why)),
                }
            }
            Err(AdviceError::Invalid(e)) => {
                Err(refuse(format!("the scheduling problem was refused: {e}")))
            }
        }
    }

    /// The answer to a request the advice found colliding with `collides_with` (task ids),
    /// fitting from the first of `proposals_s` (instance seconds) on.
    fn collides(
        &self,
        c: &Candidate,
        now: SimTime,
        collides_with: &[String],
        proposals_s: &[i64],
    ) -> QuoteReply {
        let conflicts: Vec<u64> = collides_with
            .iter()
            .filter_map(|id| booking_of(id))
            .collect();
        let reason = reason(
            &conflicts,
            "a robot cannot get there and do it within the requested time",
        );
        let proposals = match proposals_s.first() {
            Some(&s) => self.grid_proposals(c, now, abs(now, s)),
            None => Vec::new(),
        };
        QuoteReply::DoesNotFit {
            reason,
            conflicts,
            proposals,
        }
    }

    /// [`Self::evaluate`], rescheduling first if the accepted bookings no longer fit together
    /// (an overrun or a lost robot not yet acted on).
    pub(super) fn evaluate_now(
        &mut self,
        req: &BookingRequest,
        now: SimTime,
        out: &mut Outputs,
    ) -> Result<(Candidate, Placement), QuoteReply> {
        let first = match self.evaluate(req, now) {
            Err(Refused::NeedsReplan) => {
                self.replan(now, "the accepted bookings no longer fit together", out);
                self.evaluate(req, now)
            }
            other => other,
        };
        first.map_err(|r| match r {
            Refused::Reply(reply) => reply,
            Refused::NeedsReplan => QuoteReply::DoesNotFit {
                reason: "the accepted bookings no longer fit together and are being \
                         rescheduled; ask again in a moment"
                    .into(),
                conflicts: Vec::new(),
                proposals: Vec::new(),
            },
        })
    }

    /// A does-not-fit answer when the advice could not decide: the bookings planned within
    /// the request's reach, and grid proposals from its window's start.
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
        if !online {
            return QuoteReply::DoesNotFit {
                reason: "no robot is online to take it".into(),
                conflicts,
                proposals: Vec::new(),
            };
        }
        QuoteReply::DoesNotFit {
            reason: reason(&conflicts, &why),
            conflicts,
            proposals: self.grid_proposals(c, now, c.window.0),
        }
    }

    /// The earliest start times on the proposal grid, from `from` on, at which the request
    /// would fit as an exact time.
    fn grid_proposals(&self, c: &Candidate, now: SimTime, from: SimTime) -> Vec<SimTime> {
        let step_ms = self.settings.proposal_step_s.max(60) * 1000;
        let earliest = now
            .plus_secs(self.settings.lead_s as f64)
            .max(c.window.0)
            .max(from);
        let mut t = SimTime((earliest.0 + step_ms - 1).div_euclid(step_ms) * step_ms);
        let last = now.plus_secs(self.settings.proposal_horizon_s as f64);
        let mut found = Vec::new();
        while t <= last && found.len() < self.settings.proposals {
            let probe = Candidate {
                window: (t, t),
                ..c.clone()
            };
            let limit = self.settings.probe_limit_s();
            if let Fit::Placed(_) = self.solve(now, Some(&probe), &BTreeSet::new(), limit) {
                found.push(t);
            }
            t = SimTime(t.0 + step_ms);
        }
        found
    }
}

/// Why a request does not fit: the bookings it collides with, or `otherwise`.
fn reason(conflicts: &[u64], otherwise: &str) -> String {
    if conflicts.is_empty() {
        return format!("it cannot fit in the requested time ({otherwise})");
    }
    let list: Vec<String> = conflicts.iter().map(|id| format!("#{id}")).collect();
    format!(
        "every robot is busy then: it collides with booking{} {}",
        if list.len() == 1 { "" } else { "s" },
        list.join(", ")
    )
}
