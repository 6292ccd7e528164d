//! `umr status`: what the launcher of a data folder runs (from its status file), and which
//! agents the bus sees alive.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use umr_config::SystemConfig;

use crate::status::{LaunchStatus, STATUS_FILE};

/// Prints the launcher's processes and the agents alive on the bus. The bus asked is the one
/// the running launcher uses (it may have been given `--bus`) unless `bus_given` (this command
/// named one itself). Exits 0 when the launcher runs, 3 when none does.
pub async fn status(cfg: &SystemConfig, bus_given: bool) -> anyhow::Result<ExitCode> {
    let path = cfg.data_dir().join(STATUS_FILE);
    let mut bus = cfg.bus.endpoint();
    let launcher_alive = match std::fs::read(&path) {
        Ok(bytes) => {
            let st: LaunchStatus = serde_json::from_slice(&bytes)
                .with_context(|| format!("{} is not a launch status file", path.display()))?;
            let alive = print_launcher(&st);
            if alive && !bus_given {
                bus = st.bus.clone();
            }
            alive
        }
        Err(_) => {
            println!(
                "no launcher has run with the data folder {}",
                cfg.data_dir().display()
            );
            false
        }
    };
    print_alive(&bus).await?;
    Ok(if launcher_alive {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

/// Prints the launcher's line and its table of processes; whether the launcher still runs.
fn print_launcher(st: &LaunchStatus) -> bool {
    let alive = process_exists(st.launcher_pid);
    println!(
        "launcher pid {} ({}), web http://{}/, bus {}",
        st.launcher_pid,
        if alive { "running" } else { "not running" },
        st.web,
        st.bus
    );
    if !st.onboard.is_empty() {
        println!("onboard screens: {}", st.onboard.join(", "));
    }
    println!(
        "{:<28} {:>8}  {:<24} {:>8}",
        "process", "pid", "state", "restarts"
    );
    for p in &st.processes {
        println!(
            "{:<28} {:>8}  {:<24} {:>8}",
            p.label,
            p.pid.map(|p| p.to_string()).unwrap_or_else(|| "-".into()),
            p.state,
            p.restarts
        );
    }
    alive
}

fn process_exists(pid: u32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    unsafe { libc::kill(pid as i32, 0) == 0 }
}

/// Prints the liveliness tokens the bus at `bus` holds, or that it does not answer.
async fn print_alive(bus: &str) -> anyhow::Result<()> {
    let s = match umr_bus::open(umr_bus::Config::connect(bus.to_string()).name("status")).await {
        Ok(s) => s,
        Err(e) => {
            println!("\nthe bus at {bus} does not answer: {e}");
            return Ok(());
        }
    };
    let replies = s
        .liveliness()
        .get(umr_msgs::keys::ALL_ALIVE)
        .timeout(Duration::from_secs(1))
        .await?;
    let mut alive = Vec::new();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(sample) = r.result() {
            alive.push(sample.key_expr().as_str().to_string());
        }
    }
    alive.sort();
    println!("\nalive on the bus at {bus}:");
    for a in &alive {
        println!("  {a}");
    }
    Ok(())
}
