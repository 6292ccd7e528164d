//! The robot manager: the robot's link to the server.
//!
//! It takes the executing manager's task commands on `umr/robot/{id}/task`, refuses a start
//! while the robot is busy, hands the rest to the behaviour planner on
//! `umr/robot/{id}/plan/command`, and publishes the robot's state (pose, floor, battery,
//! status, current task, step and progress) on `umr/robot/{id}/state` a few times a second.
//! Its runtime holds the robot's liveliness token, `umr/alive/robot-manager/{id}`.
//!
//! [`RobotManager`] is the core (no I/O); the state comes from odometry, the battery and the
//! planner's status, so the manager never guesses: until it has heard the robot's pose and
//! battery, it publishes no state at all.

pub mod core;

pub use crate::core::{ManagerConfig, RobotManager};

/// Runs the manager of `cfg.robot` on the bus, following the sim clock, until `stop`. While
/// it runs, the robot's liveliness token `umr/alive/robot-manager/{id}` is held.
pub async fn run_agent(
    cfg: ManagerConfig,
    session: umr_bus::Session,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    cfg.validate()?;
    let core = RobotManager::new(cfg);
    umr_agent::runtime::run(
        core,
        session,
        umr_agent::runtime::ClockMode::FollowSim,
        stop,
    )
    .await
}

/// Runs the manager of robot `robot` with the `[agents.robot-manager]` settings of the system
/// config.
pub async fn run_from_config(
    system: &umr_config::SystemConfig,
    robot: &str,
    session: umr_bus::Session,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    anyhow::ensure!(
        system.robot(robot).is_some(),
        "robot `{robot}` is not in {}",
        system.source.display()
    );
    let settings = system.agent("robot-manager").settings;
    run_agent(
        ManagerConfig::from_settings(robot, &settings)?,
        session,
        stop,
    )
    .await
}
