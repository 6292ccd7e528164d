//! The checks of `[[expect]]`: each names a booking (or `*`, every accepted one) and what it
//! must end with: a status, a robot, words of its outcome, bounds on its actual times, and
//! that its owner followed it live (see [`crate::follow`]).

use crate::file::Expect;
use crate::follow::{self, FollowLog, FollowReport, Followed, Truth};

use super::model::{BookingReport, ExpectResult, Inputs};
use super::status::{fmt, parse_t, status_name};

/// Every `[[expect]]` on every booking it names, in the file's order (what her feed showed of
/// each booking followed live goes to `follows`).
pub(super) fn check(
    i: &Inputs<'_>,
    bookings: &[BookingReport],
    exps: &mut Vec<ExpectResult>,
    follows: &mut Vec<FollowReport>,
) {
    for x in &i.scenario.expects {
        let targets = bookings.iter().filter(|b| {
            (x.booking == "*" && b.booked.as_ref().is_some_and(|r| r.booking_id.is_some()))
                || b.label == x.booking
        });
        for b in targets {
            if !x.status.is_empty() {
                exps.push(status(x, b));
            }
            if let Some(r) = &x.robot {
                exps.push(robot(r, b));
            }
            if let Some(c) = &x.outcome_contains {
                exps.push(outcome(c, b));
            }
            times(x, b, exps);
            if x.followed_live {
                exps.push(followed_live(b, i, follows));
            }
        }
    }
}

/// It ends in one of the statuses named.
fn status(x: &Expect, b: &BookingReport) -> ExpectResult {
    let f = b.final_state.as_ref();
    let status = f.map(|f| f.status.clone());
    let want: Vec<String> = x.status.iter().map(|s| status_name(*s)).collect();
    ExpectResult {
        checked: true,
        what: format!("booking {:?} ends {}", b.label, want.join(" or ")),
        ok: status.as_ref().is_some_and(|s| want.contains(s)),
        detail: format!(
            "status {}{}",
            status
                .as_deref()
                .unwrap_or("unknown (never accepted or not found)"),
            f.and_then(|f| f.outcome.as_ref())
                .map(|o| format!(", outcome {o}"))
                .unwrap_or_default()
        ),
    }
}

/// Robot `r` carried it out.
fn robot(r: &str, b: &BookingReport) -> ExpectResult {
    let got = b.final_state.as_ref().and_then(|f| f.robot.clone());
    ExpectResult {
        checked: true,
        what: format!("booking {:?} is done by {r}", b.label),
        ok: got.as_deref() == Some(r),
        detail: format!("robot {}", got.as_deref().unwrap_or("none")),
    }
}

/// Its outcome mentions `c` (case-insensitive).
fn outcome(c: &str, b: &BookingReport) -> ExpectResult {
    let got = b
        .final_state
        .as_ref()
        .and_then(|f| f.outcome.clone())
        .unwrap_or_default();
    ExpectResult {
        checked: true,
        what: format!("booking {:?}'s outcome mentions {c:?}", b.label),
        ok: got.to_lowercase().contains(&c.to_lowercase()),
        detail: format!("outcome {got:?}"),
    }
}

/// Its actual start and end within the bounds given.
fn times(x: &Expect, b: &BookingReport, exps: &mut Vec<ExpectResult>) {
    let f = b.final_state.as_ref();
    let actual_start = f.and_then(|f| parse_t(&f.actual_start));
    let actual_end = f.and_then(|f| parse_t(&f.actual_end));
    for (what, bound, got, before) in [
        ("starts before", x.start_before, actual_start, true),
        ("ends before", x.end_before, actual_end, true),
        ("starts after", x.start_after, actual_start, false),
    ] {
        let Some(bound) = bound else { continue };
        exps.push(ExpectResult {
            checked: true,
            what: format!("booking {:?} {what} {}", b.label, fmt(bound)),
            ok: got.is_some_and(|g| if before { g <= bound } else { g >= bound }),
            detail: match got {
                Some(g) => format!("actually {}", fmt(g)),
                None => "it has no such time".into(),
            },
        });
    }
}

/// Its owner saw its robot live on the Monitor feed while it was carried out.
fn followed_live(
    b: &BookingReport,
    i: &Inputs<'_>,
    follows: &mut Vec<FollowReport>,
) -> ExpectResult {
    let what = format!(
        "{} followed booking {:?}'s robot live on the Monitor feed",
        b.user, b.label
    );
    let f = b.final_state.as_ref();
    let id = b.booked.as_ref().and_then(|r| r.booking_id);
    let robot = f.and_then(|f| f.robot.clone());
    let actual_start = f.and_then(|f| parse_t(&f.actual_start));
    let actual_end = f.and_then(|f| parse_t(&f.actual_end));
    let (ok, detail) = match (id, robot, actual_start, actual_end) {
        (Some(id), Some(robot), Some(start), Some(end)) => {
            let empty = FollowLog::new(&b.user);
            let log = i.follows.get(&b.user).unwrap_or(&empty);
            let text = follow::task_text(&b.request);
            let fr = follow::check(
                log,
                i.truth.unwrap_or(&Truth::default()),
                &Followed {
                    label: &b.label,
                    booking_id: id,
                    robot: &robot,
                    start,
                    end,
                    task_text: &text,
                },
                &follow::Limits::default(),
            );
            let r = (fr.problems.is_empty(), fr.summary());
            follows.push(fr);
            r
        }
        _ => (
            false,
            "the booking was never carried out by a robot (no actual start and end)".into(),
        ),
    };
    ExpectResult {
        what,
        ok,
        checked: true,
        detail,
    }
}
