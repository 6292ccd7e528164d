//! `umr bus router`: runs the router until Ctrl-C — ours, or (`--backend zenoh`, with the
//! `zenoh` feature) a Zenoh session in router mode, as `zenohd` would.

use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Args;
use umr_bus::{Router, RouterConfig};

#[derive(Args)]
pub struct RouterArgs {
    /// Address to listen on (port 0 picks a free port; the chosen address is printed). Default
    /// 127.0.0.1:7450, or tcp/127.0.0.1:7447 for Zenoh.
    #[arg(long)]
    listen: Option<String>,
    /// Which router: ours (`tcp`) or Zenoh's (`zenoh`; needs the `zenoh` feature).
    #[arg(long, value_enum, default_value_t = super::Backend::Tcp)]
    backend: super::Backend,
    /// Zenoh only: other routers to connect to (`tcp/HOST:PORT`, repeatable).
    #[arg(long = "zenoh-connect")]
    zenoh_connect: Vec<String>,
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
    if args.backend == super::Backend::Zenoh {
        return run_zenoh(&args).await;
    }
    let listen = args
        .listen
        .clone()
        .unwrap_or_else(|| umr_bus::DEFAULT_ROUTER.to_string());
    let router = Router::bind(&listen, config)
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

#[cfg(feature = "zenoh")]
async fn run_zenoh(args: &RouterArgs) -> anyhow::Result<ExitCode> {
    let listen = match &args.listen {
        Some(l) if l.starts_with("tcp/") => l.clone(),
        Some(l) => format!("tcp/{l}"),
        None => format!("tcp/127.0.0.1:{}", umr_bus::endpoint::ZENOH_DEFAULT_PORT),
    };
    let router = umr_bus::ZenohRouter::start(&[listen], &args.zenoh_connect)
        .await
        .context("the Zenoh router cannot start")?;
    // Scripts and tests read this line to learn the endpoint.
    println!("listening on zenoh:{}", router.listeners().join(","));
    std::io::stdout().flush()?;
    tracing::info!("zenoh router {} listening", router.zid());
    super::ctrl_c().await;
    tracing::info!("zenoh router stopping (Ctrl-C)");
    router.close().await;
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "zenoh"))]
async fn run_zenoh(_args: &RouterArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!(
        "`--backend zenoh` needs the `zenoh` feature: build with `cargo build --release -p \
         umr-cli --features zenoh`"
    )
}
