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

/// Runs the planner of robot `robot` as the system config says: its home and dock from the
/// robot's section, tunables from `[agents.behavior-planner]`, places from the config's map.
pub async fn run_from_config(
    system: &umr_config::SystemConfig,
    robot: &str,
    session: umr_bus::Session,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    let rc = system
        .robot(robot)
        .ok_or_else(|| anyhow::anyhow!("robot `{robot}` is not in {}", system.source.display()))?;
    let settings = system.agent("behavior-planner").settings;
    let cfg = PlannerConfig::from_settings(robot, &rc.dock, &settings)?;
    let map = system.map_path();
    let building = umr_map::load(&map)?;
    run_agent(cfg, Site::from_building(&building), session, stop).await
}
