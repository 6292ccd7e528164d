//! `umr scenario run FILE [--report OUT.json] [--out DIR] [--backend tcp|zenoh]`: run a
//! scenario against the whole system as separate processes; `umr scenario check FILE`: load and
//! check it only.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::{Args, Subcommand};

#[derive(Args, Debug)]
pub struct ScenarioArgs {
    #[command(subcommand)]
    pub command: ScenarioCommand,
}

#[derive(Subcommand, Debug)]
pub enum ScenarioCommand {
    /// Launch the system on free ports and a fresh data folder, drive the timeline, print the
    /// report; exits non-zero when an expectation fails.
    Run {
        /// The scenario file (see docs/scenarios.md).
        file: PathBuf,
        /// Also write the JSON report here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Where the run's config, data, logs, report and pictures go
        /// (default: scenario-runs/NAME).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override the scenario's real-time factor.
        #[arg(long)]
        rtf: Option<f64>,
        /// Give up after this many wall seconds.
        #[arg(long)]
        wall_timeout: Option<f64>,
        /// Run every agent core in this process under a virtual clock, deterministic by the
        /// scenario's seed, as fast as the machine allows: an in-memory bus, the interface's
        /// routes called without a socket, no OS processes.
        #[arg(long)]
        in_process: bool,
        /// The bus of a process run: `tcp` (our router) or `zenoh` (a Zenoh router in the
        /// launcher, every agent a Zenoh client of it; needs umr built with the `zenoh`
        /// feature). Default: the scenario config's `bus.backend`.
        #[arg(long, value_enum, conflicts_with = "in_process")]
        backend: Option<super::bus::Backend>,
    },
    /// Load and check a scenario (with its config and map) without running it.
    Check { file: PathBuf },
}

pub async fn run(args: ScenarioArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        ScenarioCommand::Check { file } => {
            let sc = umr_scenario::load(&file)?;
            println!(
                "{}: scenario {:?}: {} bookings, {} cancels, {} answer rules, {} sim events, {} \
                 process events, {} expectations; {} to {} at rtf {}",
                file.display(),
                sc.name,
                sc.bookings.len(),
                sc.cancels.len(),
                sc.answers.len(),
                sc.sim.len(),
                sc.processes.len(),
                sc.expects.len(),
                umr_interface::timefmt::format_rfc3339(sc.start),
                umr_interface::timefmt::format_rfc3339(sc.end),
                sc.rtf
            );
            Ok(ExitCode::SUCCESS)
        }
        ScenarioCommand::Run {
            file,
            report,
            out,
            rtf,
            wall_timeout,
            in_process,
            backend,
        } => {
            let backend = backend.map(|b| match b {
                super::bus::Backend::Tcp => umr_scenario::run::Backend::Tcp,
                super::bus::Backend::Zenoh => umr_scenario::run::Backend::Zenoh,
            });
            if let Some(b) = backend {
                b.check_built()?;
            }
            let sc = umr_scenario::load(&file)?;
            if let Some(r) = rtf {
                anyhow::ensure!(
                    r.is_finite() && r > 0.0 && r <= 1000.0,
                    "--rtf must be within (0, 1000], got {r}"
                );
            }
            let out = out.unwrap_or_else(|| PathBuf::from("scenario-runs").join(&sc.name));
            let rep = if in_process {
                let out = out.clone();
                tokio::task::spawn_blocking(move || umr_scenario::inprocess::run(sc, &out))
                    .await??
            } else {
                run_processes(sc, &out, rtf, wall_timeout, backend).await?
            };
            print!("{}", rep.text());
            println!("report and pictures in {}", out.display());
            if let Some(p) = report {
                std::fs::write(&p, serde_json::to_vec_pretty(&rep)?)
                    .with_context(|| format!("cannot write {}", p.display()))?;
            }
            Ok(if rep.passed {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
    }
}

async fn run_processes(
    sc: umr_scenario::Scenario,
    out: &std::path::Path,
    rtf: Option<f64>,
    wall_timeout: Option<f64>,
    backend: Option<umr_scenario::run::Backend>,
) -> anyhow::Result<umr_scenario::report::Report> {
    let opts = umr_scenario::run::RunOptions {
        umr: std::env::current_exe().context("cannot find the umr binary")?,
        out: out.to_path_buf(),
        rtf,
        wall_timeout: wall_timeout.map(Duration::from_secs_f64),
        backend,
    };
    umr_scenario::run::run(sc, opts).await
}
