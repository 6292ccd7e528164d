//! The check of `followed_live`: what she saw of one booking's execution against what happened
//! (how often, how soon, where, and the task), with the limits it is held to.

use serde::Serialize;
use umr_msgs::SimTime;

use super::feed::{FollowLog, Seen};
use super::truth::Truth;

/// What "followed live" asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// The updates of the robot came on average at least this often, simulated seconds.
    pub mean_interval_s: f64,
    /// No gap between two updates (or from the start, or to the end) was longer, seconds.
    pub max_gap_s: f64,
    /// The positions seen were on average at most this far from the truth at their time, m.
    pub mean_off_m: f64,
    /// And none was farther than this, m.
    pub max_off_m: f64,
    /// Updates reached her on average at most this long after the bus carried them (or after
    /// their stamp), simulated seconds.
    pub mean_latency_s: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            mean_interval_s: 2.0,
            max_gap_s: 10.0,
            mean_off_m: 0.5,
            max_off_m: 2.0,
            mean_latency_s: 3.0,
        }
    }
}

/// What she saw of one booking's execution, and how it compares with what happened.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FollowReport {
    pub label: String,
    pub user: String,
    pub robot: String,
    pub booking_id: u64,
    pub executing_from: String,
    pub executing_until: String,
    /// Updates of the robot she saw while the booking was executing.
    pub updates: usize,
    pub mean_interval_s: f64,
    pub max_gap_s: f64,
    /// Seen positions compared with the truth (those with a truth point near their time).
    pub compared: usize,
    pub mean_off_m: f64,
    pub max_off_m: f64,
    pub mean_latency_s: f64,
    /// How far the positions she saw moved, and how far the robot truly drove, m.
    pub seen_path_m: f64,
    pub true_path_m: f64,
    /// The battery she saw, lowest and highest.
    pub battery_seen: Option<(f64, f64)>,
    /// Updates that named her booking as the robot's task.
    pub task_updates: usize,
    /// The task's own text she had to see (the object, the room, …) and whether she did.
    pub task_text: String,
    pub task_text_seen: bool,
    /// The progress texts she saw, each once, in order.
    pub progress_seen: Vec<String>,
    pub connects: u32,
    pub lagged: u64,
    pub errors: Vec<String>,
    /// What did not hold.
    pub problems: Vec<String>,
}

/// The words of a booking request that the robot's progress text must show while it carries it
/// out: the object of a transport, the message's room, the room of a go-to, the destination of
/// an escort, the room of a telepresence slot.
pub fn task_text(request: &serde_json::Value) -> String {
    let field = match request["kind"].as_str().unwrap_or("") {
        "transport" => "object",
        "escort" => "to",
        _ => "room",
    };
    request[field].as_str().unwrap_or("").to_string()
}

/// One followed booking.
pub struct Followed<'a> {
    pub label: &'a str,
    pub booking_id: u64,
    pub robot: &'a str,
    pub start: SimTime,
    pub end: SimTime,
    pub task_text: &'a str,
}

fn fmt(t: SimTime) -> String {
    umr_interface::timefmt::format_rfc3339(t)
}

/// Checks that `log`'s user saw `f`'s robot live while it executed the booking: updates often
/// enough and without a long gap, positions on the true trajectory, delivered soon after they
/// were made, and her booking shown as its task with the task's own text.
pub fn check(log: &FollowLog, truth: &Truth, f: &Followed<'_>, lim: &Limits) -> FollowReport {
    let mut r = FollowReport {
        label: f.label.to_string(),
        user: log.user.clone(),
        robot: f.robot.to_string(),
        booking_id: f.booking_id,
        executing_from: fmt(f.start),
        executing_until: fmt(f.end),
        task_text: f.task_text.to_string(),
        connects: log.connects,
        lagged: log.lagged,
        errors: log.errors.clone(),
        ..FollowReport::default()
    };
    let mut seen: Vec<&Seen> = log
        .seen
        .iter()
        .filter(|s| s.robot == f.robot && s.stamp >= f.start && s.stamp <= f.end)
        .collect();
    seen.sort_by_key(|s| s.stamp);
    seen.dedup_by_key(|s| s.stamp);
    r.updates = seen.len();
    if seen.is_empty() {
        r.problems.push(format!(
            "no update of {} reached {} in the {:.0} s the booking was executing",
            f.robot,
            log.user,
            f.end.secs_since(f.start)
        ));
        return r;
    }
    how_often(&mut r, &seen, f, lim);
    how_soon(&mut r, &seen, lim);
    where_seen(&mut r, &seen, truth, f, lim);
    how_far(&mut r, &seen, truth, f);
    what_task(&mut r, &seen, f);
    r
}

