//! `umr bus record -o FILE.mcap KEYEXPR...`: an MCAP file with one JSON channel per key.
//!
//! Channels use message encoding `json` and a `jsonschema` schema that accepts any value, which
//! is what Foxglove needs to open them. Log time is when the sample was received, publish time
//! the publisher's timestamp. Deletions and payloads that are not JSON are skipped and counted
//! (a JSON channel cannot hold them).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use clap::Args;
use tokio::sync::mpsc;
use umr_bus::{KeyExpr, Sample, SampleKind};

use super::ConnectArgs;

/// The schema every channel shares: any JSON value.
pub const SCHEMA_NAME: &str = "umr.Json";
pub const SCHEMA_ENCODING: &str = "jsonschema";
pub const SCHEMA: &[u8] = b"{}";

#[derive(Args)]
pub struct RecordArgs {
    /// The MCAP file to write.
    #[arg(short, long)]
    output: PathBuf,
    /// Key expressions to record.
    #[arg(required = true)]
    keyexprs: Vec<String>,
    #[command(flatten)]
    connect: ConnectArgs,
    /// Stop after this many messages.
    #[arg(long)]
    count: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    duration_s: Option<f64>,
}

pub async fn run(args: RecordArgs) -> anyhow::Result<ExitCode> {
    let keyexprs: Vec<KeyExpr> = args
        .keyexprs
        .iter()
        .map(|k| KeyExpr::autocanonize(k))
        .collect::<Result<_, _>>()?;
    let file = File::create(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    let mut writer = mcap::Writer::new(BufWriter::new(file))
        .with_context(|| format!("cannot write MCAP to {}", args.output.display()))?;
    let schema = writer.add_schema(SCHEMA_NAME, SCHEMA_ENCODING, SCHEMA)?;

    let session = args.connect.open("umr bus record").await?;
    let (tx, mut rx) = mpsc::channel::<Sample>(65_536);
    let mut tasks = Vec::new();
    for (i, ke) in keyexprs.iter().enumerate() {
        let sub = session.declare_subscriber(ke).capacity(65_536).await?;
        // A sample matching several expressions reaches several subscribers: keep it only from
        // the first expression that matches it.
        let earlier: Vec<KeyExpr> = keyexprs[..i].to_vec();
        let tx = tx.clone();
        tasks.push(tokio::spawn(async move {
            while let Ok(s) = sub.recv_async().await {
                if earlier.iter().any(|e| e.intersects(s.key_expr())) {
                    continue;
                }
                if tx.send(s).await.is_err() {
                    break;
                }
            }
        }));
    }
    drop(tx);
    eprintln!(
        "recording {} to {}",
        args.keyexprs.join(" "),
        args.output.display()
    );

    let stop = async {
        match args.duration_s {
            Some(s) => tokio::time::sleep(Duration::from_secs_f64(s.max(0.0))).await,
            None => std::future::pending().await,
        }
    };
    tokio::pin!(stop);
    let mut channels: HashMap<String, u16> = HashMap::new();
    let mut sequence: HashMap<u16, u32> = HashMap::new();
    let (mut written, mut skipped) = (0u64, 0u64);
    while args.count.is_none_or(|n| written < n) {
        let sample = tokio::select! {
            s = rx.recv() => match s { Some(s) => s, None => break },
            _ = &mut stop => break,
            _ = super::ctrl_c() => break,
        };
        if sample.kind() == SampleKind::Delete
            || serde_json::from_slice::<serde::de::IgnoredAny>(sample.payload()).is_err()
        {
            skipped += 1;
            continue;
        }
        let key = sample.key_expr().as_str();
        let channel = match channels.get(key) {
            Some(c) => *c,
            None => {
                let c = writer.add_channel(schema, key, "json", &BTreeMap::new())?;
                channels.insert(key.to_string(), c);
                c
            }
        };
        let seq = sequence.entry(channel).or_insert(0);
        *seq += 1;
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: *seq,
                log_time: now,
                publish_time: sample.timestamp_ns(),
            },
            sample.payload(),
        )?;
        written += 1;
    }
    for t in tasks {
        t.abort();
    }
    writer.finish()?;
    eprintln!(
        "recorded {written} message(s) on {} key(s) to {}{}",
        channels.len(),
        args.output.display(),
        if skipped > 0 {
            format!(" ({skipped} deletions or non-JSON payloads skipped)")
        } else {
            String::new()
        }
    );
    Ok(ExitCode::SUCCESS)
}
