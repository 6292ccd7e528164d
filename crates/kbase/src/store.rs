//! The system of record: one SQLite file (WAL, `synchronous=FULL`) holding users, bookings with
//! their full history, each robot's current plan, sampled robot states and navigation legs.
//!
//! Every write is one transaction, and a method that writes returns only after its commit is on
//! disk: what the kbase confirms survives a crash of the process or the machine. Opening a file
//! checks that it really is a UMR kbase (SQLite header, `application_id`, schema version) and
//! refuses anything else with an error naming the file; migrations only add, never drop. Every
//! value reaches SQL as a bound parameter, never spliced into the statement text.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{params, Connection, OpenFlags, OptionalExtension, Row, TransactionBehavior};
use umr_msgs::kbase::{
    AuthReply, Booking, BookingChange, BookingFilter, BookingRecord, CreateBooking, HistoryEntry,
    ListBookings, NavLeg, StateHistory, UpdateBooking, UserInfo, MAX_LIST,
};
use umr_msgs::{BookingStatus, RobotPlan, RobotState, SimTime, TaskSpec};

pub use crate::error::{Result, StoreError};
use crate::migrations::{self, APPLICATION_ID, MIGRATIONS};
use crate::password;

mod booking_change;

pub use booking_change::transition_allowed;
use booking_change::{apply_change, insert_history, HistoryRow};

trait Context<T> {
    fn ctx(self, what: impl FnOnce() -> String) -> Result<T>;
}

impl<T> Context<T> for rusqlite::Result<T> {
    fn ctx(self, what: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|source| StoreError::Sqlite {
            what: what(),
            source,
        })
    }
}

/// How robot states are sampled and how long they are kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StoreOptions {
    /// Keep at most one state per robot per this many ms (sim time), plus every change of
    /// status or task.
    pub state_sample_ms: i64,
    /// Drop a robot's states older than this (sim time, relative to its newest).
    pub state_retention_ms: i64,
    /// And never keep more than this many states per robot.
    pub state_max_rows_per_robot: i64,
}

impl Default for StoreOptions {
    fn default() -> Self {
        StoreOptions {
            state_sample_ms: 1_000,
            state_retention_ms: 7 * 24 * 3600 * 1000,
            state_max_rows_per_robot: 200_000,
        }
    }
}

/// Prune a robot's old states after this many stored ones (pruning is a range delete on an
/// index, cheap but not free).
const PRUNE_EVERY: u32 = 200;

/// Fitting uses at most this many of a robot's most recent legs.
pub const FIT_WINDOW_LEGS: u32 = 1_000;

#[derive(Debug, Clone, Copy)]
struct LastState {
    stamp: SimTime,
    status: umr_msgs::RobotStatus,
    booking_id: Option<u64>,
}

/// An account [`Store::ensure_accounts`] made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CreatedAccount {
    pub name: String,
    pub admin: bool,
    /// The admin's generated password (demo passwords are their names).
    pub generated_password: Option<String>,
}

/// An open kbase file.
pub struct Store {
    conn: Connection,
    path: PathBuf,
    options: StoreOptions,
    last_state: HashMap<String, LastState>,
    stored_since_prune: u32,
}

const SQLITE_HEADER: &[u8; 16] = b"SQLite format 3\0";

impl Store {
    /// Opens (creating if need be) the kbase at `path` and brings its schema up to date.
    pub fn open(path: impl AsRef<Path>) -> Result<Store> {
        Store::open_with(path, StoreOptions::default())
    }

    pub fn open_with(path: impl AsRef<Path>, options: StoreOptions) -> Result<Store> {
        Store::open_at_version(path, options, migrations::latest())
    }

    /// Opens and migrates only up to `target` (tests build old databases with it).
    pub(crate) fn open_at_version(
        path: impl AsRef<Path>,
        options: StoreOptions,
        target: u32,
    ) -> Result<Store> {
        let path = path.as_ref().to_path_buf();
        check_header(&path)?;
        let conn = Connection::open_with_flags(
            &path,
            OpenFlags::SQLITE_OPEN_READ_WRITE
                | OpenFlags::SQLITE_OPEN_CREATE
                | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|source| StoreError::Open {
            path: path.clone(),
            source,
        })?;
        let mut store = Store {
            conn,
            path,
            options,
            last_state: HashMap::new(),
            stored_since_prune: 0,
        };
        store.prepare(target)?;
        Ok(store)
    }

