//! `umr bus bench`: throughput, fan-out and get latency through a router on loopback.
//!
//! By default the router runs as its own process (`umr bus router --listen 127.0.0.1:0`, this
//! same binary), as Zenoh's router would, and the publishers, subscribers, querier and
//! queryable are sessions of this process, each on its own TCP connection. Throughput is what
//! the subscribers receive (blocking congestion control, so nothing is dropped), measured over
//! a window after a warm-up; a get's round trip runs from the call to the end of its reply
//! stream (reply and final both received).
//!
//! `--backend tcp,zenoh` runs the same measurements through each backend's router in turn: ours,
//! and a Zenoh router (`umr bus router --backend zenoh`, a Zenoh session in router mode, as
//! `zenohd` is) with every bench session a Zenoh client of it.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Args;
use serde_json::json;
use umr_bus::{open, Config, CongestionControl, Session};

#[derive(Args)]
pub struct BenchArgs {
    /// Measure through this router (any endpoint `--connect` takes) instead of starting one.
    #[arg(long)]
    connect: Option<String>,
    /// The backends to measure, in turn, through a router child process each: `tcp`, `zenoh`
    /// (needs the `zenoh` feature), or both (`--backend tcp,zenoh`).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "tcp")]
    backend: Vec<super::Backend>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Seconds each throughput figure is measured over (after a 0.5 s warm-up).
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Gets timed for the latency figures (after 200 warm-up gets).
    #[arg(long, default_value_t = 5000)]
    gets: usize,
}

/// The router child process, killed when dropped.
struct RouterProcess(Child);

impl Drop for RouterProcess {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_router(backend: super::Backend) -> anyhow::Result<(RouterProcess, String)> {
    let exe = std::env::current_exe().context("cannot find the umr binary")?;
    let args: &[&str] = match backend {
        super::Backend::Tcp => &["bus", "router", "--listen", "127.0.0.1:0"],
        super::Backend::Zenoh => &[
            "bus",
            "router",
            "--backend",
            "zenoh",
            "--listen",
            "tcp/127.0.0.1:0",
        ],
    };
    let mut child = Command::new(exe)
        .args(args)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("cannot start `umr bus router`")?;
    let stdout = child.stdout.take().expect("piped");
    let guard = RouterProcess(child);
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line)?;
    let Some(addr) = line.trim().strip_prefix("listening on ") else {
        bail!("`umr bus router` did not report its address (got {line:?})");
    };
    Ok((guard, addr.to_string()))
}

async fn session(addr: &str, name: &str) -> anyhow::Result<Session> {
    let mut config = Config::connect(addr).name(name);
    config.subscriber_capacity = 8192;
    Ok(open(config).await?)
}

