//! The kbase's copy of each robot's current plan, as the scheduler last published it.

use rusqlite::{params, OptionalExtension};
use umr_msgs::RobotPlan;

use super::{from_json, to_json, Context, Result, Store, StoreError};

impl Store {
    /// Replaces a robot's current plan.
    pub fn set_plan(&mut self, plan: &RobotPlan) -> Result<()> {
        if !umr_msgs::keys::valid_id(&plan.robot) {
            return Err(StoreError::Invalid {
                what: "robot id",
                detail: format!("{:?}", plan.robot),
            });
        }
        let tx = self.write_tx()?;
        tx.execute(
            "INSERT INTO schedule (robot, stamp_ms, plan_json) VALUES (?1, ?2, ?3)
             ON CONFLICT (robot) DO UPDATE SET stamp_ms = excluded.stamp_ms, plan_json = excluded.plan_json",
            params![plan.robot, plan.stamp.0, to_json(plan)],
        )
        .ctx(|| format!("storing plan of {:?}", plan.robot))?;
        tx.commit().ctx(|| "committing plan".into())
    }

    pub fn plan(&self, robot: &str) -> Result<Option<RobotPlan>> {
        let row: Option<String> = self
            .conn
            .query_row(
                "SELECT plan_json FROM schedule WHERE robot = ?1",
                [robot],
                |r| r.get(0),
            )
            .optional()
            .ctx(|| format!("reading plan of {robot:?}"))?;
        row.map(|j| from_json("schedule", 0, &j)).transpose()
    }

    pub fn plans(&self) -> Result<Vec<RobotPlan>> {
        let mut st = self
            .conn
            .prepare("SELECT rowid, plan_json FROM schedule ORDER BY robot")
            .ctx(|| "listing plans".into())?;
        let rows = st
            .query_map([], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, String>(1)?)))
            .and_then(|rows| rows.collect::<rusqlite::Result<Vec<_>>>())
            .ctx(|| "listing plans".into())?;
        rows.iter()
            .map(|(id, j)| from_json("schedule", *id, j))
            .collect()
    }
}
