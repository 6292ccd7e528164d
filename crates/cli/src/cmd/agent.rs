//! `umr agent NAME --config FILE [--instance ROBOT]`: runs one agent as this process. The
//! launcher starts every agent this way; a real robot runs only the robot-side ones.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use umr_config::{AgentScope, Overrides, SystemConfig, AGENTS};

/// Command-line overrides of the config, shared by `launch` and `agent`.
#[derive(Args, Debug, Clone, Default)]
pub struct OverrideArgs {
    /// Keep the KBase and logs here instead of the config's data folder.
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// Serve the web UI here (host:port).
    #[arg(long)]
    pub web: Option<String>,
    /// The bus router's address (host:port).
    #[arg(long)]
    pub bus: Option<String>,
    /// Simulated seconds per wall second (0 = as fast as possible).
    #[arg(long)]
    pub rtf: Option<f64>,
}

impl OverrideArgs {
    pub fn overrides(&self) -> Overrides {
        Overrides {
            data_dir: self.data_dir.clone(),
            web: self.web.clone(),
            bus: self.bus.clone(),
            rtf: self.rtf,
        }
    }
}

/// The default config, next to the repository's maps.
pub const DEFAULT_CONFIG: &str = "config/default.toml";

#[derive(Args, Debug)]
pub struct AgentArgs {
    /// The agent: kbase, sim, scheduling, executing-manager, navigation, onboard-ui,
    /// behavior-planner, robot-manager, interface.
    pub name: String,
    /// The system config.
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// The robot, for robot-side agents.
    #[arg(long)]
    pub instance: Option<String>,
    #[command(flatten)]
    pub overrides: OverrideArgs,
}

/// Loads a config and applies the command line's overrides.
pub fn load_config(path: &std::path::Path, o: &OverrideArgs) -> anyhow::Result<SystemConfig> {
    let mut cfg = SystemConfig::load(path)?;
    o.overrides().apply(&mut cfg)?;
    Ok(cfg)
}

pub async fn run(args: AgentArgs) -> anyhow::Result<ExitCode> {
    let cfg = load_config(&args.config, &args.overrides)?;
    let Some((_, scope)) = AGENTS.iter().find(|(n, _)| *n == args.name) else {
        let known: Vec<_> = AGENTS.iter().map(|(n, _)| *n).collect();
        anyhow::bail!(
            "unknown agent {:?} (known: {})",
            args.name,
            known.join(", ")
        );
    };
    let robot = match (scope, &args.instance) {
        (AgentScope::Robot, Some(r)) => {
            anyhow::ensure!(
                cfg.robot(r).is_some(),
                "robot {r:?} is not in {}",
                cfg.source.display()
            );
            r.clone()
        }
        (AgentScope::Robot, None) => {
            anyhow::bail!("{} runs per robot: pass --instance ROBOT", args.name)
        }
        (_, _) => "main".to_string(),
    };
    let bus_cfg =
        umr_bus::Config::connect(cfg.bus.endpoint()).name(format!("{}/{}", args.name, robot));
    let session = umr_bus::open(bus_cfg)
        .await
        .with_context(|| format!("{}: cannot reach the bus", args.name))?;
    let stop = umr_runtime::shutdown_signal();
    umr_system::run_agent(&cfg, &args.name, &robot, session, stop).await?;
    Ok(ExitCode::SUCCESS)
}
