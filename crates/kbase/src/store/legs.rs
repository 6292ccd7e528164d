//! The kbase's navigation legs: each leg a robot drove (distance, duration, whether it
//! arrived), which the travel-time fits are made from.

use rusqlite::params;
use umr_msgs::kbase::{NavLeg, MAX_LIST};
use umr_msgs::SimTime;

use super::{sql_id, Context, Result, Store, StoreError};

impl Store {
    pub fn record_leg(&mut self, leg: &NavLeg) -> Result<u64> {
        if !umr_msgs::keys::valid_id(&leg.robot) {
            return Err(StoreError::Invalid {
                what: "robot id",
                detail: format!("{:?}", leg.robot),
            });
        }
        if !(leg.distance_m.is_finite() && leg.duration_s.is_finite())
            || leg.distance_m < 0.0
            || leg.duration_s < 0.0
        {
            return Err(StoreError::Invalid {
                what: "leg",
                detail: "distance_m and duration_s must be finite and >= 0".into(),
            });
        }
        let tx = self.write_tx()?;
        tx.execute(
            "INSERT INTO nav_legs (robot, booking_id, stamp_ms, distance_m, duration_s, arrived)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![
                leg.robot,
                leg.booking_id.map(sql_id),
                leg.stamp.0,
                leg.distance_m,
                leg.duration_s,
                leg.arrived
            ],
        )
        .ctx(|| "storing leg".into())?;
        let id = tx.last_insert_rowid() as u64;
        tx.commit().ctx(|| "committing leg".into())?;
        Ok(id)
    }

    /// Legs, newest first: one robot's or everyone's.
    pub fn legs(&self, robot: Option<&str>, limit: Option<u32>) -> Result<Vec<NavLeg>> {
        let limit = limit.unwrap_or(MAX_LIST).min(MAX_LIST);
        let mut st = self
            .conn
            .prepare(
                "SELECT robot, booking_id, stamp_ms, distance_m, duration_s, arrived FROM nav_legs
                 WHERE (?1 IS NULL OR robot = ?1) ORDER BY id DESC LIMIT ?2",
            )
            .ctx(|| "listing legs".into())?;
        let rows = st
            .query_map(params![robot, limit], |r| {
                Ok(NavLeg {
                    robot: r.get(0)?,
                    booking_id: r.get::<_, Option<i64>>(1)?.map(|b| b as u64),
                    stamp: SimTime(r.get(2)?),
                    distance_m: r.get(3)?,
                    duration_s: r.get(4)?,
                    arrived: r.get(5)?,
                })
            })
            .and_then(|rows| rows.collect())
            .ctx(|| "listing legs".into());
        rows
    }

    /// How many legs each robot has, by robot name.
    pub fn leg_counts(&self) -> Result<Vec<(String, u32)>> {
        let mut st = self
            .conn
            .prepare("SELECT robot, COUNT(*) FROM nav_legs GROUP BY robot ORDER BY robot")
            .ctx(|| "counting legs".into())?;
        let rows = st
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .and_then(|rows| rows.collect())
            .ctx(|| "counting legs".into());
        rows
    }

    pub fn leg_count(&self, robot: &str) -> Result<u32> {
        self.conn
            .query_row(
                "SELECT COUNT(*) FROM nav_legs WHERE robot = ?1",
                [robot],
                |r| r.get(0),
            )
            .ctx(|| "counting legs".into())
    }
}

/// Fitting uses at most this many of a robot's most recent legs.
pub const FIT_WINDOW_LEGS: u32 = 1_000;
