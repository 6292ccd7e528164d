//! What the run's users do on the web, through its API as the pages' scripts do: book, cancel,
//! and read their bookings at the end; and who follows a booking live.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use crate::file::{Booking, Scenario};
use crate::http;
use crate::report::{BookResult, FinalBooking};

/// The owners of the bookings followed live: each opens the Monitor page's feed, with a login
/// of their own (as a second browser tab would).
pub(crate) fn followers(sc: &Scenario) -> BTreeSet<String> {
    sc.expects
        .iter()
        .filter(|x| x.followed_live)
        .filter_map(|x| sc.bookings.iter().find(|b| b.label == x.booking))
        .map(|b| b.user.clone())
        .collect()
}

/// Books `b` through the web API as its user, as the booking page's script does.
pub(crate) async fn book_on_web(client: &mut http::Client, b: &Booking, at: &str) -> BookResult {
    let r = client
        .call(
            &b.user,
            "POST",
            "/api/bookings",
            Some(&b.request),
            Duration::from_secs(20),
        )
        .await;
    match r {
        Ok(r) => {
            let s = |k: &str| r.body[k].as_str().map(String::from);
            let result = match r.status {
                201 => "fits".to_string(),
                409 if r.body["error"] == "does_not_fit" => "does_not_fit".into(),
                400 => "refused".into(),
                other => format!("error: HTTP {other}"),
            };
            BookResult {
                result,
                http_status: r.status,
                booking_id: r.body["booking_id"].as_u64().filter(|_| r.status == 201),
                detail: s("detail").or_else(|| s("reason")),
                planned_robot: s("robot"),
                planned_start: s("start"),
                planned_end: s("end"),
                requested_at: at.to_string(),
            }
        }
        Err(e) => BookResult {
            result: format!("error: {e}"),
            http_status: 0,
            booking_id: None,
            detail: None,
            planned_robot: None,
            planned_start: None,
            planned_end: None,
            requested_at: at.to_string(),
        },
    }
}

/// The events-log line of a booking made.
pub(crate) fn book_line(at: &str, b: &Booking, res: &BookResult) -> String {
    format!(
        "{at} book {} ({}) by {}: {}{}{}",
        b.label,
        b.request["kind"].as_str().unwrap_or("?"),
        b.user,
        res.result,
        res.booking_id
            .map(|id| format!(" #{id}"))
            .unwrap_or_default(),
        res.planned_robot
            .as_ref()
            .map(|r| format!(" on {r} at {}", res.planned_start.as_deref().unwrap_or("?")))
            .unwrap_or_else(|| res
                .detail
                .as_ref()
                .map(|d| format!(" ({d})"))
                .unwrap_or_default())
    )
}

/// Cancels a booking through the web API as its user (View Bookings' Cancel button).
pub(crate) async fn cancel_on_web(
    client: &mut http::Client,
    label: &str,
    user: &str,
    booking_id: Option<u64>,
    at: &str,
) -> String {
    let Some(id) = booking_id else {
        return format!("{at} cancel {label}: it was never accepted; nothing to cancel");
    };
    match client
        .call(
            user,
            "DELETE",
            &format!("/api/bookings/{id}"),
            None,
            Duration::from_secs(20),
        )
        .await
    {
        Ok(r) => format!("{at} cancel {label} (#{id}): HTTP {} {}", r.status, r.body),
        Err(e) => format!("{at} cancel {label} (#{id}): {e}"),
    }
}

/// Every booking as its owner sees it on View Bookings (`GET /api/bookings`), for each user
/// the client has logged in; `false` when some user's could not be read in `attempts` tries.
pub(crate) async fn read_finals(
    client: &mut http::Client,
    attempts: usize,
) -> (BTreeMap<u64, FinalBooking>, bool) {
    let mut finals = BTreeMap::new();
    let mut finals_read = true;
    for u in client.users() {
        let mut got = None;
        for i in 0..attempts {
            if i > 0 {
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
            match client
                .call(&u, "GET", "/api/bookings", None, Duration::from_secs(10))
                .await
            {
                Ok(r) if r.status == 200 => {
                    got = Some(r.body);
                    break;
                }
                Ok(r) => eprintln!("scenario: {u}'s bookings: HTTP {} {}", r.status, r.body),
                Err(e) => eprintln!("scenario: {u}'s bookings: {e}"),
            }
        }
        match got {
            Some(body) => {
                for b in body["bookings"].as_array().cloned().unwrap_or_default() {
                    if let Ok(f) = serde_json::from_value::<FinalBooking>(b) {
                        finals.insert(f.id, f);
                    }
                }
            }
            None => {
                finals_read = false;
                eprintln!("scenario: cannot read {u}'s bookings at the end");
            }
        }
    }
    (finals, finals_read)
}
