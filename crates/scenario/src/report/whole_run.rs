//! The checks of `[expect_all]`, on the whole run: collisions, nothing confirmed lost, every
//! booking over, and how many completed or ended for each reason.

use crate::file::ExpectAll;
use crate::record::Recorder;

use super::model::{BookingReport, ExpectResult, Inputs, Summary};
use super::status::{is_final, rank, status_name};

/// Every whole-run expectation, in the order the report lists them.
pub(super) fn check(
    i: &Inputs<'_>,
    bookings: &[BookingReport],
    summary: &Summary,
    exps: &mut Vec<ExpectResult>,
) {
    let ea = &i.scenario.expect_all;
    exps.push(collisions(ea, i.record));
    let accepted: Vec<&BookingReport> = bookings
        .iter()
        .filter(|b| b.booked.as_ref().is_some_and(|r| r.booking_id.is_some()))
        .collect();
    if ea.nothing_lost {
        exps.push(nothing_lost(&accepted, i));
    }
    if ea.all_final {
        exps.push(all_final(&accepted));
    }
    if let Some(n) = ea.min_completed {
        exps.push(ExpectResult {
            checked: true,
            what: format!("at least {n} bookings completed"),
            ok: summary.completed >= n as usize,
            detail: format!("{} completed", summary.completed),
        });
    }
    for (what, n) in &ea.min_outcomes {
        exps.push(min_outcome(what, *n, summary));
    }
    if let Some(r) = ea.min_success_rate {
        exps.push(ExpectResult {
            checked: true,
            what: format!("at least {:.0}% of accepted bookings completed", r * 100.0),
            ok: summary.success_rate + 1e-9 >= r,
            detail: format!(
                "{} of {} ({:.0}%)",
                summary.completed,
                summary.accepted,
                summary.success_rate * 100.0
            ),
        });
    }
}

/// At most `max_collisions` of a robot's own doing (the first few of all are listed).
fn collisions(ea: &ExpectAll, record: &Recorder) -> ExpectResult {
    let own = record.own_collisions();
    ExpectResult {
        checked: true,
        what: format!(
            "at most {} collisions of a robot driving into something",
            ea.max_collisions
        ),
        ok: own <= ea.max_collisions as usize,
        detail: if record.collisions.is_empty() {
            "none".into()
        } else {
            format!(
                "{own} driving into something, {} something running into it: {}",
                record.collisions.len() - own,
                record
                    .collisions
                    .iter()
                    .take(6)
                    .map(|(r, c, v, o)| {
                        format!(
                            "{r} ({v:.2} m/s{}) and {} at ({:.1}, {:.1})",
                            if *o { ", its doing" } else { "" },
                            c.with,
                            c.x,
                            c.y
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            )
        },
    }
}

/// Every accepted booking is still listed at the end, in no earlier status than the bus last
/// said (a final one unchanged).
fn nothing_lost(accepted: &[&BookingReport], i: &Inputs<'_>) -> ExpectResult {
    let mut lost = Vec::new();
    for b in accepted {
        let id = b.booked.as_ref().and_then(|r| r.booking_id).unwrap_or(0);
        let Some(f) = &b.final_state else {
            lost.push(format!("{} (#{id}) is gone", b.label));
            continue;
        };
        if let Some(seen) = i.record.last_status(id) {
            let seen = status_name(seen);
            let regressed = if is_final(&seen) {
                f.status != seen
            } else {
                rank(&f.status) < rank(&seen)
            };
            if regressed {
                lost.push(format!(
                    "{} (#{id}) was {seen} and is now {}",
                    b.label, f.status
                ));
            }
        }
    }
    ExpectResult {
        checked: true,
        what: "nothing confirmed is lost".into(),
        ok: i.finals_read && lost.is_empty(),
        detail: if !i.finals_read {
            "the bookings could not be read at the end".into()
        } else if lost.is_empty() {
            format!("all {} accepted bookings are there", accepted.len())
        } else {
            lost.join("; ")
        },
    }
}

/// Every accepted booking is over by the end.
fn all_final(accepted: &[&BookingReport]) -> ExpectResult {
    let open: Vec<String> = accepted
        .iter()
        .filter(|b| !b.final_state.as_ref().is_some_and(|f| is_final(&f.status)))
        .map(|b| {
            format!(
                "{} ({})",
                b.label,
                b.final_state
                    .as_ref()
                    .map(|f| f.status.as_str())
                    .unwrap_or("unknown")
            )
        })
        .collect();
    ExpectResult {
        checked: true,
        what: "every accepted booking is over by the end".into(),
        ok: open.is_empty(),
        detail: if open.is_empty() {
            "yes".into()
        } else {
            format!("still open: {}", open.join(", "))
        },
    }
}

/// At least `n` bookings ended without success for a reason mentioning `what`.
fn min_outcome(what: &str, n: u32, summary: &Summary) -> ExpectResult {
    let got: usize = summary
        .outcomes
        .iter()
        .filter(|(k, _)| k.to_lowercase().contains(&what.to_lowercase()))
        .map(|(_, v)| *v)
        .sum();
    ExpectResult {
        checked: true,
        what: format!("at least {n} bookings not completed because of {what:?}"),
        ok: got >= n as usize,
        detail: format!(
            "{got}; not completed: {}",
            if summary.outcomes.is_empty() {
                "none".to_string()
            } else {
                summary
                    .outcomes
                    .iter()
                    .map(|(k, v)| format!("{k}: {v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        ),
    }
}
