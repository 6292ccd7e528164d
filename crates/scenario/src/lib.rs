//! Scenario scripts (DESIGN §2): a scenario names a system config, a start clock time and a
//! real-time factor, and a timeline — bookings, cancellations, people who answer (or ignore)
//! the robots' asks, people walking, obstacles placed and removed, processes killed, stopped
//! and started — and ends with expectations. [`run::run`] launches the whole system as separate
//! processes, drives the timeline through the web API and the bus, and writes a report.
//!
//! The decisions live in cores with no I/O: [`file`] (load and check a scenario),
//! [`director`] (what to do when), [`record`] (what happened), [`follow`] (what a user saw
//! following a robot on the web's live feed, and its check) and [`report`] (expectations, the
//! JSON report and its figures). [`run`] is the thin runtime.

pub mod director;
pub mod figures;
pub mod file;
pub mod follow;
pub mod http;
pub mod inprocess;
pub mod inweb;
pub mod record;
pub mod report;
pub mod run;

pub use file::{load, Scenario, ScenarioError};