    /// The connection, for tests that look underneath the API.
    #[cfg(test)]
    pub(crate) fn conn(&self) -> &Connection {
        &self.conn
    }

    /// The file this store writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn corrupt_or(&self, e: rusqlite::Error, what: &str) -> StoreError {
        use rusqlite::ErrorCode::{DatabaseCorrupt, NotADatabase};
        match e.sqlite_error_code() {
            Some(NotADatabase) => StoreError::NotADatabase {
                path: self.path.clone(),
            },
            Some(DatabaseCorrupt) => StoreError::Corrupt {
                path: self.path.clone(),
                detail: e.to_string(),
            },
            _ => StoreError::Sqlite {
                what: what.to_string(),
                source: e,
            },
        }
    }

    /// Checks what the file is, sets the connection up, runs pending migrations.
    fn prepare(&mut self, target: u32) -> Result<()> {
        // Read-only look first: nothing is written to a file that turns out not to be ours.
        self.conn
            .busy_timeout(Duration::from_secs(10))
            .map_err(|e| self.corrupt_or(e, "setting busy timeout"))?;
        let tables = self.check_ours()?;
        if !tables.is_empty() {
            self.check_integrity()?;
        }
        self.set_durable()?;
        self.migrate_to(target)
    }

    /// Refuses a database of another program, or of a newer kbase; gives the file's tables.
    fn check_ours(&self) -> Result<Vec<String>> {
        let app_id: i32 = self
            .conn
            .query_row("PRAGMA application_id", [], |r| r.get(0))
            .map_err(|e| self.corrupt_or(e, "reading application_id"))?;
        let tables: Vec<String> = {
            let mut st = self
                .conn
                .prepare("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")
                .map_err(|e| self.corrupt_or(e, "listing tables"))?;
            let rows = st
                .query_map([], |r| r.get(0))
                .and_then(|rows| rows.collect::<rusqlite::Result<Vec<String>>>());
            rows.map_err(|e| self.corrupt_or(e, "listing tables"))?
        };
        if app_id != APPLICATION_ID && app_id != 0 {
            return Err(StoreError::Foreign {
                path: self.path.clone(),
                detail: format!("application_id is {app_id:#x}, a kbase's is {APPLICATION_ID:#x}"),
            });
        }
        if app_id == 0 && !tables.is_empty() {
            return Err(StoreError::Foreign {
                path: self.path.clone(),
                detail: format!("it already has tables {tables:?}"),
            });
        }
        let found = self.schema_version()?;
        if found > migrations::latest() {
            return Err(StoreError::TooNew {
                path: self.path.clone(),
                found,
                supported: migrations::latest(),
            });
        }
        Ok(tables)
    }

    /// Refuses a damaged file (SQLite's quick check).
    fn check_integrity(&self) -> Result<()> {
        let check: String = self
            .conn
            .query_row("PRAGMA quick_check", [], |r| r.get(0))
            .map_err(|e| self.corrupt_or(e, "checking integrity"))?;
        if check != "ok" {
            return Err(StoreError::Corrupt {
                path: self.path.clone(),
                detail: format!("integrity check says {check:?}"),
            });
        }
        Ok(())
    }

    /// WAL with `synchronous=FULL` (a confirmed write survives a crash) and foreign keys on.
    fn set_durable(&self) -> Result<()> {
        let mode: String = self
            .conn
            .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
            .map_err(|e| self.corrupt_or(e, "setting WAL mode"))?;
        if mode != "wal" && mode != "memory" {
            return Err(StoreError::Sqlite {
                what: format!("WAL mode refused (journal_mode is {mode:?})"),
                source: rusqlite::Error::InvalidQuery,
            });
        }
        self.conn
            .execute_batch("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON;")
            .map_err(|e| self.corrupt_or(e, "setting synchronous=FULL"))
    }

    /// The schema version of the file (0 for a new, empty one).
    pub fn schema_version(&self) -> Result<u32> {
        let has_table: bool = self
            .conn
            .query_row(
                "SELECT EXISTS (SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'schema_migrations')",
                [],
                |r| r.get(0),
            )
            .map_err(|e| self.corrupt_or(e, "reading schema version"))?;
        if !has_table {
            return Ok(0);
        }
        let v: Option<u32> = self
            .conn
            .query_row("SELECT MAX(version) FROM schema_migrations", [], |r| {
                r.get(0)
            })
            .map_err(|e| self.corrupt_or(e, "reading schema version"))?;
        Ok(v.unwrap_or(0))
    }

    /// Applies the migrations up to `target` that the file does not have yet.
    fn migrate_to(&mut self, target: u32) -> Result<()> {
        for m in MIGRATIONS.iter().filter(|m| m.version <= target) {
            // IMMEDIATE takes the write lock first, so two processes opening a new file at
            // once apply each migration exactly once.
            let tx = self
                .conn
                .transaction_with_behavior(TransactionBehavior::Immediate)
                .ctx(|| "starting migration".into())?;
            tx.execute_batch(
                "CREATE TABLE IF NOT EXISTS schema_migrations (
                     version     INTEGER PRIMARY KEY NOT NULL,
                     description TEXT NOT NULL,
                     applied_ms  INTEGER NOT NULL
                 ) STRICT;",
            )
            .ctx(|| "creating schema_migrations".into())?;
            let done: bool = tx
                .query_row(
                    "SELECT EXISTS (SELECT 1 FROM schema_migrations WHERE version = ?1)",
                    [m.version],
                    |r| r.get(0),
                )
                .ctx(|| "reading schema_migrations".into())?;
            if done {
                continue;
            }
            tx.pragma_update(None, "application_id", APPLICATION_ID)
                .ctx(|| "setting application_id".into())?;
            tx.execute_batch(m.sql)
                .ctx(|| format!("migration {} ({})", m.version, m.description))?;
            tx.execute(
                "INSERT INTO schema_migrations (version, description, applied_ms) VALUES (?1, ?2, ?3)",
                params![m.version, m.description, wall_ms()],
            )
            .ctx(|| "recording migration".into())?;
            tx.commit()
                .ctx(|| format!("committing migration {}", m.version))?;
            tracing::info!(path = %self.path.display(), version = m.version, "kbase migrated: {}", m.description);
        }
        Ok(())
    }

    // ----- users -----

    /// Adds a user with an argon2id hash of `password`.
    pub fn add_user(&mut self, name: &str, password: &str, admin: bool, demo: bool) -> Result<()> {
        check_user_name(name)?;
        let hash = password::hash(password)?;
        let tx = self.write_tx()?;
        let exists: bool = tx
            .query_row(
                "SELECT EXISTS (SELECT 1 FROM users WHERE name = ?1)",
                [name],
                |r| r.get(0),
            )
            .ctx(|| "looking up user".into())?;
        if exists {
            return Err(StoreError::UserExists(name.to_string()));
        }
        tx.execute(
            "INSERT INTO users (name, password_hash, admin, demo, created_ms) VALUES (?1, ?2, ?3, ?4, ?5)",
            params![name, hash, admin, demo, wall_ms()],
        )
        .ctx(|| format!("adding user {name:?}"))?;
        tx.commit().ctx(|| "committing new user".into())
    }

    /// Replaces a user's password.
    pub fn set_password(&mut self, name: &str, password: &str) -> Result<()> {
        let hash = password::hash(password)?;
        let tx = self.write_tx()?;
        let n = tx
            .execute(
                "UPDATE users SET password_hash = ?2 WHERE name = ?1",
                params![name, hash],
            )
            .ctx(|| format!("setting password of {name:?}"))?;
        if n == 0 {
            return Err(not_found("user", name));
        }
        tx.commit().ctx(|| "committing password".into())
    }

    /// Removes a user (their bookings stay, as history).
    pub fn remove_user(&mut self, name: &str) -> Result<()> {
        let tx = self.write_tx()?;
        let n = tx
            .execute("DELETE FROM users WHERE name = ?1", [name])
            .ctx(|| format!("removing user {name:?}"))?;
        if n == 0 {
            return Err(not_found("user", name));
        }
        tx.commit().ctx(|| "committing user removal".into())
    }

    /// Creates the accounts a config asks for at first launch, leaving existing ones alone:
    /// each demo account with its name as password, and the admin account with a generated
    /// password, returned (it is shown once, never stored in clear).
    pub fn ensure_accounts(
        &mut self,
        demo: &[String],
        admin: Option<&str>,
    ) -> Result<Vec<CreatedAccount>> {
        let existing: std::collections::HashSet<String> =
            self.users()?.into_iter().map(|u| u.name).collect();
        let mut created = vec![];
        for name in demo {
            if !existing.contains(name) {
                self.add_user(name, name, false, true)?;
                created.push(CreatedAccount {
                    name: name.clone(),
                    admin: false,
                    generated_password: None,
                });
            }
        }
        if let Some(name) = admin {
            if !existing.contains(name) {
                let pw = password::generate();
                self.add_user(name, &pw, true, false)?;
                created.push(CreatedAccount {
                    name: name.to_string(),
                    admin: true,
                    generated_password: Some(pw),
                });
            }
        }
        Ok(created)
    }

    pub fn users(&self) -> Result<Vec<UserInfo>> {
        let mut st = self
            .conn
            .prepare("SELECT name, admin, demo, created_ms FROM users ORDER BY name")
            .ctx(|| "listing users".into())?;
        let rows = st
            .query_map([], |r| {
                Ok(UserInfo {
                    name: r.get(0)?,
                    admin: r.get(1)?,
                    demo: r.get(2)?,
                    created_ms: r.get(3)?,
                })
            })
            .and_then(|rows| rows.collect())
            .ctx(|| "listing users".into());
        rows
    }

    /// Checks a name and password. An unknown user costs the same hashing work as a wrong
    /// password and gets the same answer, so neither timing nor reply tells them apart.
    pub fn authenticate(&self, name: &str, password: &str) -> Result<AuthReply> {
        let row: Option<(String, bool)> = self
            .conn
            .query_row(
                "SELECT password_hash, admin FROM users WHERE name = ?1",
                [name],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()
            .ctx(|| "looking up user".into())?;
        Ok(match row {
            Some((hash, admin)) if password::verify(password, &hash) => AuthReply::Accepted {
                name: name.to_string(),
                admin,
            },
            Some(_) => AuthReply::Refused,
            None => {
                password::verify_against_dummy(password);
                AuthReply::Refused
            }
        })
    }

    // ----- bookings -----

    fn write_tx(&mut self) -> Result<rusqlite::Transaction<'_>> {
        write_tx(&mut self.conn)
    }

    /// Stores a new booking (status `requested`, then `scheduled` if it comes with a schedule),
    /// durably, and returns it with its id.
    pub fn create_booking(&mut self, req: &CreateBooking, now: SimTime) -> Result<Booking> {
        check_user_name(&req.user)?;
        if req.window_end < req.window_start {
            return Err(StoreError::Invalid {
                what: "window",
                detail: "window_end is before window_start".into(),
            });
        }
        let now = req.stamp.unwrap_or(now);
        let spec_json = to_json(&req.spec);
        let when_json = to_json(&req.when);
        let tx = self.write_tx()?;
        tx.execute(
            "INSERT INTO bookings (user, spec_json, kind, start_location, end_location,
                 time_request_json, window_start_ms, window_end_ms, status, created_ms, updated_ms)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'requested', ?9, ?9)",
            params![
                req.user,
                spec_json,
                req.spec.kind_name(),
                req.spec.start_location(),
                req.spec.end_location(),
                when_json,
                req.window_start.0,
                req.window_end.0,
                now.0,
            ],
        )
        .ctx(|| "storing booking".into())?;
        let id = u64::try_from(tx.last_insert_rowid()).map_err(|_| StoreError::Invalid {
            what: "booking id",
            detail: "negative rowid".into(),
        })?;
        insert_history(
            &tx,
            &HistoryRow::new(id, now, BookingStatus::Requested, None),
        )?;
        if let Some(a) = &req.schedule {
            apply_change(
                &tx,
                id,
                now,
                &BookingChange::Scheduled {
                    assignment: a.clone(),
                },
            )?;
        }
        let booking = read_booking(&tx, id)?;
        tx.commit().ctx(|| format!("committing booking {id}"))?;
        Ok(booking)
    }

    /// Applies one change to a booking, with its history row, durably. Repeating the current
    /// status is a no-op (a retried request changes nothing), except `scheduled` with a new
    /// assignment, which is a reschedule.
    pub fn update_booking(&mut self, req: &UpdateBooking, now: SimTime) -> Result<Booking> {
        let stamp = req.stamp.unwrap_or(now);
        let tx = self.write_tx()?;
        apply_change(&tx, req.booking_id, stamp, &req.change)?;
        let booking = read_booking(&tx, req.booking_id)?;
        tx.commit()
            .ctx(|| format!("committing booking {}", req.booking_id))?;
        Ok(booking)
    }

    pub fn booking(&self, id: u64) -> Result<Booking> {
        read_booking(&self.conn, id)
    }

    /// A booking with its whole history, oldest change first.
    pub fn booking_record(&self, id: u64) -> Result<BookingRecord> {
        let booking = read_booking(&self.conn, id)?;
        let mut st = self
            .conn
            .prepare(
                "SELECT id, stamp_ms, status, robot, planned_start_ms, planned_end_ms, reason, detail
                 FROM booking_history WHERE booking_id = ?1 ORDER BY id",
            )
            .ctx(|| "reading history".into())?;
        let raw = st
            .query_map([sql_id(id)], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, Option<String>>(3)?,
                    r.get::<_, Option<i64>>(4)?,
                    r.get::<_, Option<i64>>(5)?,
                    r.get::<_, Option<String>>(6)?,
                    r.get::<_, Option<String>>(7)?,
                ))
            })
            .and_then(|rows| rows.collect::<rusqlite::Result<Vec<_>>>())
            .ctx(|| format!("reading history of booking {id}"))?;
        let mut history = Vec::with_capacity(raw.len());
        for (row, stamp, status, robot, ps, pe, reason, detail) in raw {
            history.push(HistoryEntry {
                stamp: SimTime(stamp),
                status: from_name("booking_history", row, &status)?,
                robot,
                planned_start: ps.map(SimTime),
                planned_end: pe.map(SimTime),
                reason: reason
                    .map(|r| from_name("booking_history", row, &r))
                    .transpose()?,
                detail,
            });
        }
        Ok(BookingRecord { booking, history })
    }

    pub fn list_bookings(&self, q: &ListBookings) -> Result<Vec<Booking>> {
        let limit = q.limit.unwrap_or(MAX_LIST).min(MAX_LIST);
        let (cond, order) = match q.filter {
            BookingFilter::Current => (
                "status IN ('requested', 'scheduled', 'executing')",
                "COALESCE(planned_start_ms, window_start_ms), id",
            ),
            BookingFilter::Past => (
                "status IN ('completed', 'failed', 'cancelled', 'aborted')",
                "updated_ms DESC, id DESC",
            ),
            BookingFilter::All => ("1", "id DESC"),
        };
        // Only fixed fragments above are spliced; every value is a parameter.
        let sql = format!(
            "SELECT {BOOKING_COLUMNS} FROM bookings WHERE {cond} AND (?1 IS NULL OR user = ?1)
             ORDER BY {order} LIMIT ?2"
        );
        let mut st = self.conn.prepare(&sql).ctx(|| "listing bookings".into())?;
        let rows = st
            .query_map(params![q.user, limit], raw_booking)
            .and_then(|rows| rows.collect::<rusqlite::Result<Vec<_>>>())
            .ctx(|| "listing bookings".into())?;
        rows.into_iter().map(RawBooking::into_booking).collect()
    }

    // ----- schedule -----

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

    // ----- robot states -----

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

    // ----- navigation legs -----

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

