//! Bookings' statuses as the report names them (the web API's words), and its times.

use umr_interface::timefmt;
use umr_msgs::{BookingStatus, SimTime};

/// The web API's word for a status ("executing").
pub(super) fn status_name(s: BookingStatus) -> String {
    serde_json::to_value(s)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

/// How far along a status is: requested, scheduled, executing, then every final one.
pub(super) fn rank(status: &str) -> u8 {
    match status {
        "requested" => 0,
        "scheduled" => 1,
        "executing" => 2,
        _ => 3,
    }
}

/// Whether a booking in `status` is over.
pub(super) fn is_final(status: &str) -> bool {
    rank(status) == 3
}

pub(super) fn fmt(t: SimTime) -> String {
    timefmt::format_rfc3339(t)
}

/// A time of the web API's answers, if there is one.
pub(super) fn parse_t(s: &Option<String>) -> Option<SimTime> {
    s.as_deref().and_then(|s| timefmt::parse_rfc3339(s).ok())
}
