//! `umr nav`: the navigation agent. `bench` drives one robot through a fixed tour of a floor
//! of the default building in the sim, faster than real time, among wandering people and the
//! map's furniture, and prints how it went (see docs/navigation.md).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, Subcommand};

#[derive(Args)]
pub struct NavArgs {
    #[command(subcommand)]
    command: NavCommand,
}

#[derive(Subcommand)]
enum NavCommand {
    /// Drive a tour of the floor in the sim and print collisions, clearance, localization
    /// error and control-loop time.
    Bench(BenchArgs),
}

#[derive(Args)]
struct BenchArgs {
    /// The building map.
    #[arg(long, default_value = "maps/office.toml")]
    map: PathBuf,
    /// The floor of the tour.
    #[arg(long, default_value_t = 7)]
    floor: i32,
    /// Locations of the tour, comma-separated (the first is the start); default: a tour of
    /// floor 7 through every corridor.
    #[arg(long, value_delimiter = ',')]
    tour: Option<Vec<String>>,
    /// People wandering on the floor.
    #[arg(long, default_value_t = 8)]
    people: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the figures as one JSON object.
    #[arg(long)]
    json: bool,
    /// A robot without the planar laser: it localizes with the depth camera alone (for
    /// comparison; the default robot has one, as CoBot-2 has).
    #[arg(long)]
    no_laser: bool,
    /// Also print navigation's log lines (to stderr), each with its simulated second.
    #[arg(long)]
    log: bool,
}

pub fn run(args: NavArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        NavCommand::Bench(b) => bench(b),
    }
}

fn bench(args: BenchArgs) -> anyhow::Result<ExitCode> {
    let building = umr_map::load(&args.map)
        .with_context(|| format!("loading the map {}", args.map.display()))?;
    let mut opts = umr_navsim::bench::BenchOptions {
        floor: args.floor,
        people: args.people,
        seed: args.seed,
        laser: !args.no_laser,
        ..Default::default()
    };
    if let Some(tour) = args.tour {
        opts.tour = tour;
    }
    let r = umr_navsim::bench::run(&building, &opts).context("running the navigation benchmark")?;
    if args.log {
        for (t, line) in &r.log {
            eprintln!("{t:8.1} s  {line}");
        }
    }
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "nav bench: floor {} of {}, {} legs, {} people wandering",
            r.floor,
            args.map.display(),
            r.legs,
            r.people
        );
        for l in &r.leg_reports {
            println!(
                "  {:>10} -> {:<10} {:6.1} s  {}",
                l.from, l.to, l.sim_seconds, l.outcome
            );
        }
        println!(
            "  arrived {}/{}, collisions {}, min clearance {:.3} m ({} at {:.1}, {:.1}), drove {:.0} m, {} replans",
            r.arrived,
            r.legs,
            r.collisions,
            r.min_clearance_m,
            r.min_clearance_at.2,
            r.min_clearance_at.0,
            r.min_clearance_at.1,
            r.distance_m,
            r.replans
        );
        println!(
            "  localization error vs ground truth: mean {:.3} m, max {:.3} m",
            r.loc_error_mean_m, r.loc_error_max_m
        );
        println!(
            "  control loop per scan ({} scans): p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            r.scans, r.control_p50_ms, r.control_p99_ms, r.control_max_ms
        );
        println!(
            "  control loop CPU time per scan: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            r.control_cpu_p50_ms, r.control_cpu_p99_ms, r.control_cpu_max_ms
        );
        println!(
            "  {:.0} s simulated in {:.2} s wall ({:.0}x real time; setup {:.2} s)",
            r.sim_seconds,
            r.wall_seconds,
            r.sim_seconds / r.wall_seconds.max(1e-9),
            r.setup_seconds
        );
    }
    Ok(if r.arrived == r.legs && r.collisions == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
