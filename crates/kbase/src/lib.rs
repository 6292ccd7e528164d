//! The kbase: UMR's system of record.
//!
//! [`store`] is the SQLite file (bookings and their history, schedules, robot states,
//! navigation legs, users); [`calibration`] fits travel times from recorded legs; [`core`]
//! answers the `umr/kbase/...` queries from the store with no other I/O; [`agent`] puts that
//! core on the bus ([`run_agent_on`] is `umr agent kbase`). See `docs/kbase.md`.

pub mod agent;
pub mod bench;
pub mod calibration;
pub mod core;
pub mod error;
pub mod harness;
pub mod migrations;
pub mod password;
pub mod store;

pub use crate::core::KbaseCore;
pub use agent::{run_agent_on, AgentConfig, KbaseAgent};
pub use store::{Store, StoreError, StoreOptions};

/// The kbase file's name inside the system's data directory.
pub const DB_FILE: &str = "kbase.sqlite";

/// The kbase file of a data directory.
pub fn db_path(data_dir: &std::path::Path) -> std::path::PathBuf {
    data_dir.join(DB_FILE)
}

/// Travel-time fallback without history, m/s: the map planner's default speed.
pub const DEFAULT_NOMINAL_SPEED_MPS: f64 = 0.6;
