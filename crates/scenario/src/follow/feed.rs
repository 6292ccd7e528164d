//! What a user's Monitor feed carried: each robot update as the page shows it, her bookings'
//! changes, how often the feed was opened, and why it broke.

use serde::Serialize;
use umr_msgs::{RobotState, SimTime};

/// One robot update she saw: when it reached her (the sim clock then) and what the page shows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Seen {
    pub received: SimTime,
    pub stamp: SimTime,
    pub robot: String,
    pub floor: i32,
    pub x: f64,
    pub y: f64,
    pub battery: f64,
    pub status: String,
    pub booking_id: Option<u64>,
    pub step: Option<String>,
    pub progress: Option<String>,
    /// How long after the bus carried this state it reached her, simulated seconds (when the
    /// runner saw both; `received - stamp` stands in otherwise).
    pub late_s: Option<f64>,
}

/// Everything a user's Monitor feed carried.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FollowLog {
    pub user: String,
    pub seen: Vec<Seen>,
    /// Her bookings' changes as the feed told them: (when, booking id, status).
    pub bookings: Vec<(SimTime, u64, String)>,
    /// How many times the feed was opened (more than once: it broke and was opened again).
    pub connects: u32,
    /// Events the server said this slow client missed.
    pub lagged: u64,
    /// Why the feed broke or could not be opened, each time.
    pub errors: Vec<String>,
}

impl FollowLog {
    pub fn new(user: &str) -> FollowLog {
        FollowLog {
            user: user.to_string(),
            ..FollowLog::default()
        }
    }

    /// One event of the feed, received at `now`; a robot update is returned, for the runner
    /// to add how late it came.
    pub fn event(&mut self, now: SimTime, event: &str, data: &str) -> Option<&mut Seen> {
        match event {
            "robot" => {
                #[derive(serde::Deserialize)]
                struct View {
                    state: RobotState,
                }
                match serde_json::from_str::<View>(data) {
                    Ok(View { state: s }) => self.seen.push(Seen {
                        received: now,
                        stamp: s.stamp,
                        robot: s.robot,
                        floor: s.floor,
                        x: s.pose.x,
                        y: s.pose.y,
                        battery: s.battery,
                        status: serde_json::to_value(s.status)
                            .ok()
                            .and_then(|v| v.as_str().map(String::from))
                            .unwrap_or_default(),
                        booking_id: s.booking_id,
                        step: s.step,
                        progress: s.progress,
                        late_s: None,
                    }),
                    Err(e) => self
                        .errors
                        .push(format!("a robot event that is not one: {e}")),
                }
                return self.seen.last_mut();
            }
            "booking" => {
                let v: serde_json::Value = serde_json::from_str(data).unwrap_or_default();
                if let (Some(id), Some(st)) = (v["id"].as_u64(), v["status"].as_str()) {
                    self.bookings.push((now, id, st.to_string()));
                }
            }
            "lagged" => self.lagged += data.trim().parse::<u64>().unwrap_or(1),
            _ => {}
        }
        None
    }
}
