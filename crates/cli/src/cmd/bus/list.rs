//! `umr bus list` (keys the router has seen) and `umr bus alive` (liveliness tokens).
//!
//! On Zenoh, whose routers keep no per-key statistics, `list` listens to `**` for
//! `--window-s` seconds and reports what it heard, with the subscriber counts of the router's
//! admin space; publishers are not known there (the JSON has the same shape, with empty
//! `publishers`).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context};
use clap::Args;
use serde_json::Value;

use super::ConnectArgs;

#[derive(Args)]
pub struct ListArgs {
    #[command(flatten)]
    connect: ConnectArgs,
    /// Print the router's JSON answer instead of a table.
    #[arg(long)]
    json: bool,
    /// Zenoh only: seconds to listen for traffic.
    #[arg(long, default_value_t = 1.0)]
    window_s: f64,
}

#[derive(Args)]
pub struct AliveArgs {
    #[command(flatten)]
    connect: ConnectArgs,
    /// Only tokens matching this key expression.
    #[arg(default_value = "**")]
    keyexpr: String,
}

pub async fn run_list(args: ListArgs) -> anyhow::Result<ExitCode> {
    let session = args.connect.open("umr bus list").await?;
    let keys = if session.is_zenoh() {
        zenoh_keys(&session, args.window_s).await?
    } else {
        let replies = session
            .get("@router/keys")
            .timeout(Duration::from_secs(5))
            .await?;
        let Ok(reply) = replies.recv_async().await else {
            bail!("the router did not answer `@router/keys`");
        };
        let sample = reply.result().map_err(|e| {
            anyhow::anyhow!("router error: {}", String::from_utf8_lossy(e.payload()))
        })?;
        serde_json::from_slice(sample.payload()).context("the router's key list is not JSON")?
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&keys)?);
        return Ok(ExitCode::SUCCESS);
    }
    let rows = keys.as_array().cloned().unwrap_or_default();
    println!(
        "{:<40} {:>9} {:>10} {:>10} {:>5}  PUBLISHERS",
        "KEY", "RATE_HZ", "MESSAGES", "LAST_SEEN", "SUBS"
    );
    for k in rows {
        let publishers: Vec<String> = k["publishers"]
            .as_array()
            .map(|p| {
                p.iter()
                    .map(|p| {
                        let name = p["name"].as_str().unwrap_or("?");
                        if p["connected"].as_bool() == Some(true) {
                            name.to_string()
                        } else {
                            format!("{name} (gone)")
                        }
                    })
                    .collect()
            })
            .unwrap_or_default();
        let last = k["last_seen_s_ago"]
            .as_f64()
            .map_or("-".to_string(), |s| format!("{s:.1}s ago"));
        println!(
            "{:<40} {:>9.1} {:>10} {:>10} {:>5}  {}",
            k["key"].as_str().unwrap_or("?"),
            k["rate_hz"].as_f64().unwrap_or(0.0),
            k["messages"].as_u64().unwrap_or(0),
            last,
            k["subscribers"].as_u64().unwrap_or(0),
            publishers.join(", ")
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `@router/keys`' shape, from listening to `**` for `window_s` and the admin space.
async fn zenoh_keys(session: &umr_bus::Session, window_s: f64) -> anyhow::Result<Value> {
    anyhow::ensure!(
        window_s.is_finite() && window_s > 0.0,
        "--window-s must be a positive number of seconds"
    );
    // The subscriber counts first, before our own `**` joins them.
    let subs = umr_bus::admin::zenoh_subscriptions(session).await?;
    let sub = session.declare_subscriber("**").capacity(65_536).await?;
    let start = tokio::time::Instant::now();
    let window = Duration::from_secs_f64(window_s);
    // key -> (messages, bytes, last seen)
    let mut seen: std::collections::BTreeMap<String, (u64, u64, tokio::time::Instant)> =
        Default::default();
    while let Ok(Ok(s)) = tokio::time::timeout_at(start + window, sub.recv_async()).await {
        let e = seen
            .entry(s.key_expr().to_string())
            .or_insert((0, 0, start));
        e.0 += 1;
        e.1 += s.payload().len() as u64;
        e.2 = tokio::time::Instant::now();
    }
    drop(sub);
    let now = tokio::time::Instant::now();
    let rows: Vec<Value> = seen
        .into_iter()
        .map(|(key, (messages, bytes, last))| {
            let k = umr_bus::KeyExpr::new(&key).ok();
            let subscribers: u64 = subs
                .iter()
                .filter(|(s, _)| k.as_ref().is_some_and(|k| s.intersects(k)))
                .map(|(_, n)| n)
                .sum();
            serde_json::json!({
                "key": key,
                "publishers": [],
                "messages": messages,
                "bytes": bytes,
                "rate_hz": messages as f64 / window_s,
                "last_seen_s_ago": (now - last).as_secs_f64(),
                "subscribers": subscribers,
            })
        })
        .collect();
    Ok(Value::Array(rows))
}

pub async fn run_alive(args: AliveArgs) -> anyhow::Result<ExitCode> {
    let session = args.connect.open("umr bus alive").await?;
    let replies = session
        .liveliness()
        .get(args.keyexpr.as_str())
        .timeout(Duration::from_secs(5))
        .await?;
    let mut keys = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            keys.push(sample.key_expr().to_string());
        }
    }
    keys.sort();
    for k in &keys {
        println!("{k}");
    }
    if keys.is_empty() {
        eprintln!("no liveliness tokens match `{}`", args.keyexpr);
    }
    Ok(ExitCode::SUCCESS)
}
