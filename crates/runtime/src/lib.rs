//! The runtime side of every agent: what wires a pure [`umr_agent::Core`] to the bus and the
//! clock (quinn's split: `umr-agent` is the contract with no I/O, this crate is tokio).
//!
//! - [`run`]: runs one core on a bus session, following the sim's clock or the wall clock,
//!   until asked to stop;
//! - [`typed`]: typed publish and subscribe of `umr_msgs` messages, for the agents whose
//!   runtime is more than a core (the interface).

mod run;
pub mod typed;

pub use run::{run, shutdown_signal, wall_now, ClockMode};
