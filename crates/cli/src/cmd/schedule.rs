//! `umr schedule`: solve an instance file, generate benchmark sets, run the benchmarks.
//!
//! The scheduling library knows nothing of maps; this verb glues it to the map's travel-time
//! oracle (the offices of floor 7 of the building map) for the generated instances, falling back
//! to the scheduler's documented stand-in floor when no map file is there.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use umr_schedule::gen::{self, SetSpec, TravelTable, Windows};
use umr_schedule::{bench, mip, Instance, Limits, SolverKind};

#[derive(Args)]
pub struct ScheduleArgs {
    #[command(subcommand)]
    command: ScheduleCommand,
}

#[derive(Subcommand)]
enum ScheduleCommand {
    /// Solve an instance file and print the solution JSON on stdout.
    Solve(SolveArgs),
    /// Write seeded benchmark instances as JSON (and their MIPs as MPS).
    Gen(GenArgs),
    /// Run every solver on a benchmark set and print per-solver figures.
    Bench(BenchArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum SolverArg {
    Mip,
    Exact,
    Heuristic,
    Auto,
}

impl From<SolverArg> for SolverKind {
    fn from(s: SolverArg) -> Self {
        match s {
            SolverArg::Mip => SolverKind::Mip,
            SolverArg::Exact => SolverKind::Exact,
            SolverArg::Heuristic => SolverKind::Heuristic,
            SolverArg::Auto => SolverKind::Auto,
        }
    }
}

#[derive(Args)]
struct SolveArgs {
    /// Instance JSON (docs/schedule.md).
    file: PathBuf,
    #[arg(long, value_enum, default_value = "auto")]
    solver: SolverArg,
    /// Seconds before the solver returns its best (then status feasible or unknown).
    #[arg(long, default_value_t = 10.0)]
    time_limit: f64,
    /// Also write the instance's MIP as an MPS file here.
    #[arg(long)]
    mps: Option<PathBuf>,
}

/// Which generated set.
#[derive(Args, Clone)]
struct SetArgs {
    /// The paper's benchmark: 15 tasks, 2–30 min, 4-hour horizon, ASAP / exact / window requests.
    #[arg(long, conflicts_with_all = ["wide", "uniform", "scale"])]
    paper: bool,
    /// Wide windows (ASAP and 1–4 h windows): mostly feasible instances.
    #[arg(long, conflicts_with_all = ["uniform", "scale"])]
    wide: bool,
    /// Both window ends uniform in the horizon (the shape of the outside study).
    #[arg(long, conflicts_with = "scale")]
    uniform: bool,
    /// Several robots: ROBOTS,TASKS (e.g. 3,45), wide windows, horizon scaled to the load.
    #[arg(long, value_parser = parse_scale)]
    scale: Option<(usize, usize)>,
    /// Tasks per instance (default 15; ignored with --scale).
    #[arg(long)]
    tasks: Option<usize>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of instances (default: 1000 for --paper/--uniform, 100 for --wide, 10 for --scale).
    #[arg(short = 'n', long)]
    count: Option<usize>,
    /// Building map whose floor-7 offices give the locations (default maps/office.toml here or
    /// in the repository umr was built from, else the stand-in floor).
    #[arg(long)]
    map: Option<PathBuf>,
}

fn parse_scale(s: &str) -> Result<(usize, usize), String> {
    let (r, n) = s
        .split_once(',')
        .ok_or("expected ROBOTS,TASKS, e.g. 3,45")?;
    let r: usize = r.trim().parse().map_err(|e| format!("robots: {e}"))?;
    let n: usize = n.trim().parse().map_err(|e| format!("tasks: {e}"))?;
    if r == 0 || n == 0 {
        return Err("robots and tasks must be > 0".into());
    }
    Ok((r, n))
}

#[derive(Args)]
struct GenArgs {
    #[command(flatten)]
    set: SetArgs,
    /// Output directory (created).
    #[arg(short = 'o', long)]
    out: PathBuf,
    /// Also write each instance's MIP as NAME.mps.
    #[arg(long)]
    mps: bool,
}

#[derive(Args)]
struct BenchArgs {
    #[command(flatten)]
    set: SetArgs,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Solvers to run, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "exact,mip,heuristic")]
    solvers: Vec<String>,
    /// Time limit per instance of the MIP, seconds.
    #[arg(long, default_value_t = 2.0)]
    mip_limit: f64,
    /// Time limit per instance of the exact solver, seconds.
    #[arg(long, default_value_t = 10.0)]
    exact_limit: f64,
    /// Time limit per instance of the heuristic, seconds (1 with --scale).
    #[arg(long)]
    heuristic_limit: Option<f64>,
}

