//! What the scheduling core does with each answer of the KBase, routed by what the request
//! was for ([`Pending`], kept per request id): the bookings loaded at start, a booking or a
//! cancel stored (the request is answered then), a status change stored (its event goes out),
//! and the robots' travel-time fits.

use serde::de::DeserializeOwned;
use umr_agent::{Outputs, QueryId};
use umr_msgs::kbase::{self, Booking, BookingRecord, KbaseReply, TravelFit};
use umr_msgs::{
    decode, keys, BookingEvent, BookingStatus, CancelRefusal, CancelReply, CancelRequest,
    QuoteReply, SimTime,
};

use super::{Active, NewBooking, Pending, SchedulingCore, TIMER_RELOAD};
use crate::tasks;

/// A KBase answer decoded and unwrapped, or what was wrong with it (said to the user or
/// logged).
fn stored<T: DeserializeOwned>(payload: &[u8]) -> Result<T, String> {
    decode::<KbaseReply<T>>("kbase", payload)
        .map_err(|e| e.to_string())
        .and_then(|r| r.into_result().map_err(|e| e.to_string()))
}

impl SchedulingCore {
    pub(super) fn on_kbase_reply(
        &mut self,
        why: Pending,
        payload: &[u8],
        now: SimTime,
        out: &mut Outputs,
    ) {
        match why {
            Pending::Load => self.on_loaded(stored(payload), now, out),
            Pending::Create(new) => {
                self.busy = false;
                self.on_created(stored(payload), new, now, out);
            }
            Pending::CancelLookup { query, req } => {
                self.busy = false;
                let reply = cancel_refusal(&req, payload);
                out.reply_once(query, keys::SCHEDULING_CANCEL, &reply);
            }
            Pending::CancelWrite {
                query,
                booking_id,
                was_executing,
            } => {
                self.busy = false;
                self.on_cancel_stored(stored(payload), query, booking_id, was_executing, now, out);
            }
            Pending::Fits => self.on_fits(stored(payload), now, out),
            Pending::Update { event } => {
                if matches!(
                    decode::<KbaseReply<Booking>>("kbase", payload),
                    Ok(KbaseReply::Ok(_))
                ) {
                    out.publish(keys::BOOKING_EVENTS, &event);
                } else {
                    out.log(
                        tracing::Level::WARN,
                        format!(
                            "the KBase did not store {:?} of booking #{}",
                            event.status, event.booking_id
                        ),
                    );
                }
            }
        }
    }

    /// The current bookings at start: active from now on, and scheduled; or try again soon.
    fn on_loaded(
        &mut self,
        bookings: Result<Vec<Booking>, String>,
        now: SimTime,
        out: &mut Outputs,
    ) {
        match bookings {
            Ok(bookings) => {
                self.load(bookings);
                self.loaded = true;
                out.log(
                    tracing::Level::INFO,
                    format!("loaded {} active bookings", self.active.len()),
                );
                self.replan(now, "the scheduler restarted", out);
            }
            Err(e) => {
                out.log(tracing::Level::WARN, format!("cannot load bookings: {e}"));
                out.timer(TIMER_RELOAD, now.plus_secs(2.0));
            }
        }
    }

    /// A new booking stored: it becomes active, the schedule it was placed in is carried
    /// out, and its requester is told it fits.
    fn on_created(
        &mut self,
        booking: Result<Booking, String>,
        new: NewBooking,
        now: SimTime,
        out: &mut Outputs,
    ) {
        let NewBooking {
            query,
            mut active,
            moves,
            charges,
        } = new;
        let stored = match booking {
            Ok(stored) => stored,
            Err(e) => {
                let reply = QuoteReply::Invalid {
                    error: format!("the booking could not be stored: {e}"),
                };
                out.reply_once(query, keys::SCHEDULING_BOOK, &reply);
                return;
            }
        };
        active.id = stored.id;
        let reply = QuoteReply::Fits {
            booking_id: Some(stored.id),
            robot: active.robot.clone().unwrap_or_default(),
            start: active.planned_start.unwrap_or(now),
            end: active.planned_end().unwrap_or(now),
        };
        out.publish(
            keys::BOOKING_EVENTS,
            &BookingEvent {
                booking_id: stored.id,
                user: active.user.clone(),
                status: BookingStatus::Scheduled,
                robot: active.robot.clone(),
                planned_start: active.planned_start,
                planned_end: active.planned_end(),
                detail: None,
                stamp: now,
            },
        );
        self.active.insert(stored.id, active);
        self.charges = charges;
        self.apply(moves, now, out);
        self.publish_plans(now, out);
        out.reply_once(query, keys::SCHEDULING_BOOK, &reply);
    }

