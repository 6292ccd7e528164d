//! The behaviour interaction planner of one robot (the paper's Behavior Interaction Planner).
//!
//! It turns each task into a plan of actions and interactions with preconditions and effects
//! ([`plan`]), and executes it ([`BehaviorPlanner`], an [`umr_agent::Core`]): navigation goals
//! to navigation, texts and buttons to the onboard UI, elevator rides to the sim, progress and
//! outcomes to the server. [`site`] is what it knows of the building.
//!
//! Keys: reads `umr/robot/{id}/{plan/command, nav/status, ui/press, elevator, battery, odom,
//! teleop}`; writes `…/{plan/status, task/event, nav/goal, nav/teleop, ui/show, elevator}`.

pub mod config;
pub mod core;
pub mod plan;
pub mod site;

pub use crate::config::PlannerConfig;
pub use crate::core::BehaviorPlanner;
pub use crate::site::Site;

/// The planner of `cfg.robot` on `site`, its settings and places checked.
pub fn build_core(cfg: PlannerConfig, site: Site) -> anyhow::Result<BehaviorPlanner> {
    cfg.validate()?;
    site.check()?;
    cfg.check_places(&site)?;
    Ok(BehaviorPlanner::new(cfg, site))
}
