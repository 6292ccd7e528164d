//! Every agent of the system by name — the one registry that `umr agent NAME` (a process) and
//! the scenario runner's in-process mode both use, so an agent is built from a config the same
//! way wherever it runs.
//!
//! - [`cores`]: an agent's core from the system config (its `[agents.NAME]` settings, the
//!   config's map and robots): the agents that are pure cores run in process from here;
//! - [`process`]: an agent run as this process on a bus session — a core under
//!   [`umr_runtime::run`], or the agents whose runtime is more than a core (the KBase's store,
//!   the sim's clock, the web servers of the interface and the onboard UI).
//!
//! The names and scopes (server or per robot) are [`umr_config::AGENTS`]: the config checks
//! its `[agents.*]` tables against them, and a test here checks that each is registered.

pub mod cores;
pub mod process;

pub use cores::build_core;
pub use process::run_agent;