fn write_tx(conn: &mut Connection) -> Result<rusqlite::Transaction<'_>> {
    // IMMEDIATE: take the write lock at BEGIN, so a busy file waits (busy_timeout) up front
    // instead of failing at COMMIT.
    conn.transaction_with_behavior(TransactionBehavior::Immediate)
        .ctx(|| "starting a write".into())
}

fn check_header(path: &Path) -> Result<()> {
    use std::io::Read;
    let mut file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => {
            return Err(StoreError::Open {
                path: path.to_path_buf(),
                source: rusqlite::Error::ToSqlConversionFailure(Box::new(e)),
            })
        }
    };
    let mut head = [0u8; 16];
    let mut n = 0;
    while n < head.len() {
        match file.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) => {
                return Err(StoreError::Open {
                    path: path.to_path_buf(),
                    source: rusqlite::Error::ToSqlConversionFailure(Box::new(e)),
                })
            }
        }
    }
    // An empty file is a database SQLite has not written yet.
    if n == 0 || (n == head.len() && &head == SQLITE_HEADER) {
        Ok(())
    } else {
        Err(StoreError::NotADatabase {
            path: path.to_path_buf(),
        })
    }
}

fn check_user_name(name: &str) -> Result<()> {
    if umr_msgs::keys::valid_id(name) {
        Ok(())
    } else {
        Err(StoreError::Invalid {
            what: "user name",
            detail: format!("{name:?}: use 1 to 64 ASCII letters, digits, '-' or '_'"),
        })
    }
}

