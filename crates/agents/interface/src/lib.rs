//! The interface agent: the web booking site (log in, Book a Robot with its confirmation
//! screen, View Bookings, Monitor Robots, Telepresence, an admin view) and the JSON API behind
//! every page action.
//!
//! The web layer ([`http`]) talks to the rest of the system only through a [`Backend`]:
//! [`bus_backend`] is the product (scheduling and kbase queryables, robot states over the bus),
//! [`memory::MemoryBackend`] is the test double the web tests run against. The decisions —
//! parsing and validating request bodies ([`api`]), who may do what ([`auth`]), times
//! ([`timefmt`]), the fleet's trails ([`fleet`]) — are plain functions tested directly; the
//! axum layer only wires them to HTTP.

pub mod agent;
pub mod api;
pub mod auth;
pub mod backend;
pub mod building;
pub mod bus_backend;
pub mod fleet;
pub mod http;
pub mod memory;
pub mod pages;
/// Times as people read and type them (`umr_msgs::timefmt`: the scenario files use them too).
pub use umr_msgs::timefmt;
pub mod view;

pub use agent::{run_agent, InterfaceConfig};
pub use backend::{
    Backend, BackendError, BookingRecord, FloorMap, LiveEvent, LocationInfo, RobotView, User,
};
