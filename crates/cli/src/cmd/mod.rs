//! One module per verb of `umr`.
pub mod bus;
pub mod kbase;
pub mod map;
pub mod sim;
pub mod user;
pub mod nav;
