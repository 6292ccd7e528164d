//! `umr bus replay FILE.mcap`: puts a recording back on the bus with its original timing
//! (log times), scaled by `--speed`, once or in a loop.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context};
use clap::Args;
use umr_bus::{CongestionControl, KeyExpr};

use super::ConnectArgs;

#[derive(Args)]
pub struct ReplayArgs {
    file: PathBuf,
    #[command(flatten)]
    connect: ConnectArgs,
    /// Playback speed: 2 plays twice as fast.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Start again from the beginning after the end, until Ctrl-C.
    #[arg(long = "loop")]
    repeat: bool,
    /// Wait until the router knows at least this many subscribers matching `**`.
    #[arg(long, default_value_t = 0)]
    wait_subscribers: u64,
}

/// One message to put back: when (ns after the first), where, what.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub offset_ns: u64,
    pub key: KeyExpr,
    pub payload: Vec<u8>,
}

/// Reads every message of an MCAP file, in log-time order.
pub fn load(bytes: &[u8], name: &str) -> anyhow::Result<Vec<Entry>> {
    let stream = mcap::MessageStream::new(bytes)
        .with_context(|| format!("{name} is not a readable MCAP file"))?;
    let mut raw = Vec::new();
    for (i, m) in stream.enumerate() {
        let m = m.with_context(|| {
            format!("{name} is not a readable MCAP file (at message {})", i + 1)
        })?;
        let key = KeyExpr::autocanonize(&m.channel.topic).with_context(|| {
            format!(
                "{name}: channel topic `{}` is not a bus key",
                m.channel.topic
            )
        })?;
        raw.push((m.log_time, key, m.data.into_owned()));
    }
    raw.sort_by_key(|(t, _, _)| *t);
    let first = raw.first().map_or(0, |(t, _, _)| *t);
    Ok(raw
        .into_iter()
        .map(|(t, key, payload)| Entry {
            offset_ns: t - first,
            key,
            payload,
        })
        .collect())
}

pub async fn run(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!("--speed must be a positive number, got {}", args.speed);
    }
    let name = args.file.display().to_string();
    let bytes = std::fs::read(&args.file).with_context(|| format!("cannot read {name}"))?;
    let entries = load(&bytes, &name)?;
    if entries.is_empty() {
        eprintln!("{name} holds no messages");
        return Ok(ExitCode::SUCCESS);
    }
    let session = args.connect.open("umr bus replay").await?;
    if args.wait_subscribers > 0 {
        super::publish::wait_for_subscribers(
            &session,
            &KeyExpr::autocanonize("**")?,
            args.wait_subscribers,
            30.0,
        )
        .await?;
    }
    let mut total = 0u64;
    'outer: loop {
        let start = tokio::time::Instant::now();
        for e in &entries {
            let at = start + Duration::from_secs_f64(e.offset_ns as f64 / 1e9 / args.speed);
            tokio::select! {
                _ = tokio::time::sleep_until(at) => {}
                _ = super::ctrl_c() => break 'outer,
            }
            session
                .put(&e.key, e.payload.clone())
                .congestion_control(CongestionControl::Block)
                .await?;
            total += 1;
        }
        if !args.repeat {
            break;
        }
    }
    session.close().await;
    eprintln!("replayed {total} message(s) from {name}");
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_broken_file_is_a_clear_error() {
        let err = load(b"definitely not mcap", "x.mcap").unwrap_err();
        assert!(
            format!("{err:#}").contains("x.mcap is not a readable MCAP file"),
            "{err:#}"
        );
    }

    #[test]
    fn recorded_messages_come_back_in_time_order() {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::Writer::new(&mut buf).unwrap();
            let s = w
                .add_schema(
                    super::super::record::SCHEMA_NAME,
                    super::super::record::SCHEMA_ENCODING,
                    super::super::record::SCHEMA,
                )
                .unwrap();
            let c = w
                .add_channel(s, "umr/clock", "json", &Default::default())
                .unwrap();
            for (seq, t) in [(1, 5_000u64), (2, 2_000)] {
                w.write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id: c,
                        sequence: seq,
                        log_time: t,
                        publish_time: t,
                    },
                    format!("{t}").as_bytes(),
                )
                .unwrap();
            }
            w.finish().unwrap();
        }
        let entries = load(buf.get_ref(), "t.mcap").unwrap();
        assert_eq!(entries.len(), 2);
        assert_eq!(entries[0].payload, b"2000");
        assert_eq!(entries[1].offset_ns, 3_000);
        assert_eq!(entries[1].key.as_str(), "umr/clock");
    }
}