/// How often the updates came, on average and at the longest gap (from the start, between two,
/// and to the end).
fn how_often(r: &mut FollowReport, seen: &[&Seen], f: &Followed<'_>, lim: &Limits) {
    r.mean_interval_s = f.end.secs_since(f.start) / seen.len() as f64;
    let mut last = f.start;
    for s in seen {
        r.max_gap_s = r.max_gap_s.max(s.stamp.secs_since(last));
        last = s.stamp;
    }
    r.max_gap_s = r.max_gap_s.max(f.end.secs_since(last));
    if r.mean_interval_s > lim.mean_interval_s {
        r.problems.push(format!(
            "an update every {:.1} s on average (at most {} s allowed)",
            r.mean_interval_s, lim.mean_interval_s
        ));
    }
    if r.max_gap_s > lim.max_gap_s {
        r.problems.push(format!(
            "{:.1} s without an update (at most {} s allowed)",
            r.max_gap_s, lim.max_gap_s
        ));
    }
}

/// How soon after they were made the updates reached her.
fn how_soon(r: &mut FollowReport, seen: &[&Seen], lim: &Limits) {
    r.mean_latency_s = seen
        .iter()
        .map(|s| {
            s.late_s
                .unwrap_or_else(|| s.received.secs_since(s.stamp))
                .max(0.0)
        })
        .sum::<f64>()
        / seen.len() as f64;
    if r.mean_latency_s > lim.mean_latency_s {
        r.problems.push(format!(
            "updates reached her {:.1} s after they were made on average (at most {} s allowed)",
            r.mean_latency_s, lim.mean_latency_s
        ));
    }
}

/// Where she saw the robot, against the truth at each update's time.
fn where_seen(r: &mut FollowReport, seen: &[&Seen], truth: &Truth, f: &Followed<'_>, lim: &Limits) {
    let mut worst: Option<(f64, &Seen)> = None;
    let mut sum = 0.0;
    for s in seen {
        let Some((floor, x, y)) = truth.at(f.robot, s.stamp) else {
            continue;
        };
        let off = if floor == s.floor {
            (x - s.x).hypot(y - s.y)
        } else {
            f64::INFINITY
        };
        r.compared += 1;
        sum += off;
        if worst.is_none_or(|(w, _)| off > w) {
            worst = Some((off, s));
        }
    }
    if r.compared == 0 {
        r.problems
            .push("no true position of the robot to compare what she saw with".into());
        return;
    }
    r.mean_off_m = sum / r.compared as f64;
    r.max_off_m = worst.map(|w| w.0).unwrap_or(0.0);
    if r.mean_off_m > lim.mean_off_m {
        r.problems.push(format!(
            "the positions she saw were {:.2} m from the robot's true one on average (at \
             most {} m allowed)",
            r.mean_off_m, lim.mean_off_m
        ));
    }
    if let Some((off, s)) = worst.filter(|(off, _)| *off > lim.max_off_m) {
        r.problems.push(format!(
            "at {} she saw it at ({:.1}, {:.1}) on floor {}, {} from where it was (at most \
             {} m allowed)",
            fmt(s.stamp),
            s.x,
            s.y,
            s.floor,
            if off.is_finite() {
                format!("{off:.1} m")
            } else {
                "on another floor".into()
            },
            lim.max_off_m
        ));
    }
}

/// The length of a path of (floor, x, y) points; a floor change is no distance.
fn path_m(pts: impl Iterator<Item = (i32, f64, f64)>) -> f64 {
    let mut d = 0.0;
    let mut prev: Option<(i32, f64, f64)> = None;
    for p in pts {
        if let Some(q) = prev.filter(|q| q.0 == p.0) {
            d += (p.1 - q.1).hypot(p.2 - q.2);
        }
        prev = Some(p);
    }
    d
}

/// How far the positions she saw moved, and how far the robot truly drove meanwhile.
fn how_far(r: &mut FollowReport, seen: &[&Seen], truth: &Truth, f: &Followed<'_>) {
    r.seen_path_m = path_m(seen.iter().map(|s| (s.floor, s.x, s.y)));
    r.true_path_m = truth
        .robots
        .get(f.robot)
        .map(|v| {
            path_m(
                v.iter()
                    .filter(|p| p.t >= f.start && p.t <= f.end)
                    .map(|p| (p.floor, p.x, p.y)),
            )
        })
        .unwrap_or(0.0);
}

