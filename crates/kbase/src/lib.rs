//! The kbase: UMR's system of record.
//!
//! [`store`] is the SQLite file (bookings and their history, schedules, robot states,
//! navigation legs, users); [`calibration`] fits travel times from recorded legs; [`core`]
//! answers the `umr/kbase/...` queries from the store with no other I/O. See `docs/kbase.md`.

pub mod calibration;
pub mod migrations;
pub mod password;
pub mod store;

pub use store::{Store, StoreError, StoreOptions};
