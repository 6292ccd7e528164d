//! How the scheduling core answers the interface's requests, one at a time so that two
//! requests never take the same slot: a quote places the request and says where it would go;
//! a book places it and asks the KBase to store it (answered `fits` once stored); a cancel
//! asks the KBase to store the cancel (or, for a booking not active here, whether it exists).

use umr_agent::{Outputs, QueryId};
use umr_msgs::kbase::{
    Assignment, BookingChange, CreateBooking, GetBooking, KbaseRequest, UpdateBooking,
};
use umr_msgs::{
    keys, BookingRequest, CancelRefusal, CancelReply, CancelRequest, QuoteReply, SimTime,
};

use super::instance::Key;
use super::{Active, NewBooking, Op, Pending, SchedulingCore};

impl SchedulingCore {
    /// Answers the queued requests in order while the bookings are loaded and no book or
    /// cancel waits for the KBase.
    pub(super) fn pump(&mut self, now: SimTime, out: &mut Outputs) {
        while self.loaded && !self.busy {
            let Some((query, op)) = self.queue.pop_front() else {
                return;
            };
            match op {
                Op::Quote(req) => self.quote(query, &req, now, out),
                Op::Book(req) => self.book(query, req, now, out),
                Op::Cancel(req) => self.cancel(query, req, now, out),
            }
        }
    }

    fn quote(&mut self, query: QueryId, req: &BookingRequest, now: SimTime, out: &mut Outputs) {
        let reply = match self.evaluate_now(req, now, out) {
            Ok((_, placed)) => match placed.tasks.get(&Key::New) {
                Some((robot, start, d)) => QuoteReply::Fits {
                    booking_id: None,
                    robot: robot.clone(),
                    start: *start,
                    end: start.plus_secs(*d as f64),
                },
                None => Self::unplaced(),
            },
            Err(r) => r,
        };
        out.reply_once(query, keys::SCHEDULING_QUOTE, &reply);
    }

    /// Places the request and asks the KBase to store it with its assignment; the moves of
    /// the other bookings are applied once it is stored.
    fn book(&mut self, query: QueryId, req: BookingRequest, now: SimTime, out: &mut Outputs) {
        let (c, placed) = match self.evaluate_now(&req, now, out) {
            Ok(evaluated) => evaluated,
            Err(reply) => return out.reply_once(query, keys::SCHEDULING_BOOK, &reply),
        };
        let Some((robot, start, duration_s)) = placed.tasks.get(&Key::New).cloned() else {
            out.reply_once(query, keys::SCHEDULING_BOOK, &Self::unplaced());
            return;
        };
        let end = start.plus_secs(duration_s as f64);
        let moves = self.moves(&placed);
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
            Pending::Create(NewBooking {
                query,
                active,
                moves,
                charges: placed.charges,
            }),
        );
    }

    fn unplaced() -> QuoteReply {
        QuoteReply::DoesNotFit {
            reason: "the scheduler placed every booking but this one; ask again".into(),
            conflicts: Vec::new(),
            proposals: Vec::new(),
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
}
