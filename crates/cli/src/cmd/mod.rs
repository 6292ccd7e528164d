//! One module per verb of `umr`.
pub mod kbase;
pub mod map;
pub mod user;
pub mod nav;
pub mod schedule;
