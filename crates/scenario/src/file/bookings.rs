//! The bookings of a scenario: those written one by one (`[[book]]`), each checked against the
//! map and the config's demo accounts, and those drawn at random (`[[random_bookings]]`) from
//! the scenario's seed, so that a run is the same each time.

use std::collections::BTreeSet;

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use umr_interface::timefmt;
use umr_msgs::SimTime;

use super::context::Context;
use super::raw::{RawBook, RawRandom};
use super::scenario::{BookExpect, Booking, When};

/// Every booking of the scenario, in the order they are made, with the labels and the users
/// who book.
#[derive(Default)]
pub(super) struct Bookings {
    pub(super) list: Vec<Booking>,
    pub(super) labels: BTreeSet<String>,
    pub(super) users: BTreeSet<String>,
}

/// The written bookings, then the random ones drawn with `seed`, sorted by when they are made.
pub(super) fn bookings(
    book: &[RawBook],
    random: &[RawRandom],
    seed: u64,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> Bookings {
    let mut out = Bookings::default();
    for (i, b) in book.iter().enumerate() {
        written(i, b, cx, &mut out, p);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for (i, r) in random.iter().enumerate() {
        drawn(i, r, &mut rng, cx, &mut out, p);
    }
    out.list.sort_by_key(|b| b.at);
    out
}

/// `book[i]`.
fn written(i: usize, b: &RawBook, cx: &Context<'_>, out: &mut Bookings, p: &mut Vec<String>) {
    let what = format!("book[{i}] ({})", b.label);
    if !out.labels.insert(b.label.clone()) || b.label == "*" {
        p.push(format!("{what}: label {:?} used twice (or `*`)", b.label));
    }
    let at = match cx.clock.when(&what, &b.at, b.after_s, None, p) {
        Some(When::At(t)) => t,
        _ => cx.clock.start,
    };
    let expect = book_expect(&what, b.expect.as_deref(), p);
    let request = match serde_json::to_value(&b.request) {
        Ok(v) => v,
        Err(e) => {
            p.push(format!("{what}.request: {e}"));
            return;
        }
    };
    if expect != BookExpect::Refused {
        check_request(&what, &request, cx, p);
    }
    cx.check_user(&what, &b.user, p);
    out.users.insert(b.user.clone());
    out.list.push(Booking {
        label: b.label.clone(),
        at,
        user: b.user.clone(),
        request,
        expect,
    });
}

/// What a written booking's `expect` asks of its answer (default: that it fits).
fn book_expect(what: &str, expect: Option<&str>, p: &mut Vec<String>) -> BookExpect {
    match expect {
        None | Some("fits") => BookExpect::Fits,
        Some("does_not_fit") => BookExpect::DoesNotFit,
        Some("refused") => BookExpect::Refused,
        Some("any") => BookExpect::Any,
        Some(o) => {
            p.push(format!(
                "{what}.expect: {o:?} is not one of fits, does_not_fit, refused, any"
            ));
            BookExpect::Any
        }
    }
}

/// A request meant to be taken: its places are on the map and it says when.
fn check_request(what: &str, request: &serde_json::Value, cx: &Context<'_>, p: &mut Vec<String>) {
    for field in ["room", "from", "to"] {
        if let Some(name) = request.get(field).and_then(|v| v.as_str()) {
            if cx.building.location(name).is_none() {
                p.push(format!(
                    "{what}.request.{field}: no location {name:?} on the map"
                ));
            }
        }
    }
    if request.get("when").is_none() {
        p.push(format!(
            "{what}.request.when is missing ({{asap = true}}, {{at = \"18:40\"}} or \
             {{window = [\"18:40\", \"19:30\"]}})"
        ));
    }
}

const RANDOM_KINDS: [&str; 4] = ["transport", "goto", "message", "escort"];

/// `random_bookings[i]`: `count` bookings at random times between `from` and `until`, each
/// between two random places of the kind asked for, by a random one of the users.
fn drawn(
    i: usize,
    r: &RawRandom,
    rng: &mut rand_chacha::ChaCha8Rng,
    cx: &Context<'_>,
    out: &mut Bookings,
    p: &mut Vec<String>,
) {
    let what = format!("random_bookings[{i}]");
    let (Some(from), Some(until)) = (
        cx.clock.time(&format!("{what}.from"), &r.from, p),
        cx.clock.time(&format!("{what}.until"), &r.until, p),
    ) else {
        return;
    };
    if until < from {
        p.push(format!("{what}: until is before from"));
        return;
    }
    if r.users.is_empty() {
        p.push(format!("{what}.users must name at least one user"));
        return;
    }
    for u in &r.users {
        cx.check_user(&what, u, p);
        out.users.insert(u.clone());
    }
    let Some(places) = random_places(&what, r, cx, p) else {
        return;
    };
    if !RANDOM_KINDS.contains(&r.kind.as_str()) {
        p.push(format!(
            "{what}.kind: {:?} is not one of transport, goto, message, escort",
            r.kind
        ));
        return;
    }
    let mut times: Vec<i64> = (0..r.count)
        .map(|_| rng.random_range(from.0..=until.0))
        .collect();
    times.sort_unstable();
    for (n, t) in times.into_iter().enumerate() {
        let a = places.choose(rng).expect("two places").clone();
        let b = loop {
            let b = places.choose(rng).expect("two places");
            if *b != a {
                break b.clone();
            }
        };
        let user = r.users.choose(rng).expect("a user").clone();
        let at = SimTime(t);
        let label = format!("{}-{}-{}", r.kind, i, n + 1);
        out.labels.insert(label.clone());
        out.list.push(Booking {
            label,
            at,
            user,
            request: random_request(r, &a, &b, at),
            expect: BookExpect::Any,
        });
    }
}

/// The map's locations a random booking may go between (of its `location_kind`, default
/// offices, on its floor if it names one); `None` when there are fewer than two.
fn random_places(
    what: &str,
    r: &RawRandom,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> Option<Vec<String>> {
    let kind = r.location_kind.as_deref().unwrap_or("office");
    let places: Vec<String> = cx
        .building
        .locations()
        .filter(|l| {
            format!("{:?}", l.kind).eq_ignore_ascii_case(&kind.replace('_', ""))
                && r.floor.is_none_or(|f| l.floor == f)
        })
        .map(|l| l.name.clone())
        .collect();
    if places.len() < 2 {
        p.push(format!(
            "{what}: fewer than two locations of kind {kind:?}{} on the map",
            r.floor
                .map(|f| format!(" on floor {f}"))
                .unwrap_or_default()
        ));
        return None;
    }
    Some(places)
}

/// The web API's body of a random booking from `a` to `b` made at `at`: as soon as possible, or
/// in a window of `window_min` minutes from a minute after it is made.
fn random_request(r: &RawRandom, a: &str, b: &str, at: SimTime) -> serde_json::Value {
    let when = match r.window_min {
        None => serde_json::json!({"asap": true}),
        Some(m) => serde_json::json!({"window": [
            timefmt::format_rfc3339(at.plus_secs(60.0)),
            timefmt::format_rfc3339(at.plus_secs(60.0 + m as f64 * 60.0)),
        ]}),
    };
    let object = r.object.clone().unwrap_or_else(|| "a parcel".into());
    match r.kind.as_str() {
        "transport" => {
            serde_json::json!({"kind": "transport", "from": a, "to": b, "object": object, "when": when})
        }
        "goto" => serde_json::json!({"kind": "goto", "room": b, "when": when}),
        "message" => {
            serde_json::json!({"kind": "message", "room": b, "message": object, "when": when})
        }
        _ => serde_json::json!({"kind": "escort", "from": a, "to": b, "when": when}),
    }
}
