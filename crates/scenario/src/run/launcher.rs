//! The launcher of a run's system: `umr launch` as a child process that dies with us, up once
//! it has written its status, stopped as a user would (SIGTERM, then a kill).

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};

/// `umr launch` on the run's config.
pub(super) struct Launcher {
    pub(super) child: tokio::process::Child,
    /// Where its output (and that of every process it starts) goes.
    log_path: PathBuf,
}

/// How long the system may take to come up.
const UP_TIMEOUT: Duration = Duration::from_secs(300);

impl Launcher {
    /// Starts `umr launch CONFIG`, its output into `log_path`.
    pub(super) fn start(umr: &Path, config: &Path, log_path: PathBuf) -> anyhow::Result<Launcher> {
        let log = std::fs::File::create(&log_path)?;
        let mut cmd = tokio::process::Command::new(umr);
        cmd.arg("launch")
            .arg(config)
            .args(["--up-timeout", "120"])
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .kill_on_drop(true);
        // The launcher (and through it every agent) goes when we go.
        umr_launch::child::dies_with_parent(cmd.as_std_mut());
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start {}", umr.display()))?;
        Ok(Launcher { child, log_path })
    }

    /// Waits until the system is up: once the launcher has written its status into `data`
    /// (after every process came up). Stops it if it does not come up in time.
    pub(super) async fn until_up(mut self, data: &Path) -> anyhow::Result<Launcher> {
        let up_deadline = Instant::now() + UP_TIMEOUT;
        loop {
            if let Some(status) = self.child.try_wait()? {
                bail!(
                    "the launcher exited ({status}) before the system was up; its log ends:\n{}",
                    self.log_tail()
                );
            }
            if data.join("launch.json").exists() {
                return Ok(self);
            }
            if Instant::now() > up_deadline {
                let log_path = self.log_path.clone();
                self.stop().await;
                bail!(
                    "the system did not come up within 5 minutes; the launcher's log ends:\n{}",
                    tail(&log_path, 20)
                );
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }

    /// The last lines of its log, for an error.
    pub(super) fn log_tail(&self) -> String {
        tail(&self.log_path, 20)
    }

    pub(super) async fn stop(mut self) {
        if let Some(pid) = self.child.id() {
            // SAFETY: kill(2) on our own child.
            unsafe {
                libc::kill(pid as i32, libc::SIGTERM);
            }
        }
        if tokio::time::timeout(Duration::from_secs(30), self.child.wait())
            .await
            .is_err()
        {
            let _ = self.child.kill().await;
        }
    }
}

/// The last `lines` lines of a file.
fn tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let v: Vec<&str> = text.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}
