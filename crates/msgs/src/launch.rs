//! The launcher's control surface (`umr/launch/control`): stop, start or kill one supervised
//! process. Scenarios use it to kill agents mid-run and to take a robot down for good; an
//! operator can use it with `umr bus get`.

use serde::{Deserialize, Serialize};

use crate::Validate;

/// Body of a `get` on `umr/launch/control`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum LaunchCommand {
    /// Ask the process to stop (SIGTERM, then SIGKILL after the grace period) and keep it
    /// stopped.
    Stop { process: String },
    /// Start a stopped (or given-up) process again.
    Start { process: String },
    /// SIGKILL the process at once, as a crash would; its restart policy then applies.
    Kill { process: String },
    /// Every process with its pid, state and restart count.
    List,
}

impl Validate for LaunchCommand {
    fn validate(&self) -> Result<(), String> {
        match self {
            LaunchCommand::Stop { process }
            | LaunchCommand::Start { process }
            | LaunchCommand::Kill { process } => {
                if process.is_empty() || process.len() > 140 {
                    return Err("process must be a label such as `scheduling` or \
                                `navigation/cobot1`"
                        .into());
                }
                Ok(())
            }
            LaunchCommand::List => Ok(()),
        }
    }
}

/// One supervised process, as the launcher sees it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProcessInfo {
    pub label: String,
    pub pid: Option<u32>,
    pub state: String,
    pub restarts: u32,
}

/// Reply to a `umr/launch/control` get.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LaunchReply {
    pub ok: bool,
    /// What was done, or why not.
    pub detail: String,
    #[serde(default)]
    pub processes: Vec<ProcessInfo>,
}

impl Validate for LaunchReply {}