fn not_found(what: &'static str, id: impl ToString) -> StoreError {
    StoreError::NotFound {
        what,
        id: id.to_string(),
    }
}

/// Booking ids are SQLite rowids: positive i64s. Anything larger matches no row.
fn sql_id(id: u64) -> i64 {
    i64::try_from(id).unwrap_or(-1)
}

fn wall_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

fn to_json<T: serde::Serialize>(v: &T) -> String {
    // Our own plain-data message types always serialise.
    serde_json::to_string(v).expect("kbase values serialise")
}

fn from_json<T: serde::de::DeserializeOwned>(table: &'static str, id: i64, j: &str) -> Result<T> {
    serde_json::from_str(j).map_err(|e| StoreError::BadRow {
        table,
        id,
        detail: e.to_string(),
    })
}

/// The snake_case name serde gives a unit enum variant (status, reason).
fn name_of<T: serde::Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        other => panic!("not a unit enum variant: {other:?}"),
    }
}

fn from_name<T: serde::de::DeserializeOwned>(table: &'static str, id: i64, s: &str) -> Result<T> {
    serde_json::from_value(serde_json::Value::String(s.to_string())).map_err(|e| {
        StoreError::BadRow {
            table,
            id,
            detail: format!("{s:?}: {e}"),
        }
    })
}

