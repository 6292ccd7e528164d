//! The kbase's robot states: sampled as they come (the first, one per sampling interval,
//! and every change of status or task) and pruned by age and count.

use rusqlite::{params, Connection, OptionalExtension};
use umr_msgs::kbase::{StateHistory, MAX_LIST};
use umr_msgs::{RobotState, SimTime};

use super::{
    from_json, from_name, name_of, sql_id, to_json, write_tx, Context, LastState, Result, Store,
    StoreError, StoreOptions,
};

impl Store {
    /// Records a robot state if the sampling keeps it (the first one, one per sampling
    /// interval, and every change of status or task); returns whether it was stored.
    pub fn record_state(&mut self, state: &RobotState) -> Result<bool> {
        if !umr_msgs::keys::valid_id(&state.robot) {
            return Err(StoreError::Invalid {
                what: "robot id",
                detail: format!("{:?}", state.robot),
            });
        }
        let last = match self.last_state.get(&state.robot) {
            Some(l) => Some(*l),
            None => self.newest_state(&state.robot)?,
        };
        let keep = match last {
            None => true,
            Some(l) => {
                l.status != state.status
                    || l.booking_id != state.booking_id
                    || state.stamp.0 >= l.stamp.0 + self.options.state_sample_ms
                    // The clock went back (a restarted sim): start sampling afresh.
                    || state.stamp < l.stamp
            }
        };
        if !keep {
            return Ok(false);
        }
        let tx = write_tx(&mut self.conn)?;
        tx.execute(
            "INSERT INTO robot_states (robot, stamp_ms, status, booking_id, floor, x, y, battery, state_json)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
            params![
                state.robot,
                state.stamp.0,
                name_of(&state.status),
                state.booking_id.map(sql_id),
                state.floor,
                state.pose.x,
                state.pose.y,
                state.battery,
                to_json(state),
            ],
        )
        .ctx(|| format!("storing state of {:?}", state.robot))?;
        self.stored_since_prune += 1;
        if self.stored_since_prune >= PRUNE_EVERY {
            prune_states(&tx, &state.robot, state.stamp, &self.options)?;
            self.stored_since_prune = 0;
        }
        tx.commit().ctx(|| "committing robot state".into())?;
        self.last_state.insert(
            state.robot.clone(),
            LastState {
                stamp: state.stamp,
                status: state.status,
                booking_id: state.booking_id,
            },
        );
        Ok(true)
    }

    /// Applies the retention limits to every robot's states now.
    pub fn prune_states(&mut self) -> Result<u64> {
        let robots: Vec<(String, i64)> = {
            let mut st = self
                .conn
                .prepare("SELECT robot, MAX(stamp_ms) FROM robot_states GROUP BY robot")
                .ctx(|| "listing robots".into())?;
            let rows = st
                .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
                .and_then(|rows| rows.collect::<rusqlite::Result<Vec<_>>>())
                .ctx(|| "listing robots".into())?;
            rows
        };
        let options = self.options;
        let tx = self.write_tx()?;
        let mut removed = 0;
        for (robot, newest) in robots {
            removed += prune_states(&tx, &robot, SimTime(newest), &options)?;
        }
        tx.commit().ctx(|| "committing prune".into())?;
        Ok(removed)
    }

    fn newest_state(&self, robot: &str) -> Result<Option<LastState>> {
        let row: Option<(i64, String, Option<i64>)> = self
            .conn
            .query_row(
                "SELECT stamp_ms, status, booking_id FROM robot_states WHERE robot = ?1
                 ORDER BY stamp_ms DESC, id DESC LIMIT 1",
                [robot],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
            )
            .optional()
            .ctx(|| format!("reading newest state of {robot:?}"))?;
        row.map(|(stamp, status, booking)| {
            Ok(LastState {
                stamp: SimTime(stamp),
                status: from_name("robot_states", 0, &status)?,
                booking_id: booking.map(|b| b as u64),
            })
        })
        .transpose()
    }

    /// A robot's stored states in `[since, until]`, oldest first; the newest `limit` of them.
    pub fn state_history(&self, q: &StateHistory) -> Result<Vec<RobotState>> {
        let limit = q.limit.unwrap_or(MAX_LIST).min(MAX_LIST);
        let mut st = self
            .conn
            .prepare(
                "SELECT id, state_json FROM (
                     SELECT id, stamp_ms, state_json FROM robot_states
                     WHERE robot = ?1 AND stamp_ms >= ?2 AND stamp_ms <= ?3
                     ORDER BY stamp_ms DESC, id DESC LIMIT ?4
                 ) ORDER BY stamp_ms, id",
            )
            .ctx(|| "reading state history".into())?;
        let rows = st
            .query_map(
                params![
                    q.robot,
                    q.since.map_or(i64::MIN, |t| t.0),
                    q.until.map_or(i64::MAX, |t| t.0),
                    limit
                ],
                |r| Ok((r.get::<_, i64>(0)?, r.get::<_, String>(1)?)),
            )
            .and_then(|rows| rows.collect::<rusqlite::Result<Vec<_>>>())
            .ctx(|| "reading state history".into())?;
        rows.iter()
            .map(|(id, j)| from_json("robot_states", *id, j))
            .collect()
    }
}

/// Prune a robot's old states after this many stored ones (pruning is a range delete on an
/// index, cheap but not free).
const PRUNE_EVERY: u32 = 200;

fn prune_states(
    conn: &Connection,
    robot: &str,
    newest: SimTime,
    options: &StoreOptions,
) -> Result<u64> {
    let old = conn
        .execute(
            "DELETE FROM robot_states WHERE robot = ?1 AND stamp_ms < ?2",
            params![robot, newest.0.saturating_sub(options.state_retention_ms)],
        )
        .ctx(|| format!("pruning states of {robot:?}"))?;
    let excess = conn
        .execute(
            "DELETE FROM robot_states WHERE robot = ?1 AND id <= (
                 SELECT id FROM robot_states WHERE robot = ?1 ORDER BY id DESC LIMIT 1 OFFSET ?2)",
            params![robot, options.state_max_rows_per_robot],
        )
        .ctx(|| format!("pruning states of {robot:?}"))?;
    Ok((old + excess) as u64)
}
