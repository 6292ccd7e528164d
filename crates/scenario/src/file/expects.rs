//! The expectations of a scenario: on each booking (`[[expect]]`, by label or `*` for every
//! one) and on the whole run (`[expect_all]`).

use std::collections::BTreeSet;

use super::context::Context;
use super::raw::RawExpect;
use super::scenario::{Expect, ExpectAll};
use super::times::parse_status;

/// `[[expect]]`: the statuses, robot, outcome and time bounds a booking must end with.
pub(super) fn expects(
    raw: &[RawExpect],
    labels: &BTreeSet<String>,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> Vec<Expect> {
    raw.iter()
        .enumerate()
        .map(|(i, x)| expect(i, x, labels, cx, p))
        .collect()
}

/// `expect[i]`.
fn expect(
    i: usize,
    x: &RawExpect,
    labels: &BTreeSet<String>,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> Expect {
    let what = format!("expect[{i}] ({})", x.booking);
    if x.booking != "*" && !labels.contains(&x.booking) {
        p.push(format!(
            "{what}.booking: no booking labelled {:?}",
            x.booking
        ));
    }
    let mut status = Vec::new();
    for s in &x.status {
        match parse_status(s) {
            Ok(s) => status.push(s),
            Err(e) => p.push(format!("{what}.status: {e}")),
        }
    }
    let mut bound = |f: &str, v: &Option<String>| {
        v.as_ref()
            .and_then(|s| cx.clock.time(&format!("{what}.{f}"), s, p))
    };
    let start_before = bound("start_before", &x.start_before);
    let end_before = bound("end_before", &x.end_before);
    let start_after = bound("start_after", &x.start_after);
    if x.followed_live && x.booking == "*" {
        p.push(format!(
            "{what}.followed_live: name one booking's label (its owner follows it), not `*`"
        ));
    }
    Expect {
        booking: x.booking.clone(),
        status,
        robot: x.robot.clone(),
        outcome_contains: x.outcome_contains.clone(),
        start_before,
        end_before,
        start_after,
        followed_live: x.followed_live,
    }
}

/// `[expect_all]`: a success rate is a share.
pub(super) fn check_expect_all(all: &ExpectAll, p: &mut Vec<String>) {
    if let Some(r) = all.min_success_rate {
        if !(0.0..=1.0).contains(&r) {
            p.push(format!(
                "expect_all.min_success_rate must be within 0..=1, got {r}"
            ));
        }
    }
}
