//! The kbase's bookings: creating one (with its first history rows), changing it
//! ([`super::booking_change`]), and reading one, its history, or a filtered list.

use rusqlite::params;
use umr_msgs::kbase::{
    BookingChange, BookingFilter, BookingRecord, CreateBooking, HistoryEntry, ListBookings,
    UpdateBooking, MAX_LIST,
};
use umr_msgs::{kbase::Booking, BookingStatus, SimTime};

use super::booking_change::{apply_change, insert_history, HistoryRow};
use super::booking_row::{raw_booking, read_booking, RawBooking, BOOKING_COLUMNS};
use super::{check_user_name, from_name, sql_id, to_json, Context, Result, Store, StoreError};

impl Store {
    /// durably, and returns it with its id.
    pub fn create_booking(&mut self, req: &CreateBooking, now: SimTime) -> Result<Booking> {
        check_user_name(&req.user)?;
        if req.window_end < req.window_start {
            return Err(StoreError::Invalid {
                what: "window",
                detail: "window_end is before window_start".into(),
            });
        }
        let now = req.stamp.unwrap_or(now);
        let spec_json = to_json(&req.spec);
        let when_json = to_json(&req.when);
        let tx = self.write_tx()?;
        tx.execute(
            "INSERT INTO bookings (user, spec_json, kind, start_location, end_location,
                 time_request_json, window_start_ms, window_end_ms, status, created_ms, updated_ms)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'requested', ?9, ?9)",
            params![
                req.user,
                spec_json,
                req.spec.kind_name(),
                req.spec.start_location(),
                req.spec.end_location(),
                when_json,
                req.window_start.0,
                req.window_end.0,
                now.0,
            ],
        )
        .ctx(|| "storing booking".into())?;
        let id = u64::try_from(tx.last_insert_rowid()).map_err(|_| StoreError::Invalid {
            what: "booking id",
            detail: "negative rowid".into(),
        })?;
        insert_history(
            &tx,
            &HistoryRow::new(id, now, BookingStatus::Requested, None),
        )?;
        if let Some(a) = &req.schedule {
            apply_change(
                &tx,
                id,
                now,
                &BookingChange::Scheduled {
                    assignment: a.clone(),
                },
            )?;
        }
        let booking = read_booking(&tx, id)?;
        tx.commit().ctx(|| format!("committing booking {id}"))?;
        Ok(booking)
    }

    /// Applies one change to a booking, with its history row, durably. Repeating the current
    /// status is a no-op (a retried request changes nothing), except `scheduled` with a new
    /// assignment, which is a reschedule.
    pub fn update_booking(&mut self, req: &UpdateBooking, now: SimTime) -> Result<Booking> {
        let stamp = req.stamp.unwrap_or(now);
        let tx = self.write_tx()?;
        apply_change(&tx, req.booking_id, stamp, &req.change)?;
        let booking = read_booking(&tx, req.booking_id)?;
        tx.commit()
            .ctx(|| format!("committing booking {}", req.booking_id))?;
        Ok(booking)
    }

    pub fn booking(&self, id: u64) -> Result<Booking> {
        read_booking(&self.conn, id)
    }

    /// A booking with its whole history, oldest change first.
    pub fn booking_record(&self, id: u64) -> Result<BookingRecord> {
        let booking = read_booking(&self.conn, id)?;
        let mut st = self
            .conn
            .prepare(
                "SELECT id, stamp_ms, status, robot, planned_start_ms, planned_end_ms, reason, detail
                 FROM booking_history WHERE booking_id = ?1 ORDER BY id",
            )
            .ctx(|| "reading history".into())?;
        let raw = st
            .query_map([sql_id(id)], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, Option<String>>(3)?,
                    r.get::<_, Option<i64>>(4)?,
                    r.get::<_, Option<i64>>(5)?,
                    r.get::<_, Option<String>>(6)?,
                    r.get::<_, Option<String>>(7)?,
                ))
            })
            .and_then(|rows| rows.collect::<rusqlite::Result<Vec<_>>>())
            .ctx(|| format!("reading history of booking {id}"))?;
        let mut history = Vec::with_capacity(raw.len());
        for (row, stamp, status, robot, ps, pe, reason, detail) in raw {
            history.push(HistoryEntry {
                stamp: SimTime(stamp),
                status: from_name("booking_history", row, &status)?,
                robot,
                planned_start: ps.map(SimTime),
                planned_end: pe.map(SimTime),
                reason: reason
                    .map(|r| from_name("booking_history", row, &r))
                    .transpose()?,
                detail,
            });
        }
        Ok(BookingRecord { booking, history })
    }

    pub fn list_bookings(&self, q: &ListBookings) -> Result<Vec<Booking>> {
        let limit = q.limit.unwrap_or(MAX_LIST).min(MAX_LIST);
        let (cond, order) = match q.filter {
            BookingFilter::Current => (
                "status IN ('requested', 'scheduled', 'executing')",
                "COALESCE(planned_start_ms, window_start_ms), id",
            ),
            BookingFilter::Past => (
                "status IN ('completed', 'failed', 'cancelled', 'aborted')",
                "updated_ms DESC, id DESC",
            ),
            BookingFilter::All => ("1", "id DESC"),
        };
        // Only fixed fragments above are spliced; every value is a parameter.
        let sql = format!(
            "SELECT {BOOKING_COLUMNS} FROM bookings WHERE {cond} AND (?1 IS NULL OR user = ?1)
             ORDER BY {order} LIMIT ?2"
        );
        let mut st = self.conn.prepare(&sql).ctx(|| "listing bookings".into())?;
        let rows = st
            .query_map(params![q.user, limit], raw_booking)
            .and_then(|rows| rows.collect::<rusqlite::Result<Vec<_>>>())
            .ctx(|| "listing bookings".into())?;
        rows.into_iter().map(RawBooking::into_booking).collect()
    }
}
