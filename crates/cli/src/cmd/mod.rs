//! One module per verb of `umr`.
pub mod agent;
pub mod bus;
pub mod kbase;
pub mod launch;
pub mod map;
pub mod nav;
pub mod scenario;
pub mod schedule;
pub mod sim;
pub mod user;
