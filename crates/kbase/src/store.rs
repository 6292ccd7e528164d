//! The system of record: one SQLite file (WAL, `synchronous=FULL`) holding users, bookings with
//! their full history, each robot's current plan, sampled robot states and navigation legs.
//!
//! Every write is one transaction, and a method that writes returns only after its commit is on
//! disk: what the kbase confirms survives a crash of the process or the machine. Opening a file
//! checks that it really is a UMR kbase (SQLite header, `application_id`, schema version) and
//! refuses anything else with an error naming the file; migrations only add, never drop. Every
//! value reaches SQL as a bound parameter, never spliced into the statement text.
//!
//! This file opens the file, checks it and migrates it; one module per kind of record does the
//! rest: `users`, `bookings` (with `booking_change` for a booking's status changes and
//! `booking_row` for reading one back), `plans`, `states` and `legs`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{params, Connection, OpenFlags, TransactionBehavior};
use umr_msgs::SimTime;

pub use crate::error::{Result, StoreError};
use crate::migrations::{self, APPLICATION_ID, MIGRATIONS};

mod booking_change;
mod booking_row;
mod bookings;
mod legs;
mod plans;
mod states;
mod users;

pub use booking_change::transition_allowed;
pub use legs::FIT_WINDOW_LEGS;
pub use users::CreatedAccount;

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

#[derive(Debug, Clone, Copy)]
struct LastState {
    stamp: SimTime,
    status: umr_msgs::RobotStatus,
    booking_id: Option<u64>,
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

    fn write_tx(&mut self) -> Result<rusqlite::Transaction<'_>> {
        write_tx(&mut self.conn)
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

#[cfg(test)]
#[path = "store_tests.rs"]
mod tests;
