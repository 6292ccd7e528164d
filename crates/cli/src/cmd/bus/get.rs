//! `umr bus get SELECTOR [JSON]`: prints every reply.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Args;

use super::{payload_json, ConnectArgs};

#[derive(Args)]
pub struct GetArgs {
    /// `keyexpr` or `keyexpr?parameters`.
    selector: String,
    /// A JSON payload for the query.
    json: Option<String>,
    #[command(flatten)]
    connect: ConnectArgs,
    /// Seconds to wait for replies.
    #[arg(long, default_value_t = 10.0)]
    timeout_s: f64,
}

pub async fn run(args: GetArgs) -> anyhow::Result<ExitCode> {
    let payload = match &args.json {
        Some(text) => {
            let v: serde_json::Value =
                serde_json::from_str(text).context("the query payload is not valid JSON")?;
            Some(serde_json::to_vec(&v)?)
        }
        None => None,
    };
    let session = args.connect.open("umr bus get").await?;
    let mut get = session
        .get(&args.selector)
        .timeout(Duration::from_secs_f64(args.timeout_s.max(0.001)));
    if let Some(p) = payload {
        get = get.payload(p);
    }
    let replies = get.await?;
    let (mut ok, mut errors) = (0, 0);
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => {
                ok += 1;
                println!(
                    "{}: {}",
                    sample.key_expr(),
                    serde_json::to_string_pretty(&payload_json(sample.payload()))?
                );
            }
            Err(e) => {
                errors += 1;
                println!(
                    "error: {}",
                    serde_json::to_string_pretty(&payload_json(e.payload()))?
                );
            }
        }
    }
    if ok + errors == 0 {
        eprintln!("no replies to `{}`", args.selector);
        return Ok(ExitCode::FAILURE);
    }
    Ok(if errors > 0 && ok == 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
