//! `umr bus hz KEYEXPR` and `umr bus bw KEYEXPR`: rate and bandwidth, reported once a period.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Args;

use super::ConnectArgs;

#[derive(Args)]
pub struct RateArgs {
    keyexpr: String,
    #[command(flatten)]
    connect: ConnectArgs,
    /// Seconds between reports.
    #[arg(long, default_value_t = 1.0)]
    period_s: f64,
    /// Exit after this many reports.
    #[arg(long)]
    count: Option<u64>,
}

pub enum Measure {
    Rate,
    Bandwidth,
}

/// What arrived during one report period.
#[derive(Default)]
struct Period {
    arrivals: Vec<Instant>,
    bytes: u64,
}

impl Period {
    fn report(&self, measure: &Measure, elapsed_s: f64) -> String {
        let n = self.arrivals.len();
        match measure {
            Measure::Rate => {
                if n < 2 {
                    return format!("{n} message(s) in {elapsed_s:.2} s");
                }
                let gaps: Vec<f64> = self
                    .arrivals
                    .windows(2)
                    .map(|w| (w[1] - w[0]).as_secs_f64())
                    .collect();
                let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
                let var = gaps.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / gaps.len() as f64;
                let min = gaps.iter().cloned().fold(f64::INFINITY, f64::min);
                let max = gaps.iter().cloned().fold(0.0, f64::max);
                format!(
                    "average rate: {:.3} Hz  min: {min:.6} s  max: {max:.6} s  std dev: {:.6} s  \
                     window: {n}",
                    1.0 / mean,
                    var.sqrt()
                )
            }
            Measure::Bandwidth => {
                let mean = if n > 0 {
                    self.bytes as f64 / n as f64
                } else {
                    0.0
                };
                format!(
                    "{}/s from {n} messages  mean size: {}",
                    human_bytes(self.bytes as f64 / elapsed_s),
                    human_bytes(mean)
                )
            }
        }
    }
}

fn human_bytes(b: f64) -> String {
    if b >= 1024.0 * 1024.0 {
        format!("{:.2} MiB", b / (1024.0 * 1024.0))
    } else if b >= 1024.0 {
        format!("{:.2} KiB", b / 1024.0)
    } else {
        format!("{b:.0} B")
    }
}

pub async fn run(args: RateArgs, measure: Measure) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.period_s.is_finite() && args.period_s > 0.0,
        "--period-s must be a positive number of seconds"
    );
    let session = args.connect.open("umr bus hz").await?;
    let sub = session
        .declare_subscriber(args.keyexpr.as_str())
        .capacity(65_536)
        .await?;
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(args.period_s));
    ticker.tick().await;
    let mut period = Period::default();
    let mut started = Instant::now();
    let mut reports = 0u64;
    loop {
        tokio::select! {
            s = sub.recv_async() => match s {
                Ok(s) => {
                    period.arrivals.push(Instant::now());
                    period.bytes += s.payload().len() as u64;
                }
                Err(_) => break,
            },
            _ = ticker.tick() => {
                println!("{}", period.report(&measure, started.elapsed().as_secs_f64()));
                period = Period::default();
                started = Instant::now();
                reports += 1;
                if args.count.is_some_and(|n| reports >= n) {
                    break;
                }
            }
            _ = super::ctrl_c() => break,
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_rate_and_bandwidth() {
        let t0 = Instant::now();
        let p = Period {
            arrivals: (0..11)
                .map(|i| t0 + Duration::from_millis(100 * i))
                .collect(),
            bytes: 11 * 100,
        };
        let hz = p.report(&Measure::Rate, 1.0);
        assert!(hz.starts_with("average rate: 10.000 Hz"), "{hz}");
        let bw = p.report(&Measure::Bandwidth, 1.0);
        assert!(bw.starts_with("1.07 KiB/s from 11 messages"), "{bw}");
    }
}
