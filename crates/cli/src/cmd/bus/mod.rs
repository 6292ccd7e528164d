//! `umr bus`: the router, and the inspection tools (like `ros2 topic` and the Zenoh examples).
//!
//! One file per verb. Every client verb takes `--connect ENDPOINT` (or `UMR_BUS`) and
//! `--backend tcp|zenoh`; the verbs are the same on both backends.

mod bench;
mod echo;
mod get;
mod list;
mod publish;
mod rate;
mod record;
mod replay;
mod router;

use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};
use umr_bus::{Config, Session};

#[derive(Args)]
pub struct BusArgs {
    #[command(subcommand)]
    command: BusCommand,
}

#[derive(Subcommand)]
enum BusCommand {
    /// Run the bus router (prints `listening on ADDR` once ready).
    Router(router::RouterArgs),
    /// Keys seen by the router, with publishers, rate and last-seen.
    List(list::ListArgs),
    /// Liveliness tokens alive now (which agents are up).
    Alive(list::AliveArgs),
    /// Print the samples of a key expression.
    Echo(echo::EchoArgs),
    /// Publish a JSON payload.
    Pub(publish::PubArgs),
    /// Query the queryables of a selector and print every reply.
    Get(get::GetArgs),
    /// Message rate of a key expression.
    Hz(rate::RateArgs),
    /// Bandwidth of a key expression.
    Bw(rate::RateArgs),
    /// Record key expressions to an MCAP file (JSON channels, Foxglove-compatible).
    Record(record::RecordArgs),
    /// Put an MCAP recording back on the bus with its original timing.
    Replay(replay::ReplayArgs),
    /// Measure throughput, fan-out and get latency through a router on loopback.
    Bench(bench::BenchArgs),
}

/// Which bus backend.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// Our router (`umr bus router`).
    Tcp,
    /// Zenoh (needs the `zenoh` feature).
    Zenoh,
}

/// Where the bus is.
#[derive(Args, Clone, Debug)]
pub struct ConnectArgs {
    /// Our router's HOST:PORT (default 127.0.0.1:7450), or a Zenoh endpoint: `zenoh:tcp/HOST:PORT`
    /// (a client of that router) or `zenoh:peer;connect=...;listen=...`.
    #[arg(long, env = umr_bus::ROUTER_ENV)]
    pub connect: Option<String>,
    /// `zenoh`: join as a client of the Zenoh router at --connect (default tcp/127.0.0.1:7447).
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
}

impl ConnectArgs {
    /// The endpoint string `umr_bus::open` reads.
    pub fn endpoint(&self) -> String {
        endpoint_for(self.connect.as_deref(), self.backend)
    }

    pub async fn open(&self, name: &str) -> anyhow::Result<Session> {
        let endpoint = self.endpoint();
        let session = umr_bus::open(Config::connect(&endpoint).name(name))
            .await
            .with_context(|| format!("`umr bus` could not open a session on {endpoint}"))?;
        Ok(session)
    }
}

/// `--connect` and `--backend` as one endpoint string.
pub fn endpoint_for(connect: Option<&str>, backend: Option<Backend>) -> String {
    match (backend, connect) {
        (Some(Backend::Zenoh), Some(c)) if c.starts_with("zenoh:") => c.to_string(),
        (Some(Backend::Zenoh), Some(c)) => format!("zenoh:tcp/{}", c.trim_start_matches("tcp/")),
        (Some(Backend::Zenoh), None) => format!(
            "zenoh:tcp/127.0.0.1:{}",
            umr_bus::endpoint::ZENOH_DEFAULT_PORT
        ),
        (_, Some(c)) => c.to_string(),
        (_, None) => umr_bus::DEFAULT_ROUTER.to_string(),
    }
}

pub async fn run(args: BusArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        BusCommand::Router(a) => router::run(a).await,
        BusCommand::List(a) => list::run_list(a).await,
        BusCommand::Alive(a) => list::run_alive(a).await,
        BusCommand::Echo(a) => echo::run(a).await,
        BusCommand::Pub(a) => publish::run(a).await,
        BusCommand::Get(a) => get::run(a).await,
        BusCommand::Hz(a) => rate::run(a, rate::Measure::Rate).await,
        BusCommand::Bw(a) => rate::run(a, rate::Measure::Bandwidth).await,
        BusCommand::Record(a) => record::run(a).await,
        BusCommand::Replay(a) => replay::run(a).await,
        BusCommand::Bench(a) => bench::run(a).await,
    }
}

/// A payload as JSON for printing: parsed if it is JSON, else a string of its (lossy) text.
pub fn payload_json(payload: &[u8]) -> serde_json::Value {
    serde_json::from_slice(payload).unwrap_or_else(|_| {
        serde_json::Value::String(String::from_utf8_lossy(payload).into_owned())
    })
}

/// `2026-12-14T03:04:05.123456Z` from nanoseconds since the Unix epoch.
pub fn format_utc(ns: u64) -> String {
    let secs = (ns / 1_000_000_000) as i64;
    let micros = (ns % 1_000_000_000) / 1000;
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{micros:06}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// Resolves on Ctrl-C (never, if the signal cannot be installed).
pub async fn ctrl_c() {
    if tokio::signal::ctrl_c().await.is_err() {
        std::future::pending::<()>().await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backend_and_connect_make_one_endpoint() {
        assert_eq!(endpoint_for(None, None), "127.0.0.1:7450");
        assert_eq!(endpoint_for(Some("10.0.0.1:1"), None), "10.0.0.1:1");
        let z = Some(Backend::Zenoh);
        assert_eq!(endpoint_for(None, z), "zenoh:tcp/127.0.0.1:7447");
        assert_eq!(endpoint_for(Some("10.0.0.1:1"), z), "zenoh:tcp/10.0.0.1:1");
        assert_eq!(
            endpoint_for(Some("tcp/10.0.0.1:1"), z),
            "zenoh:tcp/10.0.0.1:1"
        );
        assert_eq!(
            endpoint_for(Some("zenoh:peer;listen=tcp/0.0.0.0:0"), z),
            "zenoh:peer;listen=tcp/0.0.0.0:0"
        );
        // UMR_BUS (as the launcher sets it) may already name the Zenoh backend.
        assert_eq!(endpoint_for(Some("zenoh:tcp/h:1"), None), "zenoh:tcp/h:1");
    }

    #[test]
    fn utc_formatting() {
        assert_eq!(format_utc(0), "1970-01-01T00:00:00.000000Z");
        // 2024-02-29T12:34:56.789Z
        assert_eq!(
            format_utc(1_709_210_096_789_000_000),
            "2024-02-29T12:34:56.789000Z"
        );
    }

    #[test]
    fn payloads_print_as_json_or_text() {
        assert_eq!(payload_json(br#"{"a":1}"#)["a"], 1);
        assert_eq!(
            payload_json(b"\xffplain"),
            serde_json::json!("\u{fffd}plain")
        );
    }
}
