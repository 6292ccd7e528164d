//! `umr bus router`: runs the router until Ctrl-C.

use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Args;
use umr_bus::{Router, RouterConfig};

#[derive(Args)]
pub struct RouterArgs {
    /// Address to listen on (port 0 picks a free port; the chosen address is printed).
    #[arg(long, default_value = umr_bus::DEFAULT_ROUTER)]
    listen: String,
    /// Largest frame accepted, in bytes.
    #[arg(long, default_value_t = umr_bus::frame::DEFAULT_MAX_FRAME)]
    max_frame: usize,
    /// Outgoing frames queued per session before the publisher's congestion policy applies.
    #[arg(long, default_value_t = 8192)]
    queue: usize,
    /// Seconds a blocking publisher waits on a full session before that session is dropped.
    #[arg(long, default_value_t = 5.0)]
    block_timeout_s: f64,
}

pub async fn run(args: RouterArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.block_timeout_s.is_finite() && args.block_timeout_s > 0.0,
        "--block-timeout-s must be a positive number of seconds"
    );
    let config = RouterConfig {
        max_frame: args.max_frame,
        queue_capacity: args.queue.max(1),
        block_timeout: Duration::from_secs_f64(args.block_timeout_s),
        ..RouterConfig::default()
    };
    let router = Router::bind(&args.listen, config)
        .await
        .context("the bus router cannot start")?;
    let addr = router.local_addr()?;
    // Scripts and tests read this line to learn the port.
    println!("listening on {addr}");
    std::io::stdout().flush()?;
    tracing::info!("bus router listening on {addr}");
    tokio::select! {
        r = router.run() => r.context("the bus router stopped")?,
        _ = super::ctrl_c() => tracing::info!("bus router stopping (Ctrl-C)"),
    }
    Ok(ExitCode::SUCCESS)
}
