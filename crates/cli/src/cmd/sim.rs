//! `umr sim`: the world simulator. `bench` measures its real-time factor on the default floor
//! (3 robots roaming on their own sensors, 10 people wandering, every sensor at 10 Hz) and the
//! process's peak memory.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, Subcommand};

#[derive(Args)]
pub struct SimArgs {
    #[command(subcommand)]
    command: SimCommand,
}

#[derive(Subcommand)]
enum SimCommand {
    /// Measure the simulator's real-time factor and memory.
    Bench(BenchArgs),
}

#[derive(Args)]
struct BenchArgs {
    /// The building map.
    #[arg(long, default_value = "maps/office.toml")]
    map: PathBuf,
    /// The floor the robots and people are on.
    #[arg(long, default_value_t = 7)]
    floor: i32,
    #[arg(long, default_value_t = 3)]
    robots: usize,
    #[arg(long, default_value_t = 10)]
    people: usize,
    /// Simulated seconds to run.
    #[arg(long, default_value_t = 600.0)]
    seconds: f64,
    /// Rate of odometry, depth camera and laser, Hz.
    #[arg(long, default_value_t = 10.0)]
    sensor_hz: f64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the figures as one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: SimArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        SimCommand::Bench(b) => bench(b),
    }
}

fn bench(args: BenchArgs) -> anyhow::Result<ExitCode> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        anyhow::bail!("--seconds must be a positive number, got {}", args.seconds);
    }
    let building = umr_map::load(&args.map)
        .with_context(|| format!("loading the map {}", args.map.display()))?;
    let opts = umr_sim::bench::BenchOptions {
        floor: args.floor,
        robots: args.robots,
        people: args.people,
        sim_seconds: args.seconds,
        sensor_hz: args.sensor_hz,
        seed: args.seed,
    };
    let report = umr_sim::bench::run(&building, &opts).context("running the sim benchmark")?;
    let peak_rss_mb = peak_rss_mb();
    if args.json {
        let mut v = serde_json::to_value(&report)?;
        v["peak_rss_mb"] = serde_json::json!(peak_rss_mb);
        println!("{v}");
    } else {
        println!(
            "sim bench: floor {} of {}, {} robots, {} people, sensors at {} Hz ({} depth rays, {} laser rays)",
            report.floor,
            args.map.display(),
            report.robots,
            report.people,
            report.sensor_hz,
            report.depth_rays,
            report.laser_rays
        );
        println!(
            "  {:.0} s simulated in {:.2} s: real-time factor {:.0}x ({} physics steps of {} s; setup {:.2} s)",
            report.sim_seconds,
            report.wall_seconds,
            report.rtf,
            report.physics_steps,
            report.physics_dt_s,
            report.setup_seconds
        );
        println!(
            "  {} depth scans, {} laser scans, {} odometry messages; robots drove {:.0} m, {} collisions",
            report.scans, report.laser_scans, report.odometry, report.robot_distance_m, report.collisions
        );
        match peak_rss_mb {
            Some(mb) => println!("  peak memory (VmHWM): {mb:.1} MB"),
            None => println!("  peak memory: unknown (no /proc/self/status)"),
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The process's peak resident set, from `VmHWM` in /proc/self/status (Linux).
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
