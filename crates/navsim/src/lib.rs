//! Navigation with the simulated robot in the loop: one robot's navigation core and the
//! rapier2d world wired directly in lockstep, with no bus, faster than real time. The
//! navigation crate itself never links the simulator (a real robot's navigation binary has no
//! rapier in it); this crate brings the two together for navigation's sim tests and the
//! benchmark.
//!
//! - [`harness`]: a [`harness::Trial`] — the world, the core, scripted people and obstacles,
//!   delays between the two, and the score of the run;
//! - [`bench`]: `umr nav bench`, a seeded tour of a floor among wandering people.

pub mod bench;
pub mod harness;
