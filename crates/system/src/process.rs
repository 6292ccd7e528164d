//! An agent run as this process: `umr agent NAME` (the launcher starts every agent this way,
//! and a real robot would run only the robot-side ones).

use std::future::Future;

use umr_config::SystemConfig;
use umr_runtime::ClockMode;

/// Runs agent `name` (instance `instance`: a robot id, or `main`) of `cfg` on `session` until
/// `stop`.
pub async fn run_agent(
    cfg: &SystemConfig,
    name: &str,
    instance: &str,
    session: umr_bus::Session,
    stop: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    match name {
        "kbase" => {
            let ac = umr_kbase::AgentConfig::from_system(cfg).map_err(anyhow::Error::msg)?;
            umr_kbase::agent::run_agent_on(ac, session, stop).await
        }
        "sim" => {
            let agent = umr_sim::from_system(cfg, umr_runtime::wall_now())?;
            umr_sim::run_agent(agent, session, stop).await
        }
        "onboard-ui" => {
            let c = umr_onboard_ui::runtime::OnboardUiConfig::from_system(cfg, instance)?;
            umr_onboard_ui::runtime::run_agent(c, session, stop).await
        }
        "interface" => {
            let c = umr_interface::agent::InterfaceConfig::from_system(cfg)?;
            umr_interface::agent::run_agent(c, session, stop).await
        }
        _ => {
            // Only the agents on the map pay for loading it.
            let building = if crate::cores::ON_THE_MAP.contains(&name) {
                crate::cores::load_map(cfg)?
            } else {
                umr_map::Building::default()
            };
            let core = crate::build_core(cfg, &building, name, instance)?;
            umr_runtime::run(core, session, ClockMode::FollowSim, stop).await
        }
    }
}

#[cfg(test)]
mod tests {
    use umr_config::{AgentScope, AGENTS};

    /// Every agent the config knows is either a core or one of the agents with a runtime of
    /// their own here, with the scope the config gives it.
    #[test]
    fn every_configured_agent_is_registered() {
        use crate::cores::{ROBOT_CORES, SERVER_CORES};
        for (name, scope) in AGENTS {
            let own_runtime = ["sim", "interface"].contains(name);
            let core_scope = if SERVER_CORES.contains(name) {
                Some(AgentScope::Server)
            } else if ROBOT_CORES.contains(name) {
                Some(AgentScope::Robot)
            } else {
                None
            };
            assert!(
                own_runtime || core_scope.is_some(),
                "agent {name} of umr_config::AGENTS is not registered"
            );
            if let Some(s) = core_scope {
                assert_eq!(s, *scope, "agent {name}");
            }
        }
    }
}
