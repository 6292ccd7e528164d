//! `umr map`: check, render, route on building maps; write the default map; benchmark the
//! planner and the travel-time oracle.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use umr_map::bench::BenchOptions;
use umr_map::office::{generate_toml, DEFAULT_MAP};
use umr_map::svg::{render_svg, RenderOptions};
use umr_map::{load_with, Leg, MapError, NavMap, Place, PlannerConfig, Severity};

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
            if let Some(g) = &b.navigation {
                println!(
                    "  hand-made navigation graph: {} node(s), {} edge(s) (used instead of the derived roadmap)",
                    g.nodes.len(),
                    g.edges.len()
                );
            }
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

fn bench(file: &std::path::Path, queries: usize, repeats: usize) -> anyhow::Result<ExitCode> {
    let opts = BenchOptions {
        queries,
        repeats,
        ..BenchOptions::default()
    };
    print!("{}", umr_map::bench::run(file, &opts)?);
    Ok(ExitCode::SUCCESS)
}
