//! An agent's core from the system config. Every check an agent makes of its settings and of
//! the map's places happens here, before the core exists, in process and as a process alike.

use std::sync::Arc;

use anyhow::Context as _;
use umr_agent::settings::parse;
use umr_agent::Core;
use umr_config::SystemConfig;
use umr_map::Building;

/// The agents that are pure cores, runnable in process, in start order for one robot: the
/// server's first, then each robot's.
pub const SERVER_CORES: [&str; 3] = ["kbase", "scheduling", "executing-manager"];
pub const ROBOT_CORES: [&str; 4] = [
    "robot-manager",
    "behavior-planner",
    "navigation",
    "onboard-ui",
];

/// The agents whose core is built on the map.
pub const ON_THE_MAP: [&str; 4] = [
    "scheduling",
    "executing-manager",
    "behavior-planner",
    "navigation",
];

/// The core of agent `name` (instance `instance`: a robot id, or `main`) as `cfg` describes it,
/// on the map `building` (loaded once by the caller; see [`ON_THE_MAP`]).
pub fn build_core(
    cfg: &SystemConfig,
    building: &Building,
    name: &str,
    instance: &str,
) -> anyhow::Result<Box<dyn Core>> {
    Ok(match name {
        "kbase" => Box::new(kbase(cfg)?),
        "scheduling" => Box::new(scheduling(cfg, building)?),
        "executing-manager" => Box::new(executing_manager(cfg, building)?),
        "robot-manager" => Box::new(robot_manager(cfg, instance)?),
        "behavior-planner" => Box::new(behavior_planner(cfg, building, instance)?),
        "navigation" => Box::new(navigation(cfg, building, instance)?),
        "onboard-ui" => Box::new(umr_onboard_ui::OnboardUi::new(robot(cfg, instance)?)),
        other => anyhow::bail!("agent {other} is not a core: it runs only as its own process"),
    })
}

/// The config's map, loaded.
pub fn load_map(cfg: &SystemConfig) -> anyhow::Result<Building> {
    let path = cfg.map_path();
    umr_map::load(&path).with_context(|| format!("loading the map {}", path.display()))
}

/// `instance` as a robot of `cfg`.
fn robot<'a>(cfg: &SystemConfig, instance: &'a str) -> anyhow::Result<&'a str> {
    anyhow::ensure!(
        cfg.robot(instance).is_some(),
        "robot `{instance}` is not in {}",
        cfg.source.display()
    );
    Ok(instance)
}

pub fn kbase(cfg: &SystemConfig) -> anyhow::Result<umr_kbase::KbaseAgent> {
    let ac = umr_kbase::AgentConfig::from_system(cfg).map_err(anyhow::Error::msg)?;
    umr_kbase::agent::agent_from_config(&ac)
}

pub fn scheduling(
    cfg: &SystemConfig,
    building: &Building,
) -> anyhow::Result<umr_scheduling::SchedulingCore> {
    let travel = umr_travel::TravelTable::of_building(building)?;
    let robots: Vec<umr_scheduling::RobotSetup> = cfg
        .robots
        .iter()
        .map(|r| umr_scheduling::RobotSetup {
            id: r.id.clone(),
            dock: r.dock.clone(),
        })
        .collect();
    umr_scheduling::build_core(&cfg.agent("scheduling").settings, travel, &robots)
}

pub fn executing_manager(
    cfg: &SystemConfig,
    building: &Building,
) -> anyhow::Result<umr_executing_manager::ExecutingCore> {
    let travel = umr_travel::TravelTable::of_building(building)?;
    let robots: Vec<String> = cfg.robots.iter().map(|r| r.id.clone()).collect();
    let table = &cfg.agent("executing-manager").settings;
    umr_executing_manager::build_core(table, travel, &robots)
}

pub fn robot_manager(
    cfg: &SystemConfig,
    instance: &str,
) -> anyhow::Result<umr_robot_manager::RobotManager> {
    let robot = robot(cfg, instance)?;
    let table = &cfg.agent("robot-manager").settings;
    let mc: umr_robot_manager::ManagerConfig = parse("robot-manager", table, &[("robot", robot)])?;
    Ok(umr_robot_manager::RobotManager::new(mc))
}

pub fn behavior_planner(
    cfg: &SystemConfig,
    building: &Building,
    instance: &str,
) -> anyhow::Result<umr_behavior_planner::BehaviorPlanner> {
    let rc = cfg
        .robot(instance)
        .ok_or_else(|| anyhow::anyhow!("robot `{instance}` is not in {}", cfg.source.display()))?;
    let table = &cfg.agent("behavior-planner").settings;
    let pc: umr_behavior_planner::PlannerConfig = parse(
        "behavior-planner",
        table,
        &[("robot", instance), ("home", &rc.dock)],
    )?;
    let site = umr_behavior_planner::Site::from_building(building);
    umr_behavior_planner::build_core(pc, site)
}

pub fn navigation(
    cfg: &SystemConfig,
    building: &Building,
    instance: &str,
) -> anyhow::Result<umr_navigation::NavCore> {
    let robot = robot(cfg, instance)?;
    let nc: umr_navigation::NavConfig =
        parse("navigation", &cfg.agent("navigation").settings, &[])?;
    let planner = umr_navigation::site::driving_planner();
    let site = Arc::new(umr_navigation::Site::build(building.clone(), &planner, &nc));
    Ok(umr_navigation::NavCore::new(robot, site, nc))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default system, its data (the KBase's file) in `dir`.
    fn default_system(dir: &std::path::Path) -> SystemConfig {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/default.toml");
        let mut cfg = SystemConfig::load(&path).unwrap();
        let o = umr_config::Overrides {
            data_dir: Some(dir.to_path_buf()),
            ..Default::default()
        };
        o.apply(&mut cfg).unwrap();
        cfg
    }

    #[test]
    fn every_core_of_the_default_system_is_built_under_its_name() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = default_system(dir.path());
        let building = load_map(&cfg).unwrap();
        let server = SERVER_CORES.iter().map(|a| (*a, "main"));
        let robot = ROBOT_CORES.iter().map(|a| (*a, "cobot2"));
        for (agent, instance) in server.chain(robot) {
            let core = build_core(&cfg, &building, agent, instance)
                .unwrap_or_else(|e| panic!("{agent}/{instance}: {e:#}"));
            assert_eq!(core.name(), (agent, instance));
        }
    }

    #[test]
    fn bad_settings_an_unknown_robot_and_a_process_only_agent_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut cfg = default_system(dir.path());
        let building = Building::default();
        let mut nav = cfg.agent("navigation");
        nav.settings.insert("speed".into(), toml::Value::Float(1.0));
        cfg.agents.insert("navigation".into(), nav);
        let refused =
            |agent: &str, instance: &str| match build_core(&cfg, &building, agent, instance) {
                Ok(_) => panic!("{agent}/{instance} was built"),
                Err(e) => format!("{e:#}"),
            };
        let e = refused("robot-manager", "cobot9");
        assert!(e.contains("robot `cobot9` is not in"), "{e}");
        let e = refused("sim", "main");
        assert!(e.contains("runs only as its own process"), "{e}");
        let building = load_map(&cfg).unwrap();
        let e = match build_core(&cfg, &building, "navigation", "cobot1") {
            Ok(_) => panic!("built with an unknown setting"),
            Err(e) => e.to_string(),
        };
        assert!(
            e.starts_with("[agents.navigation]: ") && e.contains("speed"),
            "{e}"
        );
    }
}
