//! `umr launch [CONFIG]`: the bus router and every agent, each as its own OS process, supervised
//! (restart policy per agent with back-off and a cap), each writing its log to its own file.
//! Ctrl-C (or SIGTERM) stops them all: each is asked to stop, then killed after a grace period.
//! A child whose launcher dies gets SIGTERM from the kernel (no orphans).
//!
//! `umr status [CONFIG]`: what the launcher of that config's data folder runs.
//!
//! The launcher is [`umr_launch`]; this module only reads the command line.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use umr_launch::ports::OnboardPorts;

use super::agent::{load_config, OverrideArgs, DEFAULT_CONFIG};

#[derive(Args, Debug)]
pub struct LaunchArgs {
    /// The system config.
    #[arg(default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    #[command(flatten)]
    pub overrides: OverrideArgs,
    /// How long each process may take to come up, seconds.
    #[arg(long, default_value_t = 60.0)]
    pub up_timeout: f64,
    /// Serve the robots' onboard screens from this port on (robot i on PORT + i). By
    /// default the config's `web.onboard_base_port`, or free ports when `--web` is given.
    #[arg(long, value_name = "PORT", value_parser = clap::value_parser!(u16).range(1..))]
    pub onboard_base: Option<u16>,
}

#[derive(Args, Debug)]
pub struct StatusArgs {
    /// The system config (for its data folder and bus address).
    #[arg(default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    #[command(flatten)]
    pub overrides: OverrideArgs,
}

pub async fn run(args: LaunchArgs) -> anyhow::Result<ExitCode> {
    let opts = umr_launch::LaunchOptions {
        cfg: load_config(&args.config, &args.overrides)?,
        config: args.config,
        override_args: args.overrides.overrides().to_args(),
        up_timeout: Duration::from_secs_f64(args.up_timeout),
        onboard: OnboardPorts::of(args.onboard_base, args.overrides.web.is_some()),
    };
    umr_launch::run(opts, umr_runtime::shutdown_signal()).await
}

/// `umr status`: what the launcher of this config's data folder runs, and which agents the
/// bus sees alive.
pub async fn status(args: StatusArgs) -> anyhow::Result<ExitCode> {
    let cfg = load_config(&args.config, &args.overrides)?;
    umr_launch::inspect::status(&cfg, args.overrides.bus.is_some()).await
}
