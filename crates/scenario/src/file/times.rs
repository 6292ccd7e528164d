//! Times in a scenario file: clock times of the start's day ("18:40", "18:40:30") or RFC 3339,
//! never before the start, and an entry's `when` (`at`, `after_s`, or `on` a booking's status).

use umr_interface::timefmt::{self, Zone};
use umr_msgs::SimTime;

use super::scenario::When;

/// The scenario's start, which every other time of the file is read against.
pub(super) struct Clock<'a> {
    pub(super) start: SimTime,
    pub(super) zone: Zone,
    /// The start as written, for the messages.
    pub(super) start_text: &'a str,
}

impl Clock<'_> {
    /// A clock time of the start's day ("18:40"), or RFC 3339; never before the start.
    pub(super) fn time(&self, what: &str, s: &str, p: &mut Vec<String>) -> Option<SimTime> {
        let t = if s.contains('T') {
            timefmt::parse_rfc3339(s)
        } else {
            parse_clock(s, self.start, self.zone)
        };
        match t {
            Ok(t) if t < self.start => {
                p.push(format!(
                    "{what}: {s:?} is before the start {}",
                    self.start_text
                ));
                None
            }
            Ok(t) => Some(t),
            Err(e) => {
                p.push(format!("{what}: {e}"));
                None
            }
        }
    }

    /// When entry `what` happens: `on` a booking's status (`Some((booking, status))`, with
    /// `after_s` as the delay), else at a clock time `at` or `after_s` from the start.
    pub(super) fn when(
        &self,
        what: &str,
        at: &Option<String>,
        after_s: Option<f64>,
        on: Option<(&str, &Option<String>)>,
        p: &mut Vec<String>,
    ) -> Option<When> {
        if let Some((booking, Some(status))) = on {
            return on_status(what, booking, status, at, after_s, p);
        }
        match (at, after_s) {
            (Some(a), None) => self.time(&format!("{what}.at"), a, p).map(When::At),
            (None, Some(s)) if s.is_finite() && s >= 0.0 => Some(When::At(self.start.plus_secs(s))),
            (None, Some(s)) => {
                p.push(format!("{what}.after_s must be >= 0, got {s}"));
                None
            }
            (Some(_), Some(_)) => {
                p.push(format!("{what}: give `at` or `after_s`, not both"));
                None
            }
            (None, None) => {
                p.push(format!("{what}: give `at` (a clock time) or `after_s`"));
                None
            }
        }
    }
}

/// When `booking` reaches `status`, `after_s` later.
fn on_status(
    what: &str,
    booking: &str,
    status: &str,
    at: &Option<String>,
    after_s: Option<f64>,
    p: &mut Vec<String>,
) -> Option<When> {
    let status = match parse_status(status) {
        Ok(s) => s,
        Err(e) => {
            p.push(format!("{what}.on: {e}"));
            return None;
        }
    };
    if at.is_some() {
        p.push(format!("{what}: give either `on` (with `after_s`) or `at`"));
    }
    let delay_s = after_s.unwrap_or(0.0);
    if !(delay_s.is_finite() && delay_s >= 0.0) {
        p.push(format!("{what}.after_s must be >= 0"));
    }
    Some(When::OnStatus {
        booking: booking.to_string(),
        status,
        delay_s,
    })
}

/// "HH:MM" or "HH:MM:SS" on the start's day, in the building's zone.
fn parse_clock(s: &str, start: SimTime, zone: Zone) -> Result<SimTime, String> {
    let (hm, secs) = match s.matches(':').count() {
        2 => {
            let (hm, sec) = s.rsplit_once(':').expect("two colons");
            let sec: u32 = sec
                .parse()
                .ok()
                .filter(|v| *v < 60 && sec.len() == 2)
                .ok_or_else(|| format!("seconds of {s:?} must be two digits below 60"))?;
            (hm, sec)
        }
        _ => (s, 0),
    };
    timefmt::parse_hhmm(hm, start, zone).map(|t| t.plus_secs(secs as f64))
}

/// A booking status as written ("executing").
pub(super) fn parse_status(s: &str) -> Result<umr_msgs::BookingStatus, String> {
    serde_json::from_value(serde_json::Value::String(s.to_string())).map_err(|_| {
        format!(
            "{s:?} is not a booking status (requested, scheduled, executing, completed, \
             failed, cancelled, aborted)"
        )
    })
}
