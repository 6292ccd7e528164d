//! The benchmark without the CLI (stand-in floor only): `cargo run --release -p umr-schedule
//! --example paper_bench -- [paper|uniform|wide|scale] [count] [tasks|robots,tasks] [solvers]`.
//! `umr schedule bench` is the same code with the map's floor when it is there.
use umr_schedule::gen::{self, SetSpec, Windows};
use umr_schedule::{bench, Limits, SolverKind};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let set = args.get(1).map(String::as_str).unwrap_or("paper");
    let count: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let table = gen::standin_floor();
    if set == "scale" {
        let (r, n) = args[3].split_once(',').expect("ROBOTS,TASKS");
        let spec = SetSpec::scale(r.parse().unwrap(), n.parse().unwrap());
        let all: Vec<_> = (0..count)
            .map(|k| gen::instance(&table, spec, 1, k))
            .collect();
        let s = bench::scale(&all, Limits::seconds(1.0), || {});
        println!("{}", serde_json::to_string_pretty(&s).unwrap());
        return;
    }
    let windows = match set {
        "uniform" => Windows::Uniform,
        "wide" => Windows::Wide,
        _ => Windows::Mixed,
    };
    let mut spec = SetSpec::paper(windows);
    spec.tasks = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(15);
    let solvers: Vec<(SolverKind, Limits)> = args
        .get(4)
        .map(String::as_str)
        .unwrap_or("exact,mip,heuristic")
        .split(',')
        .map(|s| match s {
            "exact" => (SolverKind::Exact, Limits::seconds(10.0)),
            "mip" => (SolverKind::Mip, Limits::seconds(2.0)),
            _ => (SolverKind::Heuristic, Limits::seconds(0.1)),
        })
        .collect();
    let all: Vec<_> = (0..count)
        .map(|k| gen::instance(&table, spec, 1, k))
        .collect();
    let mut done = 0;
    let r = bench::run(&all, &solvers, |_| {
        done += 1;
        if done % 200 == 0 {
            eprintln!("{done}");
        }
    });
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
}
