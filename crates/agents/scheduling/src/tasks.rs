//! How a booking becomes a scheduling task: "as soon as possible", an exact time and a window
//! all become a window on the start time, and each task type has a duration made of its
//! interaction time plus, for Transport and Escort, the drive from pickup to drop-off.

use serde::Deserialize;
use umr_msgs::{SimTime, TaskSpec, TimeRequest};

use crate::travel::TravelTable;

/// Interaction times, seconds (configurable under `[agents.scheduling]`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Durations {
    /// GoToRoom: announce arrival and wait a moment.
    pub goto_s: i64,
    /// Transport: someone loads the object (Done), and at the drop-off unloads it (Done).
    pub load_s: i64,
    pub unload_s: i64,
    /// DeliverMessage: speak it and wait for the acknowledgement.
    pub message_s: i64,
    /// Escort: greet the visitor; the walk takes `escort_pace` times the robot's drive.
    pub escort_greet_s: i64,
    pub escort_pace: f64,
}

impl Default for Durations {
    fn default() -> Self {
        Durations {
            goto_s: 60,
            load_s: 90,
            unload_s: 90,
            message_s: 90,
            escort_greet_s: 60,
            escort_pace: 1.5,
        }
    }
}

/// A request that cannot become a task.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal(pub String);

/// The task's start and end location indices and its duration, seconds.
pub fn shape(
    spec: &TaskSpec,
    travel: &TravelTable,
    dur: &Durations,
) -> Result<(usize, usize, i64), Refusal> {
    let loc = |what: &str, name: &str| {
        travel.index(name).ok_or_else(|| {
            Refusal(format!(
                "unknown {what} {name:?}: not a location of the map"
            ))
        })
    };
    Ok(match spec {
        TaskSpec::GoToRoom { room } => {
            let r = loc("room", room)?;
            (r, r, dur.goto_s)
        }
        TaskSpec::Transport { from, to, .. } => {
            let (a, b) = (loc("pickup room", from)?, loc("drop-off room", to)?);
            (a, b, dur.load_s + travel.secs(a, b) + dur.unload_s)
        }
        TaskSpec::DeliverMessage { room, .. } => {
            let r = loc("room", room)?;
            (r, r, dur.message_s)
        }
        TaskSpec::Escort { from, to } => {
            let (a, b) = (loc("meeting place", from)?, loc("destination", to)?);
            let walk = (travel.secs(a, b) as f64 * dur.escort_pace).ceil() as i64;
            (a, b, dur.escort_greet_s + walk)
        }
        TaskSpec::Telepresence { room, duration_s } => {
            let r = loc("room", room)?;
            (r, r, i64::from(*duration_s))
        }
    })
}

/// The window on the start time a request becomes, given the time now. ASAP is
/// `[now + lead, now + horizon]`: the objective (Σ start) then puts it as early as it fits.
pub fn window(
    when: &TimeRequest,
    now: SimTime,
    lead_s: i64,
    asap_horizon_s: i64,
) -> Result<(SimTime, SimTime), Refusal> {
    let earliest = now.plus_secs(lead_s as f64);
    let (s, e) = match *when {
        TimeRequest::Asap => (earliest, now.plus_secs(asap_horizon_s as f64)),
        TimeRequest::At(t) => (t, t),
        TimeRequest::Window(s, e) => {
            if e < s {
                return Err(Refusal("the window ends before it starts".into()));
            }
            (s, e)
        }
    };
    if e < earliest {
        return Err(Refusal(
            "the requested time is in the past (or too soon for a robot to get there)".into(),
        ));
    }
    Ok((s.max(earliest), e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::travel::Spot;

    fn table() -> TravelTable {
        let spot = Spot {
            floor: 7,
            x: 0.0,
            y: 0.0,
        };
        TravelTable::new(
            vec!["7705".into(), "7005".into()],
            vec![spot, spot],
            vec![vec![0, 100], vec![100, 0]],
        )
    }

    #[test]
    fn transport_includes_the_drive_between_its_rooms() {
        let spec = TaskSpec::Transport {
            from: "7705".into(),
            to: "7005".into(),
            object: "a bottle of water".into(),
        };
        let d = Durations::default();
        assert_eq!(shape(&spec, &table(), &d), Ok((0, 1, 90 + 100 + 90)));
        let bad = TaskSpec::GoToRoom {
            room: "9999".into(),
        };
        let err = shape(&bad, &table(), &d).unwrap_err();
        assert!(err.0.contains("\"9999\""), "{}", err.0);
    }

    #[test]
    fn every_time_request_becomes_a_window() {
        let now = SimTime(1_000_000);
        assert_eq!(
            window(&TimeRequest::Asap, now, 30, 3600),
            Ok((now.plus_secs(30.0), now.plus_secs(3600.0)))
        );
        let t = now.plus_secs(600.0);
        assert_eq!(window(&TimeRequest::At(t), now, 30, 3600), Ok((t, t)));
        let w = TimeRequest::Window(now.plus_secs(-100.0), now.plus_secs(900.0));
        // A window that began already starts now (plus the lead).
        assert_eq!(
            window(&w, now, 30, 3600),
            Ok((now.plus_secs(30.0), now.plus_secs(900.0)))
        );
        assert!(window(&TimeRequest::At(now.plus_secs(-60.0)), now, 30, 3600).is_err());
        let backwards = TimeRequest::Window(now.plus_secs(900.0), now.plus_secs(100.0));
        assert!(window(&backwards, now, 30, 3600).is_err());
    }
}
