//! `umr bus pub KEY JSON`: publishes once, or at a rate, optionally after subscribers appear.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context};
use clap::Args;
use umr_bus::{CongestionControl, KeyExpr, Session};

use super::ConnectArgs;

#[derive(Args)]
pub struct PubArgs {
    key: String,
    /// The payload; must be valid JSON.
    json: String,
    #[command(flatten)]
    connect: ConnectArgs,
    /// Publish repeatedly at this rate (Hz), until --count or Ctrl-C.
    #[arg(long)]
    rate: Option<f64>,
    /// Number of puts (default: 1, or unlimited with --rate).
    #[arg(long)]
    count: Option<u64>,
    /// Wait until the router knows at least this many matching subscribers.
    #[arg(long, default_value_t = 0)]
    wait_subscribers: u64,
    /// Give up waiting for subscribers after this many seconds.
    #[arg(long, default_value_t = 30.0)]
    wait_timeout_s: f64,
    /// Block instead of dropping when a subscriber's queue is full.
    #[arg(long)]
    block: bool,
}

pub async fn run(args: PubArgs) -> anyhow::Result<ExitCode> {
    let key = KeyExpr::autocanonize(&args.key)?;
    let payload: serde_json::Value = serde_json::from_str(&args.json)
        .with_context(|| format!("the payload for `{key}` is not valid JSON"))?;
    let payload = serde_json::to_vec(&payload)?;
    if let Some(r) = args.rate {
        if !(r.is_finite() && r > 0.0) {
            bail!("--rate must be a positive number of Hz, got {r}");
        }
    }
    let session = args.connect.open("umr bus pub").await?;
    if args.wait_subscribers > 0 {
        wait_for_subscribers(&session, &key, args.wait_subscribers, args.wait_timeout_s).await?;
    }
    let publisher = session
        .declare_publisher(&key)
        .congestion_control(if args.block {
            CongestionControl::Block
        } else {
            CongestionControl::Drop
        })
        .await?;
    let count = args
        .count
        .unwrap_or(if args.rate.is_some() { u64::MAX } else { 1 });
    let mut ticker = args
        .rate
        .map(|r| tokio::time::interval(Duration::from_secs_f64(1.0 / r)));
    let mut sent = 0u64;
    while sent < count {
        if let Some(t) = ticker.as_mut() {
            tokio::select! {
                _ = t.tick() => {}
                _ = super::ctrl_c() => break,
            }
        }
        publisher.put(&payload).await?;
        sent += 1;
    }
    session.close().await;
    eprintln!("published {sent} message(s) on {key}");
    Ok(ExitCode::SUCCESS)
}

/// Polls the bus's subscriber count for `key` (our router's `@router/subscribers`, or a Zenoh
/// router's admin space).
pub async fn wait_for_subscribers(
    session: &Session,
    key: &KeyExpr,
    want: u64,
    timeout_s: f64,
) -> anyhow::Result<()> {
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(timeout_s.max(0.0));
    loop {
        let last = umr_bus::admin::subscriber_count(session, key).await?;
        if last >= want {
            return Ok(());
        }
        if tokio::time::Instant::now() >= deadline {
            bail!("only {last} of {want} subscriber(s) on `{key}` after {timeout_s} s");
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}
