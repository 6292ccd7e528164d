//! One module per verb of `umr`.
pub mod kbase;
pub mod user;
