//! How a booking is read back from its row: the columns, the raw row, and the checks that
//! turn it into a [`Booking`] (a stored value that no longer parses is a `BadRow` error).

use rusqlite::{Connection, OptionalExtension, Row};
use umr_msgs::kbase::Booking;
use umr_msgs::{SimTime, TaskSpec};

use super::{from_json, from_name, not_found, sql_id, Context, Result};

pub(super) const BOOKING_COLUMNS: &str =
    "id, user, spec_json, time_request_json, window_start_ms, window_end_ms,
    status, robot, planned_start_ms, planned_end_ms, actual_start_ms, actual_end_ms,
    failure_reason, failure_detail, distance_m, created_ms, updated_ms";

pub(super) struct RawBooking {
    id: i64,
    user: String,
    spec_json: String,
    when_json: String,
    window_start: i64,
    window_end: i64,
    status: String,
    robot: Option<String>,
    planned_start: Option<i64>,
    planned_end: Option<i64>,
    actual_start: Option<i64>,
    actual_end: Option<i64>,
    failure_reason: Option<String>,
    failure_detail: Option<String>,
    distance_m: Option<f64>,
    created: i64,
    updated: i64,
}

pub(super) fn raw_booking(r: &Row<'_>) -> rusqlite::Result<RawBooking> {
    Ok(RawBooking {
        id: r.get(0)?,
        user: r.get(1)?,
        spec_json: r.get(2)?,
        when_json: r.get(3)?,
        window_start: r.get(4)?,
        window_end: r.get(5)?,
        status: r.get(6)?,
        robot: r.get(7)?,
        planned_start: r.get(8)?,
        planned_end: r.get(9)?,
        actual_start: r.get(10)?,
        actual_end: r.get(11)?,
        failure_reason: r.get(12)?,
        failure_detail: r.get(13)?,
        distance_m: r.get(14)?,
        created: r.get(15)?,
        updated: r.get(16)?,
    })
}

impl RawBooking {
    pub(super) fn into_booking(self) -> Result<Booking> {
        const T: &str = "bookings";
        let spec: TaskSpec = from_json(T, self.id, &self.spec_json)?;
        Ok(Booking {
            id: self.id as u64,
            user: self.user,
            spec,
            when: from_json(T, self.id, &self.when_json)?,
            window_start: SimTime(self.window_start),
            window_end: SimTime(self.window_end),
            status: from_name(T, self.id, &self.status)?,
            robot: self.robot,
            planned_start: self.planned_start.map(SimTime),
            planned_end: self.planned_end.map(SimTime),
            actual_start: self.actual_start.map(SimTime),
            actual_end: self.actual_end.map(SimTime),
            failure_reason: self
                .failure_reason
                .map(|r| from_name(T, self.id, &r))
                .transpose()?,
            failure_detail: self.failure_detail,
            distance_m: self.distance_m,
            created: SimTime(self.created),
            updated: SimTime(self.updated),
        })
    }
}

pub(super) fn read_booking(conn: &Connection, id: u64) -> Result<Booking> {
    let raw = conn
        .query_row(
            &format!("SELECT {BOOKING_COLUMNS} FROM bookings WHERE id = ?1"),
            [sql_id(id)],
            raw_booking,
        )
        .optional()
        .ctx(|| format!("reading booking {id}"))?;
    raw.ok_or_else(|| not_found("booking", id))?.into_booking()
}
