//! Each booking's part of the report: its request, what it got, how it ended and its history,
//! the check of what its request was expected to get, and the run's counts of them.

use crate::file::{BookExpect, Booking};

use super::model::{BookResult, BookingReport, ExpectResult, Inputs, Summary};
use super::status::{fmt, is_final, status_name};

/// Every booking's report in the scenario's order, with the checks of what each request got
/// (added to `exps`) and the summary of them all.
pub(super) fn reports(
    i: &Inputs<'_>,
    exps: &mut Vec<ExpectResult>,
) -> (Vec<BookingReport>, Summary) {
    let mut summary = Summary {
        requested: i.scenario.bookings.len(),
        prompts_seen: i.prompts_seen,
        prompts_answered: i.prompts_answered,
        ..Summary::default()
    };
    let mut bookings = Vec::new();
    for (n, b) in i.scenario.bookings.iter().enumerate() {
        let report = report_of(n, b, i);
        exps.extend(answer_expectation(b, report.booked.as_ref()));
        count(&mut summary, &report);
        bookings.push(report);
    }
    totals(&mut summary, i);
    (bookings, summary)
}

/// Booking `n` of the scenario: what it got, how it ended, and every change seen on the bus.
fn report_of(n: usize, b: &Booking, i: &Inputs<'_>) -> BookingReport {
    let booked = i.booked.get(n).cloned().flatten();
    let id = booked.as_ref().and_then(|r| r.booking_id);
    let final_state = id.and_then(|id| i.finals.get(&id).cloned());
    let history = id
        .and_then(|id| i.record.booking_history.get(&id))
        .map(|h| {
            h.iter()
                .map(|(s, t, d)| (status_name(*s), fmt(*t), d.clone()))
                .collect()
        })
        .unwrap_or_default();
    BookingReport {
        label: b.label.clone(),
        user: b.user.clone(),
        request: b.request.clone(),
        booked,
        final_state,
        history,
    }
}

/// The request's own expectation (`expect = "fits"`, the default), unless it takes any answer.
fn answer_expectation(b: &Booking, booked: Option<&BookResult>) -> Option<ExpectResult> {
    let got = booked.map(|r| r.result.as_str()).unwrap_or("not made");
    let want = match b.expect {
        BookExpect::Fits => "fits",
        BookExpect::DoesNotFit => "does_not_fit",
        BookExpect::Refused => "refused",
        BookExpect::Any => return None,
    };
    Some(ExpectResult {
        checked: true,
        what: format!("booking {:?} is answered {want}", b.label),
        ok: got == want,
        detail: match booked {
            Some(r) => format!(
                "got {got} (HTTP {}){}",
                r.http_status,
                r.detail
                    .as_ref()
                    .map(|d| format!(": {d}"))
                    .unwrap_or_default()
            ),
            None => "the booking was never made (the run ended first)".into(),
        },
    })
}

/// Counts one booking: accepted or not, how it ended, and why it did not succeed.
fn count(summary: &mut Summary, b: &BookingReport) {
    let accepted = b.booked.as_ref().is_some_and(|r| r.booking_id.is_some());
    if !accepted {
        if b.booked.is_some() {
            summary.not_accepted += 1;
        }
        return;
    }
    summary.accepted += 1;
    match b.final_state.as_ref().map(|f| f.status.as_str()) {
        Some("completed") => summary.completed += 1,
        Some("failed") => summary.failed += 1,
        Some("aborted") => summary.aborted += 1,
        Some("cancelled") => summary.cancelled += 1,
        _ => summary.not_final += 1,
    }
    if let Some(f) = &b.final_state {
        if f.status != "completed" && is_final(&f.status) {
            let why = f.outcome.clone().unwrap_or_else(|| f.status.clone());
            // "blocked path: at (x, y)" → "blocked path".
            let why = why.split(':').next().unwrap_or("").trim().to_string();
            *summary.outcomes.entry(why).or_default() += 1;
        }
    }
}

/// The run's totals: the success rate, the distance, the legs and the collisions.
fn totals(summary: &mut Summary, i: &Inputs<'_>) {
    summary.success_rate = if summary.accepted > 0 {
        summary.completed as f64 / summary.accepted as f64
    } else {
        0.0
    };
    summary.km_driven = i.record.total_distance_m() / 1000.0;
    summary.legs = i.legs.len();
    summary.navigation_minutes = i.legs.iter().map(|l| l.duration_s).sum::<f64>() / 60.0;
    summary.collisions = i.record.collisions.len();
    summary.collisions_own = i.record.own_collisions();
}
