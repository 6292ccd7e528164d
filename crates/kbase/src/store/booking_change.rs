//! How one change of a booking is written: checked against the status it is in (a repeated
//! status changes nothing, a forbidden transition is refused), then the booking's row updated
//! and one history row added, in the caller's transaction.

use rusqlite::{params, Connection};
use umr_msgs::kbase::{Assignment, Booking, BookingChange};
use umr_msgs::{BookingStatus, FailureReason, SimTime};

use super::booking_row::read_booking;
use super::{name_of, sql_id, Context, Result, StoreError};

/// Which status changes a booking may go through.
pub fn transition_allowed(from: BookingStatus, to: BookingStatus) -> bool {
    use BookingStatus::*;
    matches!(
        (from, to),
        (Requested, Scheduled | Failed | Cancelled | Aborted)
            | (
                Scheduled,
                Scheduled | Executing | Failed | Cancelled | Aborted
            )
            | (Executing, Completed | Failed | Cancelled | Aborted)
    )
}

/// One row of a booking's history: the status it went to, and with what.
pub(super) struct HistoryRow<'a> {
    pub(super) id: u64,
    pub(super) stamp: SimTime,
    pub(super) status: BookingStatus,
    pub(super) robot: Option<&'a str>,
    pub(super) planned: Option<&'a Assignment>,
    pub(super) reason: Option<&'a FailureReason>,
    pub(super) detail: Option<&'a str>,
}

impl<'a> HistoryRow<'a> {
    /// A row with no assignment, reason or detail.
    pub(super) fn new(
        id: u64,
        stamp: SimTime,
        status: BookingStatus,
        robot: Option<&'a str>,
    ) -> Self {
        HistoryRow {
            id,
            stamp,
            status,
            robot,
            planned: None,
            reason: None,
            detail: None,
        }
    }
}

pub(super) fn insert_history(conn: &Connection, row: &HistoryRow<'_>) -> Result<()> {
    conn.execute(
        "INSERT INTO booking_history (booking_id, stamp_ms, status, robot, planned_start_ms,
             planned_end_ms, reason, detail)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
        params![
            sql_id(row.id),
            row.stamp.0,
            name_of(&row.status),
            row.robot,
            row.planned.map(|a| a.planned_start.0),
            row.planned.map(|a| a.planned_end.0),
            row.reason.map(name_of),
            row.detail,
        ],
    )
    .ctx(|| format!("storing history of booking {}", row.id))?;
    Ok(())
}

/// Applies `change` to booking `id` at `stamp`, with its history row.
pub(super) fn apply_change(
    conn: &Connection,
    id: u64,
    stamp: SimTime,
    change: &BookingChange,
) -> Result<()> {
    let current = read_booking(conn, id)?;
    let to = change.status();
    if current.status == to && repeats(&current, change) {
        return Ok(());
    }
    if !transition_allowed(current.status, to) {
        return Err(StoreError::InvalidTransition {
            id,
            from: current.status,
            to,
        });
    }
    write_change(conn, &current, stamp, change)
}

/// Writes an allowed change of booking `current`: its row and one history row.
fn write_change(
    conn: &Connection,
    current: &Booking,
    stamp: SimTime,
    change: &BookingChange,
) -> Result<()> {
    let to = change.status();
    match change {
        BookingChange::Scheduled { assignment } => schedule(conn, current.id, stamp, assignment),
        BookingChange::Executing { actual_start } => start(conn, current, stamp, *actual_start),
        BookingChange::Completed {
            actual_end,
            distance_m,
        } => complete(conn, current, stamp, *actual_end, *distance_m),
        BookingChange::Failed {
            reason,
            detail,
            actual_end,
            distance_m,
        }
        | BookingChange::Aborted {
            reason,
            detail,
            actual_end,
            distance_m,
        } => end_unsuccessfully(
            conn,
            current,
            stamp,
            &Ending {
                to,
                reason,
                detail,
                actual_end: *actual_end,
                distance_m: *distance_m,
            },
        ),
        BookingChange::Cancelled {
            detail,
            actual_end,
            distance_m,
        } => end_unsuccessfully(
            conn,
            current,
            stamp,
            &Ending {
                to,
                reason: &FailureReason::CancelledByUser,
                detail,
                actual_end: *actual_end,
                distance_m: *distance_m,
            },
        ),
    }
}

