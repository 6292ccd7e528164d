//! What every child process the system starts is given.

/// Makes the child that `cmd` starts exit when the process starting it dies (no orphans): on
/// Linux the kernel sends it SIGTERM then (`PR_SET_PDEATHSIG`); elsewhere this does nothing.
/// The kernel sends it when the *thread* that started the child ends: start children from a
/// thread that lives as long as the process (the main thread or an async runtime's worker,
/// not a blocking-pool thread, which ends when idle).
pub fn dies_with_parent(cmd: &mut std::process::Command) {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt as _;
        // SAFETY: the hook runs in the child between fork and exec and calls only prctl, which
        // is async-signal-safe, and reads errno.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = cmd;
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    /// Run as a parent by the test below: starts `sleep 30` (given the no-orphans hook when
    /// asked), prints its pid and exits.
    #[test]
    fn spawner() {
        let Some(hook) = std::env::var_os("UMR_SPAWNER") else {
            return;
        };
        let mut cmd = std::process::Command::new("sleep");
        cmd.arg("30")
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        if hook == "1" {
            dies_with_parent(&mut cmd);
        }
        // Deliberately not waited for: this process exits at once, leaving it an orphan.
        #[allow(clippy::zombie_processes)]
        let child = cmd.spawn().expect("sleep starts");
        println!("sleeper={}", child.id());
    }

    fn alive(pid: i32) -> bool {
        // A child that died and nobody reaped (PID 1 of a container may not) is a zombie.
        std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
            s.rsplit(')')
                .next()
                .is_some_and(|r| !r.trim_start().starts_with('Z'))
        })
    }

    /// Starts a parent that starts `sleep` and exits; waits up to `wait` for the sleep to go.
    fn orphan(hook: bool, wait: Duration) -> (i32, bool) {
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "child::tests::spawner", "--nocapture"])
            .env("UMR_SPAWNER", if hook { "1" } else { "0" })
            .output()
            .expect("the spawner runs");
        assert!(out.status.success(), "{out:?}");
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        let pid: i32 = text
            .split("sleeper=")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| panic!("no pid in {text:?}"));
        let deadline = Instant::now() + wait;
        while alive(pid) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        let survived = alive(pid);
        // SAFETY: signals a process this test started.
        unsafe { libc::kill(pid, libc::SIGKILL) };
        (pid, survived)
    }

    #[test]
    fn a_child_goes_when_its_parent_dies() {
        let (pid, survived) = orphan(true, Duration::from_secs(10));
        assert!(!survived, "sleep {pid} outlived its parent");
    }

    #[test]
    fn without_the_hook_a_child_outlives_its_parent() {
        // The control: what the hook prevents does happen without it.
        let deadline = Instant::now() + Duration::from_millis(300);
        let (pid, survived) = orphan(false, Duration::from_secs(1));
        assert!(
            Instant::now() > deadline || survived,
            "sleep {pid} was gone at once"
        );
        assert!(
            survived,
            "sleep {pid} went with its parent without the hook"
        );
    }
}