pub fn run(args: ScheduleArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        ScheduleCommand::Solve(a) => solve(a),
        ScheduleCommand::Gen(a) => generate(a),
        ScheduleCommand::Bench(a) => run_bench(a),
    }
}

fn read_instance(path: &Path) -> anyhow::Result<Instance> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Instance::from_json(&text).with_context(|| format!("{}", path.display()))
}

fn solve(a: SolveArgs) -> anyhow::Result<ExitCode> {
    let inst = read_instance(&a.file)?;
    if let Some(mps) = &a.mps {
        let p = inst
            .validate()
            .with_context(|| a.file.display().to_string())?;
        let text = mip::to_mps(&p, inst.name.as_deref().unwrap_or("umr"))?;
        std::fs::write(mps, text).with_context(|| format!("writing {}", mps.display()))?;
    }
    let sol = umr_schedule::solve(&inst, a.solver.into(), Limits::seconds(a.time_limit))
        .with_context(|| a.file.display().to_string())?;
    println!("{}", sol.to_json());
    Ok(ExitCode::SUCCESS)
}

/// The floor: the map's floor-7 offices with the map's travel times, or the stand-in.
fn floor(map: Option<&Path>) -> anyhow::Result<(TravelTable, String)> {
    // The default map: maps/office.toml here, else the one of the repository umr was built from.
    let defaults = [
        PathBuf::from("maps/office.toml"),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/office.toml"),
    ];
    let path = match map {
        Some(p) => Some(p.to_path_buf()),
        None => defaults.into_iter().find(|p| p.is_file()),
    };
    let Some(path) = path else {
        return Ok((
            gen::standin_floor(),
            "the stand-in floor (88 offices on a 300 m loop)".into(),
        ));
    };
    let building = umr_map::load(&path)
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("loading map {}", path.display()))?;
    let offices: Vec<String> = building.offices(7).iter().map(|l| l.name.clone()).collect();
    if offices.len() < 2 {
        bail!(
            "map {} has {} offices on floor 7; need at least 2",
            path.display(),
            offices.len()
        );
    }
    let nav = umr_map::NavMap::build(&building, &umr_map::PlannerConfig::default());
    let times = umr_map::TravelTimes::compute(&nav);
    let m = times.travel_matrix(&offices)?;
    let mut travel_s = Vec::with_capacity(m.len());
    for (i, row) in m.iter().enumerate() {
        let mut r = Vec::with_capacity(row.len());
        for (j, &t) in row.iter().enumerate() {
            if !t.is_finite() {
                bail!(
                    "map {}: no path from office {} to {}",
                    path.display(),
                    offices[i],
                    offices[j]
                );
            }
            // Whole seconds, rounded up so a schedule never assumes a faster drive.
            r.push(t.ceil() as i64);
        }
        travel_s.push(r);
    }
    let what = format!("{} offices of floor 7 of {}", offices.len(), path.display());
    Ok((
        TravelTable {
            names: offices,
            travel_s,
        },
        what,
    ))
}

fn set_of(s: &SetArgs) -> (SetSpec, usize) {
    let tasks = s.tasks.unwrap_or(15);
    if let Some((r, n)) = s.scale {
        return (SetSpec::scale(r, n), s.count.unwrap_or(10));
    }
    let (windows, count) = if s.wide {
        (Windows::Wide, 100)
    } else if s.uniform {
        (Windows::Uniform, 1000)
    } else {
        (Windows::Mixed, 1000)
    };
    let mut spec = SetSpec::paper(windows);
    spec.tasks = tasks;
    (spec, s.count.unwrap_or(count))
}

