//! The onboard UI: the robot's touch screen and voice.
//!
//! Every `umr/robot/{id}/ui/show` is shown on the robot's touch-screen page, with its buttons,
//! and — when it asks to be — spoken through `espeak-ng` (when the machine has it; otherwise
//! the UI says so once in its log and shows text only). A press on the page is checked against
//! the prompt on screen and published on `umr/robot/{id}/ui/press` for the planner; a press
//! published there by someone else (a scripted person in a scenario) marks the prompt answered
//! on the page too.
//!
//! [`OnboardUi`] is the core (no I/O); [`web`] serves the page, [`speech`] speaks.

pub mod core;
pub mod runtime;
pub mod speech;
pub mod web;

pub use crate::core::{OnboardUi, PressError, Screen};
pub use crate::runtime::{run_agent, OnboardUiConfig};