    /// A cancel stored: the booking is over, the rest rescheduled, its owner told.
    fn on_cancel_stored(
        &mut self,
        booking: Result<Booking, String>,
        query: QueryId,
        booking_id: u64,
        was_executing: bool,
        now: SimTime,
        out: &mut Outputs,
    ) {
        let stored = match booking {
            Ok(stored) => stored,
            Err(e) => {
                let reply = CancelReply::Refused {
                    error: format!("the cancel could not be stored: {e}"),
                    kind: CancelRefusal::Unavailable,
                };
                out.reply_once(query, keys::SCHEDULING_CANCEL, &reply);
                return;
            }
        };
        let a = self.active.remove(&booking_id);
        out.publish(
            keys::BOOKING_EVENTS,
            &BookingEvent {
                booking_id,
                user: stored.user.clone(),
                status: BookingStatus::Cancelled,
                robot: a.as_ref().and_then(|a| a.robot.clone()),
                planned_start: a.as_ref().and_then(|a| a.planned_start),
                planned_end: a.as_ref().and_then(|a| a.planned_end()),
                detail: stored.failure_detail.clone(),
                stamp: now,
            },
        );
        self.replan(now, &format!("booking #{booking_id} was cancelled"), out);
        out.reply_once(
            query,
            keys::SCHEDULING_CANCEL,
            &CancelReply::Cancelled {
                booking_id,
                was_executing,
            },
        );
    }

    /// The robots' travel-time fits: new ones reschedule; none means asking again later.
    fn on_fits(&mut self, fits: Result<Vec<TravelFit>, String>, now: SimTime, out: &mut Outputs) {
        let fits = match fits {
            Ok(fits) => fits,
            Err(e) => {
                out.log(
                    tracing::Level::WARN,
                    format!("cannot get the travel-time fits: {e}"),
                );
                self.fits_stale = true;
                return;
            }
        };
        let summary: Vec<String> = fits
            .iter()
            .map(|f| {
                format!(
                    "{} {:?} {:.2} m/s + {:.1} s",
                    f.robot, f.method, f.speed_mps, f.intercept_s
                )
            })
            .collect();
        if self.cal.update(fits) {
            out.log(
                tracing::Level::INFO,
                format!("travel times refitted: {}", summary.join("; ")),
            );
            if self.loaded {
                let cause = "the robots' travel times were refitted from their legs";
                self.replan(now, cause, out);
            }
        }
    }

    fn load(&mut self, bookings: Vec<Booking>) {
        for b in bookings {
            if b.status.is_final() {
                continue;
            }
            let table = match &b.robot {
                Some(r) => self.cal.robot(r),
                None => self.cal.slowest(),
            };
            let Ok((start_loc, end_loc, duration_s)) =
                tasks::shape(&b.spec, table, &self.settings.durations)
            else {
                continue;
            };
            let executing = b.status == BookingStatus::Executing;
            self.active.insert(
                b.id,
                Active {
                    id: b.id,
                    user: b.user,
                    spec: b.spec,
                    window: (b.window_start, b.window_end),
                    duration_s,
                    start_loc,
                    end_loc,
                    robot: b.robot,
                    planned_start: b.planned_start,
                    executing_since: if executing {
                        Some(b.actual_start.or(b.planned_start).unwrap_or(b.updated))
                    } else {
                        None
                    },
                },
            );
        }
    }
}

/// Why a booking not active here cannot be cancelled, from the KBase's record of it: not the
/// requester's, already over, unknown, or the KBase unavailable.
fn cancel_refusal(req: &CancelRequest, payload: &[u8]) -> CancelReply {
    match decode::<KbaseReply<BookingRecord>>("kbase", payload) {
        Ok(KbaseReply::Ok(rec)) => {
            if rec.booking.user != req.user && !req.admin {
                CancelReply::Refused {
                    error: format!("booking #{} is not yours", req.booking_id),
                    kind: CancelRefusal::Forbidden,
                }
            } else {
                CancelReply::Refused {
                    error: format!(
                        "booking #{} is already {:?}",
                        req.booking_id, rec.booking.status
                    )
                    .to_lowercase(),
                    kind: CancelRefusal::AlreadyOver,
                }
            }
        }
        Ok(KbaseReply::Error(e)) if e.kind == kbase::KbaseErrorKind::NotFound => {
            CancelReply::Refused {
                error: format!("there is no booking #{}", req.booking_id),
                kind: CancelRefusal::NotFound,
            }
        }
        Ok(KbaseReply::Error(e)) => CancelReply::Refused {
            error: e.to_string(),
            kind: CancelRefusal::Unavailable,
        },
        Err(e) => CancelReply::Refused {
            error: e.to_string(),
            kind: CancelRefusal::Unavailable,
        },
    }
}
