//! `umr bus echo KEYEXPR`: prints every sample, pretty or one JSON line each.

use std::io::Write;
use std::process::ExitCode;

use clap::Args;
use serde_json::json;
use umr_bus::SampleKind;

use super::{format_utc, payload_json, ConnectArgs};

#[derive(Args)]
pub struct EchoArgs {
    keyexpr: String,
    #[command(flatten)]
    connect: ConnectArgs,
    /// One JSON object per line: {"key","kind","timestamp_ns","time","payload"}.
    #[arg(long)]
    jsonl: bool,
    /// Exit after this many samples.
    #[arg(long)]
    count: Option<u64>,
}

pub async fn run(args: EchoArgs) -> anyhow::Result<ExitCode> {
    let session = args.connect.open("umr bus echo").await?;
    let sub = session
        .declare_subscriber(args.keyexpr.as_str())
        .capacity(65_536)
        .await?;
    let mut seen = 0u64;
    let stdout = std::io::stdout();
    while args.count.is_none_or(|n| seen < n) {
        let sample = tokio::select! {
            s = sub.recv_async() => match s {
                Ok(s) => s,
                Err(_) => break,
            },
            _ = super::ctrl_c() => break,
        };
        seen += 1;
        let kind = match sample.kind() {
            SampleKind::Put => "put",
            SampleKind::Delete => "delete",
        };
        let mut out = stdout.lock();
        if args.jsonl {
            let line = json!({
                "key": sample.key_expr().as_str(),
                "kind": kind,
                "timestamp_ns": sample.timestamp_ns(),
                "time": format_utc(sample.timestamp_ns()),
                "payload": payload_json(sample.payload()),
            });
            writeln!(out, "{line}")?;
        } else {
            writeln!(
                out,
                "--- {}  {}  {kind}",
                sample.key_expr(),
                format_utc(sample.timestamp_ns())
            )?;
            if sample.kind() == SampleKind::Put {
                writeln!(
                    out,
                    "{}",
                    serde_json::to_string_pretty(&payload_json(sample.payload()))?
                )?;
            }
        }
        out.flush()?;
    }
    if sub.dropped() > 0 {
        eprintln!("{} samples dropped (echo could not keep up)", sub.dropped());
    }
    Ok(ExitCode::SUCCESS)
}
