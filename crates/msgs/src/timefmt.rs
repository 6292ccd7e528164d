//! Reading and writing the times users type and see — on the web site, in scenario files and
//! reports: "HH:MM" on the sim clock's current day, RFC 3339 timestamps, and the 10-minute
//! steps of the booking page's picker.
//!
//! [`SimTime`] is milliseconds since the Unix epoch (UTC) of the simulated world. People read
//! and type times in the building's [`Zone`] (a fixed offset from UTC, the system config's
//! `utc_offset_hours`): "18:40" is 18:40 there, on the day the sim clock is in now. The API
//! writes RFC 3339 in UTC (`…Z`), which needs no zone to read.

use crate::SimTime;

const MS_PER_DAY: i64 = 86_400_000;

/// Days since 1970-01-01 of a proleptic Gregorian date (Howard Hinnant's algorithm).
fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m as i64 + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The date of a day number (inverse of [`days_from_civil`]).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    (y, m, d)
}

fn days_in_month(y: i64, m: u32) -> u32 {
    match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        _ if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 => 29,
        _ => 28,
    }
}

/// The building's time zone: a fixed offset from UTC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Zone {
    pub offset_min: i32,
}

impl Zone {
    pub const UTC: Zone = Zone { offset_min: 0 };

    pub fn hours(h: i32) -> Zone {
        Zone { offset_min: h * 60 }
    }

    fn ms(self) -> i64 {
        self.offset_min as i64 * 60_000
    }
}

/// Midnight (in `zone`) of the day `t` falls in.
pub fn start_of_day(t: SimTime, zone: Zone) -> SimTime {
    SimTime((t.0 + zone.ms()).div_euclid(MS_PER_DAY) * MS_PER_DAY - zone.ms())
}

fn two_digits(s: &str, what: &str, max: u32) -> Result<u32, String> {
    if s.len() != 2 || !s.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!("{what} must be two digits, got {s:?}"));
    }
    let v: u32 = s
        .parse()
        .map_err(|_| format!("{what} {s:?} is not a number"))?;
    if v > max {
        return Err(format!("{what} must be at most {max}, got {v}"));
    }
    Ok(v)
}

/// Parses "HH:MM" as that time in `zone` on the day of `today` (the sim clock's now).
pub fn parse_hhmm(s: &str, today: SimTime, zone: Zone) -> Result<SimTime, String> {
    let (h, m) = s
        .split_once(':')
        .ok_or_else(|| format!("time {s:?} is not HH:MM"))?;
    let h = two_digits(h, "hour", 23)?;
    let m = two_digits(m, "minute", 59)?;
    Ok(SimTime(
        start_of_day(today, zone).0 + (h as i64 * 3600 + m as i64 * 60) * 1000,
    ))
}

