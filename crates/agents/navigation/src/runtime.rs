//! The navigation agent on the bus: the [`NavCore`] of one robot run by the shared core
//! runner ([`umr_agent::runtime::run`]), following the sim's clock. Nothing else happens
//! here: every decision is in the core.

use std::sync::Arc;

use anyhow::Context as _;

use crate::{NavConfig, NavCore, Site};

/// The navigation settings from a `[agents.navigation]` table (every field optional, unknown
/// fields refused), checked.
pub fn config_from_settings(settings: &toml::Table) -> anyhow::Result<NavConfig> {
    let cfg: NavConfig = toml::Value::Table(settings.clone())
        .try_into()
        .context("reading [agents.navigation]")?;
    cfg.check()
        .map_err(|e| anyhow::anyhow!("[agents.navigation]: {e}"))?;
    Ok(cfg)
}

/// Runs navigation for robot `robot` on `site` until `stop`.
pub async fn run_agent(
    robot: &str,
    site: Arc<Site>,
    cfg: NavConfig,
    session: umr_bus::Session,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    if !umr_msgs::keys::valid_id(robot) {
        anyhow::bail!("robot id {robot:?} is not a valid key chunk");
    }
    cfg.check()
        .map_err(|e| anyhow::anyhow!("navigation config: {e}"))?;
    let core = NavCore::new(robot, site, cfg);
    umr_agent::runtime::run(
        core,
        session,
        umr_agent::runtime::ClockMode::FollowSim,
        stop,
    )
    .await
}

/// Runs navigation for robot `robot` as the system config says: the config's map, the
/// settings of `[agents.navigation]`.
pub async fn run_from_config(
    system: &umr_config::SystemConfig,
    robot: &str,
    session: umr_bus::Session,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    if system.robot(robot).is_none() {
        anyhow::bail!("robot `{robot}` is not in {}", system.source.display());
    }
    let cfg = config_from_settings(&system.agent("navigation").settings)?;
    let map = system.map_path();
    let building =
        umr_map::load(&map).with_context(|| format!("loading the map {}", map.display()))?;
    let site = Arc::new(Site::build(building, &crate::site::driving_planner(), &cfg));
    run_agent(robot, site, cfg, session, stop).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_are_read_and_checked() {
        let t: toml::Table =
            toml::from_str("sensor = \"laser\"\n[blocked]\ngive_up_s = 5.0").unwrap();
        let c = config_from_settings(&t).unwrap();
        assert_eq!(c.blocked.give_up_s, 5.0);
        let bad: toml::Table = toml::from_str("[blocked]\ngive_up_s = -1.0").unwrap();
        let e = config_from_settings(&bad).unwrap_err().to_string();
        assert!(e.contains("blocked.give_up_s"), "{e}");
        let unknown: toml::Table = toml::from_str("speed = 1.0").unwrap();
        assert!(config_from_settings(&unknown).is_err());
    }
}