/// Whether `change`, to the status the booking is in already, changes nothing: any repeat
/// but `scheduled` with a new assignment (a reschedule).
fn repeats(current: &Booking, change: &BookingChange) -> bool {
    match change {
        BookingChange::Scheduled { assignment } => {
            current.robot.as_deref() == Some(assignment.robot.as_str())
                && current.planned_start == Some(assignment.planned_start)
                && current.planned_end == Some(assignment.planned_end)
        }
        _ => true,
    }
}

fn schedule(conn: &Connection, id: u64, stamp: SimTime, a: &Assignment) -> Result<()> {
    let to = BookingStatus::Scheduled;
    conn.execute(
        "UPDATE bookings SET status = ?2, robot = ?3, planned_start_ms = ?4,
             planned_end_ms = ?5, updated_ms = ?6 WHERE id = ?1",
        params![
            sql_id(id),
            name_of(&to),
            a.robot,
            a.planned_start.0,
            a.planned_end.0,
            stamp.0
        ],
    )
    .ctx(|| format!("updating booking {id}"))?;
    insert_history(
        conn,
        &HistoryRow {
            planned: Some(a),
            ..HistoryRow::new(id, stamp, to, Some(&a.robot))
        },
    )
}

fn start(
    conn: &Connection,
    current: &Booking,
    stamp: SimTime,
    actual_start: SimTime,
) -> Result<()> {
    let (id, to) = (current.id, BookingStatus::Executing);
    conn.execute(
        "UPDATE bookings SET status = ?2, actual_start_ms = ?3, updated_ms = ?4 WHERE id = ?1",
        params![sql_id(id), name_of(&to), actual_start.0, stamp.0],
    )
    .ctx(|| format!("updating booking {id}"))?;
    insert_history(
        conn,
        &HistoryRow::new(id, stamp, to, current.robot.as_deref()),
    )
}

fn complete(
    conn: &Connection,
    current: &Booking,
    stamp: SimTime,
    actual_end: SimTime,
    distance_m: f64,
) -> Result<()> {
    let (id, to) = (current.id, BookingStatus::Completed);
    conn.execute(
        "UPDATE bookings SET status = ?2, actual_end_ms = ?3, distance_m = ?4,
             updated_ms = ?5 WHERE id = ?1",
        params![sql_id(id), name_of(&to), actual_end.0, distance_m, stamp.0],
    )
    .ctx(|| format!("updating booking {id}"))?;
    insert_history(
        conn,
        &HistoryRow::new(id, stamp, to, current.robot.as_deref()),
    )
}

/// How a booking ends without completing: failed, aborted or cancelled.
struct Ending<'a> {
    to: BookingStatus,
    reason: &'a FailureReason,
    detail: &'a str,
    actual_end: Option<SimTime>,
    distance_m: Option<f64>,
}

fn end_unsuccessfully(
    conn: &Connection,
    current: &Booking,
    stamp: SimTime,
    end: &Ending<'_>,
) -> Result<()> {
    // A booking that never started has no actual end.
    let actual_end = end.actual_end.or(current.actual_start.map(|_| stamp));
    conn.execute(
        "UPDATE bookings SET status = ?2, failure_reason = ?3, failure_detail = ?4,
             actual_end_ms = COALESCE(?5, actual_end_ms), distance_m = COALESCE(?6, distance_m),
             updated_ms = ?7 WHERE id = ?1",
        params![
            sql_id(current.id),
            name_of(&end.to),
            name_of(end.reason),
            end.detail,
            actual_end.map(|t| t.0),
            end.distance_m,
            stamp.0
        ],
    )
    .ctx(|| format!("updating booking {}", current.id))?;
    insert_history(
        conn,
        &HistoryRow {
            reason: Some(end.reason),
            detail: Some(end.detail),
            ..HistoryRow::new(current.id, stamp, end.to, current.robot.as_deref())
        },
    )
}
