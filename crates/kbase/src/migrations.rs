//! The schema, as an ordered list of migrations. Migration N takes a database at version N-1
//! to version N; each runs in its own transaction and records itself in `schema_migrations`.
//!
//! Migrations only ever add (tables, columns, indexes): no migration drops or rewrites data,
//! so an upgrade can never lose a booking. A database newer than this build is refused, not
//! downgraded.

/// `PRAGMA application_id` of a UMR kbase ("UMRK"): tells our file from another program's
/// SQLite database.
pub const APPLICATION_ID: i32 = 0x554D_524B;

pub struct Migration {
    pub version: u32,
    pub description: &'static str,
    pub sql: &'static str,
}

/// Every migration, in order; `MIGRATIONS[i].version == i + 1`.
pub const MIGRATIONS: &[Migration] = &[
    Migration {
        version: 1,
        description: "users, bookings, booking history, schedule",
        sql: r#"
CREATE TABLE users (
    name           TEXT PRIMARY KEY NOT NULL,
    password_hash  TEXT NOT NULL,          -- argon2id PHC string
    admin          INTEGER NOT NULL DEFAULT 0,
    demo           INTEGER NOT NULL DEFAULT 0,
    created_ms     INTEGER NOT NULL        -- wall clock, Unix ms
) STRICT;

CREATE TABLE bookings (
    id                INTEGER PRIMARY KEY AUTOINCREMENT,
    user              TEXT NOT NULL,
    spec_json         TEXT NOT NULL,        -- msgs::TaskSpec
    kind              TEXT NOT NULL,        -- TaskSpec::kind_name
    start_location    TEXT NOT NULL,
    end_location      TEXT NOT NULL,
    time_request_json TEXT NOT NULL,        -- msgs::TimeRequest
    window_start_ms   INTEGER NOT NULL,
    window_end_ms     INTEGER NOT NULL,
    status            TEXT NOT NULL,        -- msgs::BookingStatus, snake_case
    robot             TEXT,
    planned_start_ms  INTEGER,
    planned_end_ms    INTEGER,
    actual_start_ms   INTEGER,
    actual_end_ms     INTEGER,
    failure_reason    TEXT,                 -- msgs::FailureReason, snake_case
    failure_detail    TEXT,
    distance_m        REAL,
    created_ms        INTEGER NOT NULL,     -- sim time
    updated_ms        INTEGER NOT NULL
) STRICT;
CREATE INDEX bookings_by_user ON bookings (user, id);
CREATE INDEX bookings_by_status ON bookings (status, window_start_ms);

CREATE TABLE booking_history (
    id                INTEGER PRIMARY KEY AUTOINCREMENT,
    booking_id        INTEGER NOT NULL REFERENCES bookings (id),
    stamp_ms          INTEGER NOT NULL,
    status            TEXT NOT NULL,
    robot             TEXT,
    planned_start_ms  INTEGER,
    planned_end_ms    INTEGER,
    reason            TEXT,
    detail            TEXT
) STRICT;
CREATE INDEX booking_history_by_booking ON booking_history (booking_id, id);

CREATE TABLE schedule (
    robot      TEXT PRIMARY KEY NOT NULL,
    stamp_ms   INTEGER NOT NULL,
    plan_json  TEXT NOT NULL               -- msgs::RobotPlan
) STRICT;
"#,
    },
    Migration {
        version: 2,
        description: "robot state history, navigation legs",
        sql: r#"
CREATE TABLE robot_states (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    robot       TEXT NOT NULL,
    stamp_ms    INTEGER NOT NULL,
    status      TEXT NOT NULL,
    booking_id  INTEGER,
    floor       INTEGER NOT NULL,
    x           REAL NOT NULL,
    y           REAL NOT NULL,
    battery     REAL NOT NULL,
    state_json  TEXT NOT NULL              -- msgs::RobotState
) STRICT;
CREATE INDEX robot_states_by_robot ON robot_states (robot, stamp_ms);

CREATE TABLE nav_legs (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    robot       TEXT NOT NULL,
    booking_id  INTEGER,
    stamp_ms    INTEGER NOT NULL,
    distance_m  REAL NOT NULL,
    duration_s  REAL NOT NULL,
    arrived     INTEGER NOT NULL
) STRICT;
CREATE INDEX nav_legs_by_robot ON nav_legs (robot, id);
"#,
    },
];

/// The schema version this build writes.
pub fn latest() -> u32 {
    MIGRATIONS.last().map_or(0, |m| m.version)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_are_consecutive_from_one() {
        for (i, m) in MIGRATIONS.iter().enumerate() {
            assert_eq!(m.version as usize, i + 1, "{}", m.description);
        }
    }

    #[test]
    fn migrations_never_drop_or_delete() {
        for m in MIGRATIONS {
            let sql = m.sql.to_ascii_uppercase();
            for bad in ["DROP ", "DELETE ", "UPDATE ", "ALTER TABLE"] {
                // ALTER TABLE … ADD COLUMN is fine, but nothing else: keep them additive.
                if bad == "ALTER TABLE" {
                    assert!(
                        !sql.contains(bad) || sql.contains("ADD COLUMN"),
                        "migration {} alters a table",
                        m.version
                    );
                } else {
                    assert!(!sql.contains(bad), "migration {} has {bad}", m.version);
                }
            }
        }
    }
}