/// Parses an RFC 3339 timestamp: `YYYY-MM-DDTHH:MM[:SS[.fff]](Z|±HH:MM)`.
pub fn parse_rfc3339(s: &str) -> Result<SimTime, String> {
    let bad = |why: &str| format!("{s:?} is not an RFC 3339 time ({why})");
    if s.len() < 17 || !s.is_ascii() {
        return Err(bad("too short or not ASCII"));
    }
    let b = s.as_bytes();
    if b[4] != b'-' || b[7] != b'-' || !matches!(b[10], b'T' | b't' | b' ') || b[13] != b':' {
        return Err(bad("expected YYYY-MM-DDTHH:MM"));
    }
    let year: i64 = s[0..4]
        .parse()
        .ok()
        .filter(|_| s[0..4].bytes().all(|c| c.is_ascii_digit()))
        .ok_or_else(|| bad("year"))?;
    let month = two_digits(&s[5..7], "month", 12).map_err(|e| bad(&e))?;
    let day = two_digits(&s[8..10], "day", 31).map_err(|e| bad(&e))?;
    if month == 0 || day == 0 || day > days_in_month(year, month) {
        return Err(bad("no such date"));
    }
    let hour = two_digits(&s[11..13], "hour", 23).map_err(|e| bad(&e))?;
    let minute = two_digits(&s[14..16], "minute", 59).map_err(|e| bad(&e))?;
    let mut rest = &s[16..];
    let mut ms: i64 = 0;
    if let Some(r) = rest.strip_prefix(':') {
        if r.len() < 2 {
            return Err(bad("seconds"));
        }
        ms += two_digits(&r[..2], "second", 60).map_err(|e| bad(&e))? as i64 * 1000;
        rest = &r[2..];
        if let Some(r) = rest.strip_prefix('.') {
            let digits = r.bytes().take_while(u8::is_ascii_digit).count();
            if digits == 0 {
                return Err(bad("fraction"));
            }
            let frac = &r[..digits.min(3)];
            let scale = 10i64.pow(3 - frac.len() as u32);
            ms += frac.parse::<i64>().map_err(|_| bad("fraction"))? * scale;
            rest = &r[digits..];
        }
    }
    let offset_min: i64 = match rest {
        "Z" | "z" => 0,
        _ if rest.len() == 6 && (rest.starts_with('+') || rest.starts_with('-')) => {
            if rest.as_bytes()[3] != b':' {
                return Err(bad("offset must be ±HH:MM"));
            }
            let oh = two_digits(&rest[1..3], "offset hour", 23).map_err(|e| bad(&e))? as i64;
            let om = two_digits(&rest[4..6], "offset minute", 59).map_err(|e| bad(&e))? as i64;
            let sign = if rest.starts_with('-') { -1 } else { 1 };
            sign * (oh * 60 + om)
        }
        _ => return Err(bad("missing Z or ±HH:MM offset")),
    };
    let days = days_from_civil(year, month, day);
    let secs = days * 86_400 + hour as i64 * 3600 + minute as i64 * 60 - offset_min * 60;
    Ok(SimTime(secs * 1000 + ms))
}

/// Parses a time as the API accepts it: "HH:MM" (in `zone`, on the day of `today`) or
/// RFC 3339.
pub fn parse_user_time(s: &str, today: SimTime, zone: Zone) -> Result<SimTime, String> {
    let s = s.trim();
    if s.len() <= 5 {
        parse_hhmm(s, today, zone)
    } else {
        parse_rfc3339(s)
    }
}

/// `2026-12-14T18:40:00Z` (milliseconds are shown only when there are some).
pub fn format_rfc3339(t: SimTime) -> String {
    let days = t.0.div_euclid(MS_PER_DAY);
    let ms_of_day = t.0.rem_euclid(MS_PER_DAY);
    let (y, m, d) = civil_from_days(days);
    let secs = ms_of_day / 1000;
    let ms = ms_of_day % 1000;
    let (hh, mm, ss) = (secs / 3600, secs / 60 % 60, secs % 60);
    if ms == 0 {
        format!("{y:04}-{m:02}-{d:02}T{hh:02}:{mm:02}:{ss:02}Z")
    } else {
        format!("{y:04}-{m:02}-{d:02}T{hh:02}:{mm:02}:{ss:02}.{ms:03}Z")
    }
}

/// `18:40` in `zone` (for the pages).
pub fn format_hhmm(t: SimTime, zone: Zone) -> String {
    let secs = (t.0 + zone.ms()).rem_euclid(MS_PER_DAY) / 1000;
    format!("{:02}:{:02}", secs / 3600, secs / 60 % 60)
}

/// `2026-12-14 18:40` in `zone` (for lists that span days).
pub fn format_day_hhmm(t: SimTime, zone: Zone) -> String {
    let (y, m, d) = civil_from_days((t.0 + zone.ms()).div_euclid(MS_PER_DAY));
    format!("{y:04}-{m:02}-{d:02} {}", format_hhmm(t, zone))
}