/// Messages per second each of `subscribers` receives from one publisher of `size`-byte puts.
async fn throughput(
    addr: &str,
    size: usize,
    subscribers: usize,
    seconds: f64,
) -> anyhow::Result<f64> {
    let key = format!("bench/throughput/{size}/{subscribers}");
    let publisher_session = session(addr, "bench-pub").await?;
    let mut sessions = Vec::new();
    let mut counters = Vec::new();
    let mut tasks = Vec::new();
    for i in 0..subscribers {
        let s = session(addr, &format!("bench-sub-{i}")).await?;
        let sub = s.declare_subscriber(key.as_str()).capacity(8192).await?;
        let count = Arc::new(AtomicU64::new(0));
        let c = count.clone();
        tasks.push(tokio::spawn(async move {
            while sub.recv_async().await.is_ok() {
                c.fetch_add(1, Ordering::Relaxed);
            }
        }));
        sessions.push(s);
        counters.push(count);
    }
    let total = |cs: &[Arc<AtomicU64>]| cs.iter().map(|c| c.load(Ordering::Relaxed)).sum::<u64>();
    // Wait until every subscription is routed.
    let probe_deadline = Instant::now() + Duration::from_secs(10);
    while counters.iter().any(|c| c.load(Ordering::Relaxed) == 0) {
        if Instant::now() > probe_deadline {
            bail!("the subscribers never received the probe on {key}");
        }
        publisher_session.put(key.as_str(), vec![0u8; size]).await?;
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let stop = Arc::new(AtomicBool::new(false));
    let publisher = publisher_session
        .declare_publisher(key.as_str())
        .congestion_control(CongestionControl::Block)
        .await?;
    let stop_flag = stop.clone();
    let payload = vec![0x5au8; size];
    let pub_task = tokio::spawn(async move {
        while !stop_flag.load(Ordering::Relaxed) {
            for _ in 0..64 {
                if publisher.put(&payload).await.is_err() {
                    return;
                }
            }
        }
    });
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (c0, t0) = (total(&counters), Instant::now());
    tokio::time::sleep(Duration::from_secs_f64(seconds)).await;
    let (c1, t1) = (total(&counters), Instant::now());
    stop.store(true, Ordering::Relaxed);
    let _ = pub_task.await;
    for t in tasks {
        t.abort();
    }
    Ok((c1 - c0) as f64 / subscribers as f64 / (t1 - t0).as_secs_f64())
}

/// Round trips (µs) of `n` sequential gets answered by one queryable with an 8-byte reply.
async fn get_rtts(addr: &str, n: usize) -> anyhow::Result<Vec<f64>> {
    let server = session(addr, "bench-queryable").await?;
    let client = session(addr, "bench-querier").await?;
    let queryable = server.declare_queryable("bench/get").await?;
    let answer = tokio::spawn(async move {
        while let Ok(q) = queryable.recv_async().await {
            let _ = q.reply("bench/get", &b"12345678"[..]).await;
        }
    });
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let replies = client
            .get("bench/get")
            .timeout(Duration::from_secs(2))
            .await?;
        if replies.recv_async().await.is_ok() {
            break;
        }
        if Instant::now() > deadline {
            bail!("the queryable never answered");
        }
    }
    let mut rtts = Vec::with_capacity(n);
    for i in 0..n + 200 {
        let t = Instant::now();
        let replies = client
            .get("bench/get")
            .timeout(Duration::from_secs(5))
            .await?;
        let mut got = 0;
        while replies.recv_async().await.is_ok() {
            got += 1;
        }
        let us = t.elapsed().as_secs_f64() * 1e6;
        if got != 1 {
            bail!("get {i} had {got} replies, expected 1");
        }
        if i >= 200 {
            rtts.push(us);
        }
    }
    answer.abort();
    Ok(rtts)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// One backend's figures.
struct Figures {
    backend: &'static str,
    router: String,
    t8: f64,
    t1k: f64,
    fan: f64,
    p50: f64,
    p99: f64,
    gets: usize,
}

async fn measure(
    addr: &str,
    backend: &'static str,
    router: String,
    args: &BenchArgs,
) -> anyhow::Result<Figures> {
    let t8 = throughput(addr, 8, 1, args.seconds).await?;
    let t1k = throughput(addr, 1024, 1, args.seconds).await?;
    let fan = throughput(addr, 8, 10, args.seconds).await?;
    let mut rtts = get_rtts(addr, args.gets).await?;
    rtts.sort_by(|a, b| a.total_cmp(b));
    Ok(Figures {
        backend,
        router,
        t8,
        t1k,
        fan,
        p50: percentile(&rtts, 0.5),
        p99: percentile(&rtts, 0.99),
        gets: rtts.len(),
    })
}

pub async fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.seconds.is_finite() && args.seconds > 0.0,
        "--seconds must be positive"
    );
    anyhow::ensure!(args.gets > 0, "--gets must be at least 1");
    let mut results = Vec::new();
    if let Some(a) = &args.connect {
        let backend = if a.starts_with("zenoh:") {
            "zenoh"
        } else {
            "tcp"
        };
        results.push(measure(a, backend, format!("existing router at {a}"), &args).await?);
    } else {
        let mut backends = args.backend.clone();
        backends.dedup();
        for b in backends {
            let (guard, addr) = start_router(b)?;
            let (name, kind) = match b {
                super::Backend::Tcp => ("tcp", "child process `umr bus router`"),
                super::Backend::Zenoh => (
                    "zenoh",
                    "child process `umr bus router --backend zenoh` (Zenoh router mode)",
                ),
            };
            let figures = measure(&addr, name, format!("{kind} at {addr}"), &args).await;
            drop(guard);
            results.push(figures?);
        }
    }
    for f in &results {
        if args.json {
            println!(
                "{}",
                json!({
                    "backend": f.backend,
                    "throughput_8b_msg_s": f.t8.round(),
                    "throughput_1k_msg_s": f.t1k.round(),
                    "fanout10_msg_s": f.fan.round(),
                    "fanout10_deliveries_s": (f.fan * 10.0).round(),
                    "get_rtt_p50_us": (f.p50 * 10.0).round() / 10.0,
                    "get_rtt_p99_us": (f.p99 * 10.0).round() / 10.0,
                    "gets": f.gets,
                    "seconds": args.seconds,
                    "router": f.router,
                })
            );
        } else {
            println!("umr bus bench [{}] — through {}", f.backend, f.router);
            println!("  8-byte puts, 1 pub -> 1 sub     {:>12.0} msg/s", f.t8);
            println!("  1 KiB puts, 1 pub -> 1 sub      {:>12.0} msg/s", f.t1k);
            println!(
                "  8-byte puts, 1 pub -> 10 subs   {:>12.0} msg/s each ({:.0} deliveries/s)",
                f.fan,
                f.fan * 10.0
            );
            println!("  get round trip p50              {:>12.1} µs", f.p50);
            println!("  get round trip p99              {:>12.1} µs", f.p99);
        }
    }
    Ok(ExitCode::SUCCESS)
}
