//! `umr map`: check, render, route on building maps; write the default map; benchmark the
//! planner and the travel-time oracle.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use umr_map::office::{generate_toml, DEFAULT_MAP};
use umr_map::svg::{render_svg, RenderOptions};
use umr_map::{load_with, Leg, MapError, NavMap, Place, PlannerConfig, Severity, TravelTimes};

#[derive(Args)]
pub struct MapArgs {
    #[command(subcommand)]
    command: MapCommand,
}

#[derive(Subcommand)]
enum MapCommand {
    /// Validate a map file and report every problem (exit code 1 on errors).
    Check { file: PathBuf },
    /// Draw one floor as SVG, optionally with a route.
    Render {
        file: PathBuf,
        /// Floor level (default: the lowest floor with a dock, else the first).
        #[arg(long)]
        floor: Option<i32>,
        /// Draw the route between two places (location names or FLOOR:X,Y).
        #[arg(long, num_args = 2, value_names = ["FROM", "TO"])]
        route: Option<Vec<String>>,
        /// Leave furniture out.
        #[arg(long)]
        no_furniture: bool,
        /// SVG units per metre.
        #[arg(long, default_value_t = 10.0)]
        scale: f64,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Plan a route between two places (location names or FLOOR:X,Y) and print it.
    Route {
        file: PathBuf,
        from: String,
        to: String,
        /// Print the path as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write the default office building (floors 6–8, 88 offices on floor 7).
    GenerateOffice {
        #[arg(short, long, default_value = DEFAULT_MAP)]
        output: PathBuf,
    },
    /// Time map loading, roadmap building, all-pairs travel times and single queries.
    Bench {
        #[arg(default_value = DEFAULT_MAP)]
        file: PathBuf,
        /// Single path queries to time.
        #[arg(long, default_value_t = 2000)]
        queries: usize,
        /// Repetitions of the all-pairs computation.
        #[arg(long, default_value_t = 10)]
        repeats: usize,
    },
}

pub fn run(args: MapArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        MapCommand::Check { file } => check(&file),
        MapCommand::Render {
            file,
            floor,
            route,
            no_furniture,
            scale,
            output,
        } => render(&file, floor, route, !no_furniture, scale, &output),
        MapCommand::Route {
            file,
            from,
            to,
            json,
        } => route(&file, &from, &to, json),
        MapCommand::GenerateOffice { output } => {
            std::fs::write(&output, generate_toml())
                .with_context(|| format!("writing {}", output.display()))?;
            println!("wrote {}", output.display());
            Ok(ExitCode::SUCCESS)
        }
        MapCommand::Bench {
            file,
            queries,
            repeats,
        } => bench(&file, queries, repeats),
    }
}

fn check(file: &std::path::Path) -> anyhow::Result<ExitCode> {
    match load_with(file, &PlannerConfig::default()) {
        Ok(loaded) => {
            for w in &loaded.warnings {
                println!("{w}");
            }
            let b = &loaded.building;
            let locations = b.locations().count();
            let furniture: usize = b.floors.iter().map(|f| f.furniture.len()).sum();
            println!(
                "{}: ok — {} floor(s), {} location(s), {} piece(s) of furniture, {} elevator(s), {} warning(s)",
                file.display(),
                b.floors.len(),
                locations,
                furniture,
                b.elevators.len(),
                loaded.warnings.len()
            );
            for f in &b.floors {
                println!(
                    "  floor {}: {} walls, {} doors, {} locations ({} offices), {} furniture",
                    f.level,
                    f.walls.len(),
                    f.doors.len(),
                    f.locations.len(),
                    b.offices(f.level).len(),
                    f.furniture.len()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(MapError::Invalid { file, problems }) => {
            for p in &problems {
                println!("{p}");
            }
            let errors = problems
                .iter()
                .filter(|p| p.severity == Severity::Error)
                .count();
            println!("{file}: {errors} error(s)");
            Ok(ExitCode::from(1))
        }
        Err(e) => {
            println!("{e}");
            Ok(ExitCode::from(1))
        }
    }
}

fn load_nav(file: &std::path::Path) -> anyhow::Result<(umr_map::Building, NavMap)> {
    let config = PlannerConfig::default();
    let loaded = load_with(file, &config)?;
    let nav = NavMap::build(&loaded.building, &config);
    Ok((loaded.building, nav))
}

/// A location name, or `FLOOR:X,Y`.
fn place(nav: &NavMap, s: &str) -> anyhow::Result<Place> {
    if let Ok(p) = nav.place(s) {
        return Ok(p);
    }
    if let Some((floor, xy)) = s.split_once(':') {
        if let (Ok(floor), Some((x, y))) = (floor.trim().parse::<i32>(), xy.split_once(',')) {
            if let (Ok(x), Ok(y)) = (x.trim().parse::<f64>(), y.trim().parse::<f64>()) {
                if x.is_finite() && y.is_finite() {
                    return Ok(Place::new(floor, x, y));
                }
            }
        }
    }
    bail!("{s:?} is neither a location of the map nor a place written FLOOR:X,Y")
}

fn render(
    file: &std::path::Path,
    floor: Option<i32>,
    route: Option<Vec<String>>,
    furniture: bool,
    scale: f64,
    output: &std::path::Path,
) -> anyhow::Result<ExitCode> {
    if !(scale.is_finite() && scale > 0.0) {
        bail!("--scale must be a positive number");
    }
    let (b, nav) = load_nav(file)?;
    let level = match floor {
        Some(l) => l,
        None => b
            .docks()
            .next()
            .map(|d| d.floor)
            .unwrap_or(b.floors[0].level),
    };
    let mut opts = RenderOptions {
        scale,
        furniture,
        ..Default::default()
    };
    if let Some(r) = route {
        let path = nav.plan(place(&nav, &r[0])?, place(&nav, &r[1])?)?;
        for leg in &path.legs {
            if let Leg::Drive {
                floor, waypoints, ..
            } = leg
            {
                if *floor == level {
                    opts.route.push(waypoints.clone());
                }
            }
        }
    }
    let svg = render_svg(&b, level, &opts)
        .with_context(|| format!("{} has no floor {level}", file.display()))?;
    std::fs::write(output, svg).with_context(|| format!("writing {}", output.display()))?;
    println!("wrote {} (floor {level})", output.display());
    Ok(ExitCode::SUCCESS)
}

fn route(file: &std::path::Path, from: &str, to: &str, json: bool) -> anyhow::Result<ExitCode> {
    let (_, nav) = load_nav(file)?;
    let path = nav.plan(place(&nav, from)?, place(&nav, to)?)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&path)?);
        return Ok(ExitCode::SUCCESS);
    }
    for leg in &path.legs {
        match leg {
            Leg::Drive {
                floor,
                waypoints,
                length_m,
            } => {
                println!("drive on floor {floor}: {length_m:.1} m");
                for p in waypoints {
                    println!("  ({:.2}, {:.2})", p.x, p.y);
                }
            }
            Leg::Ride {
                elevator,
                from_floor,
                to_floor,
                time_s,
            } => println!(
                "ride elevator {elevator} from floor {from_floor} to {to_floor}: {time_s:.0} s"
            ),
        }
    }
    println!(
        "length {:.1} m, travel time {:.0} s ({:.1} min) at {} m/s",
        path.length_m,
        path.travel_time_s,
        path.travel_time_s / 60.0,
        nav.config().speed_m_s
    );
    Ok(ExitCode::SUCCESS)
}

/// A small deterministic generator so the benchmark's queries are the same every run.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// CPU time of this process (all threads) so far, seconds — Linux only (`/proc/self/stat`),
/// so figures on a busy machine can be read next to the wall-clock ones.
fn cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // The kernel's USER_HZ is 100 on every Linux configuration Rust supports.
    Some(ticks / 100.0)
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn percentile(sorted: &[Duration], q: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn bench(file: &std::path::Path, queries: usize, repeats: usize) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        println!("warning: debug build; benchmark figures need `cargo run --release`");
    }
    let config = PlannerConfig::default();
    let t = Instant::now();
    let loaded = load_with(file, &config)?;
    let load_t = t.elapsed();
    let b = loaded.building;
    let t = Instant::now();
    let nav = NavMap::build(&b, &config);
    let build_t = t.elapsed();
    let (nodes, edges) = nav.roadmap_size();
    println!("map {}", file.display());
    if let Ok(load) = std::fs::read_to_string("/proc/loadavg") {
        let one_min = load.split_whitespace().next().unwrap_or("?");
        println!(
            "  machine: {} CPU(s), load average {one_min} (wall-clock figures grow with load)",
            std::thread::available_parallelism().map_or(0, |n| n.get())
        );
    }
    println!(
        "  load + validate (incl. grids and reachability): {:.1} ms",
        ms(load_t)
    );
    println!(
        "  build grids + roadmap: {:.1} ms ({nodes} nodes, {edges} directed edges)",
        ms(build_t)
    );
    let mut all_pairs = Vec::new();
    let mut times = None;
    let cpu0 = cpu_s();
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let tt = TravelTimes::compute(&nav);
        all_pairs.push(t.elapsed());
        times = Some(tt);
    }
    let times = times.expect("at least one repeat");
    let cpu_per_run = cpu0
        .zip(cpu_s())
        .map(|(a, b)| (b - a) / all_pairs.len() as f64 * 1e3);
    all_pairs.sort();
    let n = times.names().len();
    println!(
        "  all-pairs travel times, {n} locations ({} pairs): wall median {:.1} ms, max {:.1} ms over {} runs; CPU {} ms per run",
        n * n,
        ms(percentile(&all_pairs, 0.5)),
        ms(*all_pairs.last().expect("non-empty")),
        all_pairs.len(),
        cpu_per_run.map_or("n/a".to_string(), |c| format!("{c:.0}"))
    );
    let names: Vec<String> = times.names().to_vec();
    let mut rng = SplitMix(7);
    let mut plan_t = Vec::with_capacity(queries);
    let mut ratio_sum = 0.0;
    let mut ratio_max: f64 = 0.0;
    let mut counted = 0usize;
    let cpu0 = cpu_s();
    for _ in 0..queries {
        let a = &names[rng.below(n)];
        let c = &names[rng.below(n)];
        let t = Instant::now();
        let path = nav.plan_between(a, c)?;
        plan_t.push(t.elapsed());
        let oracle = times.time_s(a, c)?;
        if path.travel_time_s > 1.0 {
            let r = oracle / path.travel_time_s;
            ratio_sum += r;
            ratio_max = ratio_max.max(r);
            counted += 1;
        }
    }
    let cpu_per_query = cpu0
        .zip(cpu_s())
        .map(|(a, b)| (b - a) / queries.max(1) as f64 * 1e3);
    plan_t.sort();
    if !plan_t.is_empty() {
        println!(
            "  single path query (plan_between, random pairs, {} queries): wall median {:.3} ms, p99 {:.3} ms, max {:.3} ms; CPU {} ms per query",
            plan_t.len(),
            ms(percentile(&plan_t, 0.5)),
            ms(percentile(&plan_t, 0.99)),
            ms(*plan_t.last().expect("non-empty")),
            cpu_per_query.map_or("n/a".to_string(), |c| format!("{c:.3}"))
        );
    }
    if counted > 0 {
        println!(
            "  oracle time / smoothed path time: mean {:.4}, max {:.4}",
            ratio_sum / counted as f64,
            ratio_max
        );
    }
    let t = Instant::now();
    let mut sink = 0.0;
    let lookups = 1_000_000;
    for k in 0..lookups {
        sink += times.time_s(&names[k % n], &names[(k * 7 + 3) % n])?;
    }
    let look_t = t.elapsed();
    println!(
        "  oracle lookup time_s(a, b): {:.3} µs each (checksum {sink:.0})",
        look_t.as_secs_f64() * 1e6 / lookups as f64
    );
    let offices: Vec<&str> = b.offices(7).iter().map(|l| l.name.as_str()).collect();
    if !offices.is_empty() {
        let t = Instant::now();
        let m = times.travel_matrix(&offices)?;
        println!(
            "  travel_matrix of the {} offices of floor 7: {:.3} ms",
            m.len(),
            ms(t.elapsed())
        );
    }
    Ok(ExitCode::SUCCESS)
}
