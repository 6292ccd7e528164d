//! What the launcher starts: the processes of a system (our bus router, then every agent, one
//! per robot for the robot-side ones), and for each its command line, environment and log file.
//! Every process is the `umr` binary itself: `umr bus router` or `umr agent NAME`.

use std::path::{Path, PathBuf};
use std::process::Stdio;

use anyhow::Context;
use tokio::process::{Child, Command};
use umr_config::{AgentScope, RestartPolicy, SystemConfig, AGENTS};

use crate::supervisor::ChildSpec;

/// The processes of a system: our TCP router first (none on the Zenoh backend: its router
/// runs inside the launcher), then the agents in start order.
pub fn children(cfg: &SystemConfig) -> Vec<ChildSpec> {
    let mut specs = Vec::new();
    if !cfg.bus.is_zenoh() {
        specs.push(ChildSpec {
            agent: "router".into(),
            instance: "main".into(),
            restart: RestartPolicy::Always,
        });
    }
    for (name, scope) in AGENTS {
        let a = cfg.agent(name);
        if a.disabled {
            continue;
        }
        let instances: Vec<String> = match scope {
            AgentScope::Robot => cfg.robots.iter().map(|r| r.id.clone()).collect(),
            _ => vec!["main".into()],
        };
        for instance in instances {
            specs.push(ChildSpec {
                agent: name.to_string(),
                instance,
                restart: a.restart,
            });
        }
    }
    specs
}

/// Where process `spec` writes its log: `LOGS/AGENT.log`, or `LOGS/AGENT-ROBOT.log`.
pub fn log_path(logs: &Path, spec: &ChildSpec) -> PathBuf {
    let name = if spec.instance == "main" {
        spec.agent.clone()
    } else {
        format!("{}-{}", spec.agent, spec.instance)
    };
    logs.join(format!("{name}.log"))
}

/// How every process of one launch is started.
#[derive(Debug, Clone)]
pub struct Spawner {
    /// The `umr` binary.
    pub exe: PathBuf,
    /// The config file as the launcher was given it.
    pub config: PathBuf,
    /// The launcher's command-line overrides, passed on to every agent.
    pub override_args: Vec<String>,
    /// Set on every process (`UMR_BUS`, and the ports the launcher chose).
    pub env: Vec<(String, String)>,
    /// Our router's listening address (`bus.address`).
    pub bus_address: String,
    /// The folder of the log files.
    pub logs: PathBuf,
}

impl Spawner {
    /// The command line and environment of process `spec` (no log file yet).
    pub fn command(&self, spec: &ChildSpec) -> Command {
        let mut cmd = Command::new(&self.exe);
        if spec.agent == "router" {
            cmd.args(["bus", "router", "--listen", &self.bus_address]);
        } else {
            cmd.arg("agent")
                .arg(&spec.agent)
                .arg("--config")
                .arg(&self.config);
            if spec.instance != "main" {
                cmd.args(["--instance", &spec.instance]);
            }
            cmd.args(&self.override_args);
        }
        cmd.envs(self.env.iter().map(|(k, v)| (k, v)));
        cmd
    }

    /// Starts process `spec` with its output appended to its log file; it goes when the
    /// launcher goes.
    pub fn spawn(&self, spec: &ChildSpec) -> anyhow::Result<Child> {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log_path(&self.logs, spec))
            .with_context(|| format!("cannot open the log of {}", spec.label()))?;
        let mut cmd = self.command(spec);
        cmd.stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .kill_on_drop(true);
        // No orphans: the child goes when we go.
        crate::child::dies_with_parent(cmd.as_std_mut());
        cmd.spawn()
            .with_context(|| format!("cannot start {}", spec.label()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(agent: &str, instance: &str) -> ChildSpec {
        ChildSpec {
            agent: agent.into(),
            instance: instance.into(),
            restart: RestartPolicy::OnFailure,
        }
    }

    fn spawner() -> Spawner {
        Spawner {
            exe: "/bin/umr".into(),
            config: "sys.toml".into(),
            override_args: vec!["--rtf".into(), "5".into()],
            env: vec![("UMR_BUS".into(), "127.0.0.1:7450".into())],
            bus_address: "127.0.0.1:7450".into(),
            logs: "/logs".into(),
        }
    }

    fn args(cmd: &Command) -> Vec<String> {
        cmd.as_std()
            .get_args()
            .map(|a| a.to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn a_robot_agent_gets_its_instance_and_the_overrides() {
        let cmd = spawner().command(&spec("navigation", "cobot1"));
        assert_eq!(
            args(&cmd),
            [
                "agent",
                "navigation",
                "--config",
                "sys.toml",
                "--instance",
                "cobot1",
                "--rtf",
                "5"
            ]
        );
        let env: Vec<_> = cmd.as_std().get_envs().collect();
        assert_eq!(
            env,
            [(
                std::ffi::OsStr::new("UMR_BUS"),
                Some(std::ffi::OsStr::new("127.0.0.1:7450"))
            )]
        );
    }

    #[test]
    fn the_router_listens_on_the_bus_address() {
        let cmd = spawner().command(&spec("router", "main"));
        assert_eq!(args(&cmd), ["bus", "router", "--listen", "127.0.0.1:7450"]);
    }

    #[test]
    fn log_files_are_named_by_agent_and_robot() {
        let logs = Path::new("/logs");
        assert_eq!(
            log_path(logs, &spec("kbase", "main")),
            Path::new("/logs/kbase.log")
        );
        assert_eq!(
            log_path(logs, &spec("onboard-ui", "cobot2")),
            Path::new("/logs/onboard-ui-cobot2.log")
        );
    }
}
