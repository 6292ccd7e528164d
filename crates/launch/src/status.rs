//! What the launcher tells about its processes: the table on its console once everything is
//! up, and `DATA_DIR/launch.json`, rewritten on every change, which `umr status` reads.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::processes::Processes;
use crate::spawn::log_path;
use crate::supervisor::{State, Supervisor};

/// The status file's name in the data folder.
pub const STATUS_FILE: &str = "launch.json";

/// What the launcher writes to `DATA_DIR/launch.json` for `umr status`.
#[derive(Debug, Serialize, Deserialize)]
pub struct LaunchStatus {
    pub launcher_pid: u32,
    pub web: String,
    pub bus: String,
    /// Each robot's onboard screen: `ROBOT http://HOST:PORT/`.
    #[serde(default)]
    pub onboard: Vec<String>,
    pub processes: Vec<ProcessStatus>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct ProcessStatus {
    pub label: String,
    pub pid: Option<u32>,
    pub state: String,
    pub restarts: usize,
    pub log: PathBuf,
}

/// A state as the user reads it.
pub fn state_name(s: &State) -> String {
    match s {
        State::Pending => "pending".into(),
        State::Starting { .. } => "starting".into(),
        State::Up { .. } => "up".into(),
        State::Backoff { last_exit, .. } => format!("restarting ({last_exit})"),
        State::Exited { exit, gave_up } => {
            if *gave_up {
                format!("failed ({exit}), gave up")
            } else {
                format!("exited ({exit})")
            }
        }
        State::Stopping { .. } => "stopping".into(),
    }
}

/// The processes as they are now, with the system's addresses (web, bus, onboard screens).
pub fn snapshot(
    sup: &Supervisor,
    procs: &Processes,
    logs: &Path,
    web: &str,
    bus: &str,
    onboard: Vec<String>,
) -> LaunchStatus {
    LaunchStatus {
        launcher_pid: std::process::id(),
        web: web.to_string(),
        bus: bus.to_string(),
        onboard,
        processes: (0..sup.len())
            .map(|i| ProcessStatus {
                label: sup.spec(i).label(),
                pid: procs.pid(i),
                state: state_name(sup.state(i)),
                restarts: sup.restarts(i),
                log: log_path(logs, sup.spec(i)),
            })
            .collect(),
    }
}

/// Writes the status file, whole or not at all (a reader never sees it half written); a
/// failure only costs `umr status` its answer, so it is ignored.
pub fn write(path: &Path, status: &LaunchStatus) {
    let tmp = path.with_extension("json.tmp");
    let bytes = serde_json::to_vec_pretty(status).unwrap_or_default();
    if std::fs::write(&tmp, bytes).is_ok() {
        let _ = std::fs::rename(&tmp, path);
    }
}

/// The launcher's table of processes: label, pid, state and log file.
pub fn table(sup: &Supervisor, procs: &Processes, logs: &Path) -> String {
    let mut text = format!("{:<28} {:>8}  {:<12} log\n", "process", "pid", "state");
    for i in 0..sup.len() {
        let pid = procs
            .pid(i)
            .map(|p| p.to_string())
            .unwrap_or_else(|| "-".into());
        text += &format!(
            "{:<28} {:>8}  {:<12} {}\n",
            sup.spec(i).label(),
            pid,
            state_name(sup.state(i)),
            log_path(logs, sup.spec(i)).display()
        );
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::supervisor::{ChildSpec, Exit, Limits};
    use std::time::Duration;

    #[test]
    fn the_table_has_a_row_per_process_with_its_log() {
        let spec = ChildSpec {
            agent: "navigation".into(),
            instance: "cobot1".into(),
            restart: umr_config::RestartPolicy::OnFailure,
        };
        let mut sup = Supervisor::new(vec![spec], Limits::default());
        sup.start(0, Duration::ZERO);
        sup.alive(0, Duration::ZERO);
        let procs = Processes::new(1).0;
        let text = table(&sup, &procs, Path::new("/logs"));
        let rows: Vec<Vec<&str>> = text
            .lines()
            .map(|l| l.split_whitespace().collect())
            .collect();
        assert_eq!(rows[0], ["process", "pid", "state", "log"]);
        assert_eq!(
            rows[1],
            [
                "navigation/cobot1",
                "-",
                "up",
                "/logs/navigation-cobot1.log"
            ]
        );
    }

    #[test]
    fn states_read_as_words() {
        let gave_up = State::Exited {
            exit: Exit::Signal(9),
            gave_up: true,
        };
        assert_eq!(state_name(&gave_up), "failed (signal 9), gave up");
        let backoff = State::Backoff {
            at: Duration::ZERO,
            last_exit: Exit::Code(2),
        };
        assert_eq!(state_name(&backoff), "restarting (exit code 2)");
    }
}
