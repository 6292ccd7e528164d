//! Each robot's part of the report (distance, battery, charging, localization error, where it
//! ended and its last status) and every collision, from what was recorded.

use crate::file::Scenario;
use crate::record::Recorder;

use super::model::{CollisionReport, EndedAt, LocErrorReport, RobotReport};
use super::status::fmt;

/// One report per robot of the config, in its order.
pub(super) fn reports(sc: &Scenario, record: &Recorder) -> Vec<RobotReport> {
    sc.robots
        .iter()
        .map(|r| RobotReport {
            robot: r.clone(),
            distance_m: record
                .trajectories
                .get(r)
                .map(|t| t.distance_m)
                .unwrap_or(0.0),
            min_battery: record.min_battery.get(r).copied(),
            last_battery: record.last_battery.get(r).copied(),
            collisions: record.collisions.iter().filter(|c| &c.0 == r).count(),
            charging_from: record
                .charging_from
                .get(r)
                .map(|v| v.iter().map(|t| fmt(*t)).collect())
                .unwrap_or_default(),
            localization_error: record.loc_errors.get(r).and_then(|e| LocErrorReport::of(e)),
            ended_at: record.truth(r).map(|t| EndedAt {
                floor: t.floor,
                x: t.x,
                y: t.y,
            }),
            last_status: record.last_status.get(r).map(|s| s.0),
            last_state_at: record.last_status.get(r).map(|s| fmt(s.1)),
        })
        .collect()
}

/// Every collision, in the order they came.
pub(super) fn collisions(record: &Recorder) -> Vec<CollisionReport> {
    record
        .collisions
        .iter()
        .map(|(r, c, v, own)| CollisionReport {
            robot: r.clone(),
            robot_speed_mps: *v,
            robots_doing: *own,
            at: fmt(c.stamp),
            floor: c.floor,
            x: c.x,
            y: c.y,
            with: c.with.clone(),
        })
        .collect()
}
