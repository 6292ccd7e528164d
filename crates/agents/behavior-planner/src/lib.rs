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

/// Runs the planner of `cfg.robot` on the bus, following the sim clock, until `stop`.
pub async fn run_agent(
    cfg: PlannerConfig,
    site: Site,
    session: umr_bus::Session,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    cfg.validate()?;
    site.check()?;
    cfg.check_places(&site)?;
    let core = BehaviorPlanner::new(cfg, site);
    umr_agent::runtime::run(
        core,
        session,
        umr_agent::runtime::ClockMode::FollowSim,
        stop,
    )
    .await
}