/// The picker's choices: every 10-minute step (of `zone`'s clock) from the first one after
/// `now` until midnight, as "HH:MM" labels with their times.
pub fn ten_minute_steps(now: SimTime, zone: Zone) -> Vec<(String, SimTime)> {
    let step = 600_000;
    let local = now.0 + zone.ms();
    let first = (local.div_euclid(step) + 1) * step - zone.ms();
    let end = start_of_day(now, zone).0 + MS_PER_DAY;
    (0..)
        .map(|i| SimTime(first + i * step))
        .take_while(|t| t.0 < end)
        .map(|t| (format_hhmm(t, zone), t))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_round_trips() {
        for s in [
            "2026-12-14T18:40:00Z",
            "1970-01-01T00:00:00Z",
            "2000-02-29T23:59:59Z",
            "2026-12-14T18:40:00.250Z",
        ] {
            let t = parse_rfc3339(s).unwrap();
            assert_eq!(format_rfc3339(t), s);
        }
        assert_eq!(
            parse_rfc3339("1970-01-01T00:00:01Z").unwrap(),
            SimTime(1000)
        );
    }

    #[test]
    fn rfc3339_offsets_and_variants() {
        let z = parse_rfc3339("2026-12-14T18:40:00Z").unwrap();
        assert_eq!(parse_rfc3339("2026-12-14T19:40:00+01:00").unwrap(), z);
        assert_eq!(parse_rfc3339("2026-12-14T13:10-05:30").unwrap(), z);
        assert_eq!(parse_rfc3339("2026-12-14 18:40Z").unwrap(), z);
    }

    #[test]
    fn rfc3339_refuses_nonsense_with_reason() {
        for bad in [
            "2026-02-30T10:00:00Z",
            "2026-13-01T10:00:00Z",
            "2026-12-14T24:00:00Z",
            "2026-12-14T10:00:00",
            "2026-12-14T10:00:00+0100",
            "2026/12/14T10:00:00Z",
            "tomorrow at noon please",
            "2026-12-14T10:00:00.Z",
        ] {
            let e = parse_rfc3339(bad).unwrap_err();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn hhmm_is_on_the_clock_day() {
        let now = parse_rfc3339("2026-12-14T18:35:12Z").unwrap();
        assert_eq!(
            parse_hhmm("18:40", now, Zone::UTC).unwrap(),
            parse_rfc3339("2026-12-14T18:40:00Z").unwrap()
        );
        assert_eq!(
            parse_user_time(" 07:05 ", now, Zone::UTC).unwrap(),
            parse_rfc3339("2026-12-14T07:05:00Z").unwrap()
        );
        for bad in ["24:00", "7:05", "18:60", "1840", "ab:cd", ""] {
            assert!(parse_hhmm(bad, now, Zone::UTC).is_err(), "{bad}");
        }
    }

    #[test]
    fn steps_are_ten_minutes_after_now_until_midnight() {
        let now = parse_rfc3339("2026-12-14T23:15:00Z").unwrap();
        let steps = ten_minute_steps(now, Zone::UTC);
        let labels: Vec<_> = steps.iter().map(|(l, _)| l.as_str()).collect();
        assert_eq!(labels, ["23:20", "23:30", "23:40", "23:50"]);
        let exact = parse_rfc3339("2026-12-14T23:20:00Z").unwrap();
        assert_eq!(ten_minute_steps(exact, Zone::UTC)[0].0, "23:30");
    }

    #[test]
    fn formats_for_pages() {
        let t = parse_rfc3339("2026-01-05T08:07:59Z").unwrap();
        assert_eq!(format_hhmm(t, Zone::UTC), "08:07");
        assert_eq!(format_day_hhmm(t, Zone::UTC), "2026-01-05 08:07");
        assert_eq!(format_rfc3339(SimTime(-1000)), "1969-12-31T23:59:59Z");
    }

    #[test]
    fn times_are_read_and_shown_in_the_buildings_zone() {
        let pittsburgh = Zone::hours(-5);
        // 02:30 UTC on the 15th is 21:30 on the 14th in Pittsburgh.
        let now = parse_rfc3339("2026-12-15T02:30:00Z").unwrap();
        assert_eq!(format_day_hhmm(now, pittsburgh), "2026-12-14 21:30");
        assert_eq!(
            parse_hhmm("22:00", now, pittsburgh).unwrap(),
            parse_rfc3339("2026-12-15T03:00:00Z").unwrap()
        );
        let steps = ten_minute_steps(now, pittsburgh);
        assert_eq!(steps[0].0, "21:40");
        assert_eq!(steps.last().unwrap().0, "23:50");
        let half = Zone { offset_min: 330 };
        let t = parse_rfc3339("2026-12-14T18:35:00Z").unwrap();
        assert_eq!(format_hhmm(t, half), "00:05");
        assert_eq!(ten_minute_steps(t, half)[0].0, "00:10");
    }
}