const BOOKING_COLUMNS: &str =
    "id, user, spec_json, time_request_json, window_start_ms, window_end_ms,
    status, robot, planned_start_ms, planned_end_ms, actual_start_ms, actual_end_ms,
    failure_reason, failure_detail, distance_m, created_ms, updated_ms";

struct RawBooking {
    id: i64,
    user: String,
    spec_json: String,
    when_json: String,
    window_start: i64,
    window_end: i64,
    status: String,
    robot: Option<String>,
    planned_start: Option<i64>,
    planned_end: Option<i64>,
    actual_start: Option<i64>,
    actual_end: Option<i64>,
    failure_reason: Option<String>,
    failure_detail: Option<String>,
    distance_m: Option<f64>,
    created: i64,
    updated: i64,
}

fn raw_booking(r: &Row<'_>) -> rusqlite::Result<RawBooking> {
    Ok(RawBooking {
        id: r.get(0)?,
        user: r.get(1)?,
        spec_json: r.get(2)?,
        when_json: r.get(3)?,
        window_start: r.get(4)?,
        window_end: r.get(5)?,
        status: r.get(6)?,
        robot: r.get(7)?,
        planned_start: r.get(8)?,
        planned_end: r.get(9)?,
        actual_start: r.get(10)?,
        actual_end: r.get(11)?,
        failure_reason: r.get(12)?,
        failure_detail: r.get(13)?,
        distance_m: r.get(14)?,
        created: r.get(15)?,
        updated: r.get(16)?,
    })
}