/// What she saw it doing: her booking as its task, with the task's own text, and its battery.
fn what_task(r: &mut FollowReport, seen: &[&Seen], f: &Followed<'_>) {
    let lo = seen.iter().map(|s| s.battery).fold(f64::INFINITY, f64::min);
    let hi = seen
        .iter()
        .map(|s| s.battery)
        .fold(f64::NEG_INFINITY, f64::max);
    r.battery_seen = Some((lo, hi));
    let mine: Vec<&&Seen> = seen
        .iter()
        .filter(|s| s.booking_id == Some(f.booking_id))
        .collect();
    r.task_updates = mine.len();
    for s in seen {
        if let Some(p) = &s.progress {
            if !r.progress_seen.contains(p) {
                r.progress_seen.push(p.clone());
            }
        }
    }
    let want = f.task_text.to_lowercase();
    r.task_text_seen = mine.iter().any(|s| {
        [&s.progress, &s.step]
            .into_iter()
            .flatten()
            .any(|t| t.to_lowercase().contains(&want))
    });
    if mine.is_empty() {
        r.problems.push(format!(
            "no update showed booking #{} as the robot's task",
            f.booking_id
        ));
    } else if !r.task_text_seen {
        r.problems.push(format!(
            "the robot's progress never showed {:?} (she saw: {})",
            f.task_text,
            r.progress_seen.join(" | ")
        ));
    }
}