fn instances(s: &SetArgs) -> anyhow::Result<Vec<Instance>> {
    if !(s.paper || s.wide || s.uniform || s.scale.is_some()) {
        bail!("choose a set: --paper, --wide, --uniform or --scale ROBOTS,TASKS");
    }
    let (table, what) = floor(s.map.as_deref())?;
    let (spec, count) = set_of(s);
    eprintln!(
        "{count} instances of {} tasks, {} robot(s), {} windows, seed {}, on {what}",
        spec.tasks,
        spec.robots.max(1),
        spec.windows.name(),
        s.seed
    );
    Ok((0..count)
        .map(|k| gen::instance(&table, spec, s.seed, k))
        .collect())
}

fn generate(a: GenArgs) -> anyhow::Result<ExitCode> {
    let all = instances(&a.set)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    for inst in &all {
        let name = inst.name.clone().unwrap_or_default();
        let path = a.out.join(format!("{name}.json"));
        std::fs::write(&path, inst.to_json())
            .with_context(|| format!("writing {}", path.display()))?;
        if a.mps {
            let p = inst.validate()?;
            let path = a.out.join(format!("{name}.mps"));
            std::fs::write(&path, mip::to_mps(&p, &name)?)
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    eprintln!("wrote {} instances to {}", all.len(), a.out.display());
    Ok(ExitCode::SUCCESS)
}

fn bar(len: u64) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} {msg} [{elapsed_precise}, eta {eta}]")
            .expect("valid template"),
    );
    pb
}

fn run_bench(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let all = instances(&a.set)?;
    if a.set.scale.is_some() {
        let limit = Limits::seconds(a.heuristic_limit.unwrap_or(1.0));
        let pb = bar(all.len() as u64);
        let s = bench::scale(&all, limit, || pb.inc(1));
        pb.finish_and_clear();
        if a.json {
            println!("{}", serde_json::to_string_pretty(&s)?);
        } else {
            println!(
                "heuristic, {} robots, {} tasks, {} instances, {} s each: complete schedule in {}/{}; \
                 first schedule p50 {:.1} ms, max {:.1} ms; gap to bound after the limit p50 {:.1}%, max {:.1}%",
                s.robots,
                s.tasks,
                s.instances,
                s.time_limit_s,
                s.feasible,
                s.instances,
                s.first_feasible_ms_p50,
                s.first_feasible_ms_max,
                100.0 * s.gap_p50,
                100.0 * s.gap_max
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let mut solvers = Vec::new();
    for s in &a.solvers {
        let (kind, limit) = match s.trim() {
            "exact" => (SolverKind::Exact, a.exact_limit),
            "mip" => (SolverKind::Mip, a.mip_limit),
            "heuristic" => (SolverKind::Heuristic, a.heuristic_limit.unwrap_or(0.1)),
            other => bail!("unknown solver {other:?} (exact, mip, heuristic)"),
        };
        solvers.push((kind, Limits::seconds(limit)));
    }
    let pb = bar((all.len() * solvers.len()) as u64);
    let report = bench::run(&all, &solvers, |name| {
        pb.set_message(name.to_string());
        pb.inc(1)
    });
    pb.finish_and_clear();
    if a.json {
        let per: serde_json::Map<String, serde_json::Value> = report
            .solvers
            .iter()
            .map(|s| {
                (
                    s.solver.clone(),
                    serde_json::to_value(s).expect("stats serialise"),
                )
            })
            .collect();
        let out = serde_json::json!({
            "instances": report.instances,
            "solvers": per,
            "disagreements": report.disagreement_details,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "{:<10} {:>7} {:>9} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
            "solver",
            "limit_s",
            "decided",
            "total",
            "optimal",
            "infeas",
            "p50_ms",
            "p99_ms",
            "max_ms",
            "disagree"
        );
        for s in &report.solvers {
            println!(
                "{:<10} {:>7} {:>8.1}% {:>8} {:>9} {:>9} {:>9.2} {:>9.2} {:>9.2} {:>9}",
                s.solver,
                s.time_limit_s,
                100.0 * s.decided as f64 / s.total.max(1) as f64,
                s.total,
                s.optimal,
                s.infeasible,
                s.p50_ms,
                s.p99_ms,
                s.max_ms,
                s.disagreements
            );
        }
        for d in &report.disagreement_details {
            println!("DISAGREEMENT {d}");
        }
    }
    Ok(if report.disagreement_details.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