impl RawBooking {
    fn into_booking(self) -> Result<Booking> {
        const T: &str = "bookings";
        let spec: TaskSpec = from_json(T, self.id, &self.spec_json)?;
        Ok(Booking {
            id: self.id as u64,
            user: self.user,
            spec,
            when: from_json(T, self.id, &self.when_json)?,
            window_start: SimTime(self.window_start),
            window_end: SimTime(self.window_end),
            status: from_name(T, self.id, &self.status)?,
            robot: self.robot,
            planned_start: self.planned_start.map(SimTime),
            planned_end: self.planned_end.map(SimTime),
            actual_start: self.actual_start.map(SimTime),
            actual_end: self.actual_end.map(SimTime),
            failure_reason: self
                .failure_reason
                .map(|r| from_name(T, self.id, &r))
                .transpose()?,
            failure_detail: self.failure_detail,
            distance_m: self.distance_m,
            created: SimTime(self.created),
            updated: SimTime(self.updated),
        })
    }
}

fn read_booking(conn: &Connection, id: u64) -> Result<Booking> {
    let raw = conn
        .query_row(
            &format!("SELECT {BOOKING_COLUMNS} FROM bookings WHERE id = ?1"),
            [sql_id(id)],
            raw_booking,
        )
        .optional()
        .ctx(|| format!("reading booking {id}"))?;
    raw.ok_or_else(|| not_found("booking", id))?.into_booking()
}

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

#[cfg(test)]
#[path = "store_tests.rs"]
mod tests;