impl FollowReport {
    /// One line for the expectation's detail.
    pub fn summary(&self) -> String {
        let mut s =
            format!(
            "{} saw {} updates of {} in {:.0} s (one every {:.2} s, longest gap {:.1} s, {:.2} s \
             late on average); positions {:.2} m from the truth on average, {:.2} m at most; \
             she saw it move {:.0} m of {:.0} m; battery {}; task #{} with {:?}: {}",
            self.user,
            self.updates,
            self.robot,
            self.updates as f64 * self.mean_interval_s,
            self.mean_interval_s,
            self.max_gap_s,
            self.mean_latency_s,
            self.mean_off_m,
            self.max_off_m,
            self.seen_path_m,
            self.true_path_m,
            self.battery_seen
                .map(|(lo, hi)| format!("{:.0}–{:.0} %", lo * 100.0, hi * 100.0))
                .unwrap_or_else(|| "not seen".into()),
            self.booking_id,
            self.task_text,
            if self.task_text_seen { "seen" } else { "not seen" }
        );
        if !self.problems.is_empty() {
            s = format!("{}; {s}", self.problems.join("; "));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::follow::TruthPoint;

    const T0: i64 = 1_797_273_000_000;

    fn t(s: f64) -> SimTime {
        SimTime(T0).plus_secs(s)
    }

    /// The robot drives east along y = 5 at 0.5 m/s from t = 0 to 100 s.
    fn truth() -> Truth {
        let mut tr = Truth::default();
        for i in 0..=1000 {
            let s = i as f64 * 0.1;
            tr.add(
                "cobot1",
                TruthPoint {
                    t: t(s),
                    floor: 7,
                    x: 0.5 * s,
                    y: 5.0,
                },
            );
        }
        tr
    }

    fn state_json(s: f64, x: f64, booking: Option<u64>, progress: &str) -> String {
        serde_json::json!({
            "state": {
                "robot": "cobot1", "stamp": t(s).0, "floor": 7,
                "pose": {"x": x, "y": 5.1, "theta": 0.0}, "battery": 0.8,
                "status": "executing", "booking_id": booking, "step": "navigate to 7005",
                "progress": progress, "path": []
            },
            "plan": null, "trail": []
        })
        .to_string()
    }

    /// Alice's feed: an update every `every` s from 0 to 100 s, at the true x plus `off`, each
    /// received `late` s after it was made.
    fn feed(every: f64, off: impl Fn(f64) -> f64, late: f64, progress: &str) -> FollowLog {
        let mut log = FollowLog::new("alice");
        log.connects = 1;
        let mut s = 0.0;
        while s <= 100.0 {
            log.event(
                t(s + late),
                "robot",
                &state_json(s, 0.5 * s + off(s), Some(12), progress),
            );
            s += every;
        }
        log
    }

    fn followed() -> Followed<'static> {
        Followed {
            label: "water",
            booking_id: 12,
            robot: "cobot1",
            start: t(0.0),
            end: t(100.0),
            task_text: "a bottle of water",
        }
    }

    const PROGRESS: &str = "Going to 7005 to deliver a bottle of water";

    #[test]
    fn a_live_feed_on_the_trajectory_with_the_task_passes() {
        let log = feed(0.25, |_| 0.0, 0.1, PROGRESS);
        let r = check(&log, &truth(), &followed(), &Limits::default());
        assert!(r.problems.is_empty(), "{r:?}");
        assert_eq!(r.updates, 401);
        assert!((r.mean_interval_s - 0.25).abs() < 0.01);
        assert!((r.max_off_m - 0.1).abs() < 1e-6, "{}", r.max_off_m);
        assert!((r.mean_latency_s - 0.1).abs() < 1e-6);
        assert!((r.seen_path_m - 50.0).abs() < 0.1 && (r.true_path_m - 50.0).abs() < 0.1);
        assert!(r.task_text_seen);
        assert_eq!(r.battery_seen, Some((0.8, 0.8)));
    }

    #[test]
    fn a_gap_in_the_updates_fails() {
        // Updates every second, but none from 30 s to 60 s.
        let mut log = feed(1.0, |_| 0.0, 0.1, PROGRESS);
        log.seen
            .retain(|s| s.stamp <= t(30.0) || s.stamp >= t(60.0));
        let r = check(&log, &truth(), &followed(), &Limits::default());
        assert!((r.max_gap_s - 30.0).abs() < 1e-6, "{r:?}");
        assert_eq!(r.problems.len(), 1, "{:?}", r.problems);
        assert!(r.problems[0].contains("30.0 s without an update"));
        // Too rare on average.
        let r = check(
            &feed(5.0, |_| 0.0, 0.1, PROGRESS),
            &truth(),
            &followed(),
            &Limits::default(),
        );
        assert!(r.problems.iter().any(|p| p.contains("on average")), "{r:?}");
        // Nothing at all.
        let r = check(
            &FollowLog::new("alice"),
            &truth(),
            &followed(),
            &Limits::default(),
        );
        assert!(r.problems[0].contains("no update"), "{r:?}");
    }

    #[test]
    fn positions_off_the_true_trajectory_fail() {
        // A frozen position: the page kept showing the robot where it started.
        let r = check(
            &feed(0.5, |s| -0.5 * s, 0.1, PROGRESS),
            &truth(),
            &followed(),
            &Limits::default(),
        );
        assert!(r.max_off_m > 49.0, "{r:?}");
        assert!(r.seen_path_m < 0.1);
        assert!(
            r.problems
                .iter()
                .any(|p| p.contains("from the robot's true one on average")),
            "{:?}",
            r.problems
        );
        assert!(r.problems.iter().any(|p| p.contains("she saw it at")));
        // One jump of 3 m at 50 s: the mean holds, the worst does not.
        let r = check(
            &feed(
                0.5,
                |s| if (s - 50.0).abs() < 0.1 { 3.0 } else { 0.0 },
                0.1,
                PROGRESS,
            ),
            &truth(),
            &followed(),
            &Limits::default(),
        );
        assert_eq!(r.problems.len(), 1, "{:?}", r.problems);
        assert!(r.problems[0].contains("3.0 m from where it was"));
    }

    #[test]
    fn late_updates_and_a_missing_task_text_fail() {
        let r = check(
            &feed(0.5, |_| 0.0, 8.0, PROGRESS),
            &truth(),
            &followed(),
            &Limits::default(),
        );
        assert!(
            r.problems.iter().any(|p| p.contains("reached her 8.0 s")),
            "{r:?}"
        );
        // Stamped now but brought 6 s after the bus carried it: late too.
        let mut log = feed(0.5, |_| 0.0, 0.0, PROGRESS);
        for s in &mut log.seen {
            s.late_s = Some(6.0);
        }
        let r = check(&log, &truth(), &followed(), &Limits::default());
        assert!(
            r.problems.iter().any(|p| p.contains("reached her 6.0 s")),
            "{r:?}"
        );
        let r = check(
            &feed(0.5, |_| 0.0, 0.1, "Going to 7005"),
            &truth(),
            &followed(),
            &Limits::default(),
        );
        assert!(!r.task_text_seen);
        assert!(
            r.problems[0].contains("never showed \"a bottle of water\""),
            "{:?}",
            r.problems
        );
        // Another booking as the task.
        let mut log = feed(0.5, |_| 0.0, 0.1, PROGRESS);
        for s in &mut log.seen {
            s.booking_id = Some(13);
        }
        let r = check(&log, &truth(), &followed(), &Limits::default());
        assert!(
            r.problems[0].contains("no update showed booking #12"),
            "{r:?}"
        );
    }

    #[test]
    fn the_truth_is_interpolated_and_only_near_its_points() {
        let tr = truth();
        let (f, x, y) = tr.at("cobot1", t(10.05)).unwrap();
        assert_eq!((f, y), (7, 5.0));
        assert!((x - 5.025).abs() < 1e-9);
        assert!(tr.at("cobot1", t(101.5)).is_none());
        assert!(tr.at("cobot1", t(100.5)).is_some());
        assert!(tr.at("cobot9", t(10.0)).is_none());
    }

    #[test]
    fn the_task_text_is_the_requests_own_words() {
        let j = |v: serde_json::Value| task_text(&v);
        assert_eq!(
            j(
                serde_json::json!({"kind": "transport", "from": "7705", "to": "7005", "object": "a bottle of water"})
            ),
            "a bottle of water"
        );
        assert_eq!(
            j(serde_json::json!({"kind": "goto", "room": "7024"})),
            "7024"
        );
        assert_eq!(
            j(serde_json::json!({"kind": "escort", "from": "7705", "to": "7005"})),
            "7005"
        );
    }
}
