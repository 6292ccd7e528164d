//! `umr bus list` (keys the router has seen) and `umr bus alive` (liveliness tokens).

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
    let replies = session
        .get("@router/keys")
        .timeout(Duration::from_secs(5))
        .await?;
    let Ok(reply) = replies.recv_async().await else {
        bail!("the router did not answer `@router/keys`");
    };
    let sample = reply
        .result()
        .map_err(|e| anyhow::anyhow!("router error: {}", String::from_utf8_lossy(e.payload())))?;
    let keys: Value =
        serde_json::from_slice(sample.payload()).context("the router's key list is not JSON")?;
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
