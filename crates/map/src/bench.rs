//! The map benchmark behind `umr map bench` (and `cargo run --release -p umr-map --example
//! bench`, which builds only this crate): map loading, roadmap building, the all-pairs
//! travel-time table, single path queries (named-to-named and pose-to-pose, across floors)
//! against the full whole-building search, and oracle lookups. Wall-clock medians and p99s,
//! with the machine's load average, since figures on a shared machine grow with its load.

use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

use crate::model::Building;
use crate::plan::{NavMap, Path as PlannedPath, Place, PlanError, PlannerConfig};
use crate::search::Search;
use crate::travel::{TravelTimes, UnknownLocation};
use crate::MapError;

/// What to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BenchOptions {
    /// Single path queries of each kind (named pairs, free poses).
    pub queries: usize,
    /// Repetitions of the all-pairs computation.
    pub repeats: usize,
    /// Of the named queries, how many are also run with the full search for comparison.
    pub reference_queries: usize,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            queries: 2000,
            repeats: 10,
            reference_queries: 300,
        }
    }
}

/// Why the benchmark stopped.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Map(#[from] MapError),
    #[error("planning failed: {0}")]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Location(#[from] UnknownLocation),
    #[error("the map has no named locations to query")]
    NoLocations,
}

/// A small deterministic generator so the queries are the same every run.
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

    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// CPU time of this process (all threads) so far, seconds — Linux only (`/proc/self/stat`).
fn cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // The kernel's USER_HZ is 100 on every Linux configuration Rust supports.
    Some(ticks / 100.0)
}

/// CPU time this thread has used: unlike wall-clock time it does not grow while the thread
/// waits for a core, so per-query figures on a busy machine stay meaningful.
#[cfg(unix)]
fn thread_cpu() -> Option<Duration> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec we pass; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then(|| Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32))
}

#[cfg(not(unix))]
fn thread_cpu() -> Option<Duration> {
    None
}

/// Times `f`: (wall clock, this thread's CPU time if known).
fn timed<T>(f: impl FnOnce() -> T) -> (T, Duration, Option<Duration>) {
    let c0 = thread_cpu();
    let t = Instant::now();
    let out = f();
    let wall = t.elapsed();
    let cpu = c0.zip(thread_cpu()).map(|(a, b)| b.saturating_sub(a));
    (out, wall, cpu)
}

/// "; on-CPU median …, p99 …" of per-query thread CPU times, when the clock is known.
fn cpu_summary(samples: &mut [Option<Duration>]) -> String {
    let mut known: Vec<Duration> = samples.iter().flatten().copied().collect();
    if known.len() != samples.len() || known.is_empty() {
        return String::new();
    }
    known.sort();
    format!(
        "; on-CPU median {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        ms(percentile(&known, 0.5)),
        ms(percentile(&known, 0.99)),
        ms(*known.last().expect("non-empty"))
    )
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn percentile(sorted: &[Duration], q: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// "median …, p99 …, max …" of unsorted wall-clock samples.
fn summary(samples: &mut [Duration]) -> String {
    samples.sort();
    format!(
        "wall median {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        ms(percentile(samples, 0.5)),
        ms(percentile(samples, 0.99)),
        ms(*samples.last().expect("non-empty"))
    )
}

fn cpu_per(cpu0: Option<f64>, n: usize) -> String {
    cpu0.zip(cpu_s()).map_or("n/a".to_string(), |(a, b)| {
        format!("{:.3}", (b - a) / n.max(1) as f64 * 1e3)
    })
}

/// Runs the benchmark on the map file `file` and returns its report, one figure per line.
pub fn run(file: &Path, opts: &BenchOptions) -> Result<String, BenchError> {
    let mut o = String::new();
    let config = PlannerConfig::default();
    let t = Instant::now();
    let loaded = crate::load_with(file, &config)?;
    let load_t = t.elapsed();
    let b = loaded.building;
    let t = Instant::now();
    let nav = NavMap::build(&b, &config);
    let build_t = t.elapsed();
    header(&mut o, file, &nav, load_t, build_t);
    let times = all_pairs(&mut o, &nav, opts.repeats)?;
    let names: Vec<String> = times.names().to_vec();
    let n = names.len();
    let mut rng = SplitMix(7);
    let named: Vec<(String, String)> = (0..opts.queries)
        .map(|_| (names[rng.below(n)].clone(), names[rng.below(n)].clone()))
        .collect();
    if !named.is_empty() {
        let paths = named_queries(&mut o, &nav, &times, &named)?;
        reference_queries(&mut o, &nav, &named, &paths, opts.reference_queries)?;
    }
    pose_queries(&mut o, &b, &nav, &mut rng, opts.queries);
    oracle_lookups(&mut o, &b, &times, &names)?;
    Ok(o)
}

/// The map, the build kind, the machine's load, and the load and build times.
fn header(o: &mut String, file: &Path, nav: &NavMap, load_t: Duration, build_t: Duration) {
    let (nodes, edges) = nav.roadmap_size();
    let _ = writeln!(o, "map {}", file.display());
    if cfg!(debug_assertions) {
        let _ = writeln!(
            o,
            "  warning: debug build; benchmark figures need `--release`"
        );
    }
    if let Ok(load) = std::fs::read_to_string("/proc/loadavg") {
        let one_min = load.split_whitespace().next().unwrap_or("?");
        let _ = writeln!(
            o,
            "  machine: {} CPU(s), load average {one_min} (wall-clock figures grow with load)",
            std::thread::available_parallelism().map_or(0, |n| n.get())
        );
    }
    let _ = writeln!(
        o,
        "  load + validate (incl. grids and reachability): {:.1} ms",
        ms(load_t)
    );
    let _ = writeln!(
        o,
        "  build grids + roadmap + search index: {:.1} ms ({nodes} nodes, {edges} directed edges, {} dead-end rooms)",
        ms(build_t),
        nav.pocket_count()
    );
}

/// The all-pairs travel-time table, computed `repeats` times; returns the last.
fn all_pairs(o: &mut String, nav: &NavMap, repeats: usize) -> Result<TravelTimes, BenchError> {
    let mut all_pairs = Vec::new();
    let mut times = None;
    let cpu0 = cpu_s();
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let tt = TravelTimes::compute(nav);
        all_pairs.push(t.elapsed());
        times = Some(tt);
    }
    let times = times.expect("at least one repeat");
    let runs = all_pairs.len();
    let cpu = cpu_per(cpu0, runs);
    all_pairs.sort();
    let n = times.names().len();
    if n == 0 {
        return Err(BenchError::NoLocations);
    }
    let _ = writeln!(
        o,
        "  all-pairs travel times, {n} locations ({} pairs): wall median {:.1} ms, max {:.1} ms over {runs} runs; CPU {cpu} ms per run",
        n * n,
        ms(percentile(&all_pairs, 0.5)),
        ms(*all_pairs.last().expect("non-empty")),
    );
    Ok(times)
}

/// Named-to-named queries with the fast search, and how the oracle's times compare with the
/// smoothed paths'. Returns the paths.
fn named_queries(
    o: &mut String,
    nav: &NavMap,
    times: &TravelTimes,
    named: &[(String, String)],
) -> Result<Vec<PlannedPath>, BenchError> {
    // One untimed query first: the search's per-thread buffers are allocated once.
    let _ = nav.plan_between(&named[0].0, &named[0].1);
    let mut samples = Vec::with_capacity(named.len());
    let mut cpu_samples = Vec::with_capacity(named.len());
    let (mut ratio_sum, mut ratio_max, mut counted) = (0.0, 0.0f64, 0usize);
    let mut paths = Vec::with_capacity(named.len());
    for (a, c) in named {
        let (path, wall, cpu) = timed(|| nav.plan_between(a, c));
        samples.push(wall);
        cpu_samples.push(cpu);
        paths.push(path?);
    }
    for ((a, c), path) in named.iter().zip(&paths) {
        let oracle = times.time_s(a, c)?;
        if path.travel_time_s > 1.0 {
            let r = oracle / path.travel_time_s;
            ratio_sum += r;
            ratio_max = ratio_max.max(r);
            counted += 1;
        }
    }
    let cross = named
        .iter()
        .filter(|(a, c)| nav.place(a).ok().map(|p| p.floor) != nav.place(c).ok().map(|p| p.floor))
        .count();
    let _ = writeln!(
        o,
        "  single path query, named to named (plan_between, {} random pairs, {cross} across floors): {}{}",
        samples.len(),
        summary(&mut samples),
        cpu_summary(&mut cpu_samples)
    );
    if counted > 0 {
        let _ = writeln!(
            o,
            "  oracle time / smoothed path time: mean {:.4}, max {:.4}",
            ratio_sum / counted as f64,
            ratio_max
        );
    }
    Ok(paths)
}

/// The first `limit` named queries again with the full whole-building search, and how much
/// longer the fast search's paths are.
fn reference_queries(
    o: &mut String,
    nav: &NavMap,
    named: &[(String, String)],
    paths: &[PlannedPath],
    limit: usize,
) -> Result<(), BenchError> {
    let k = limit.min(named.len());
    if k == 0 {
        return Ok(());
    }
    let mut ref_samples = Vec::with_capacity(k);
    let mut ref_cpu = Vec::with_capacity(k);
    let (mut worst, mut sum, mut counted) = (0.0f64, 0.0, 0usize);
    for ((a, c), fast) in named.iter().zip(paths).take(k) {
        let (pa, pc) = (nav.place(a)?, nav.place(c)?);
        let (reference, wall, cpu) = timed(|| nav.plan_with(pa, pc, &[], Search::Reference));
        let reference = reference?;
        ref_samples.push(wall);
        ref_cpu.push(cpu);
        if reference.travel_time_s > 1.0 {
            let r = fast.travel_time_s / reference.travel_time_s;
            worst = worst.max(r);
            sum += r;
            counted += 1;
        }
    }
    let _ = writeln!(
        o,
        "  the same queries with the full search (Search::Reference, first {k}): {}{}",
        summary(&mut ref_samples),
        cpu_summary(&mut ref_cpu)
    );
    let _ = writeln!(
        o,
        "  fast / full search travel time ({counted} pairs of distinct places): mean {:.5}, max {:.5}",
        sum / counted.max(1) as f64,
        worst
    );
    Ok(())
}

/// Pose to pose: random free points reachable from the first dock, on any floor.
fn pose_queries(o: &mut String, b: &Building, nav: &NavMap, rng: &mut SplitMix, queries: usize) {
    let levels: Vec<i32> = b.floors.iter().map(|f| f.level).collect();
    let bounds = nav.bounds();
    let dock = b.docks().next().map(|d| (d.floor, d.pose.point()));
    let (Some((dock_floor, dock_at)), Some(r)) = (dock, bounds) else {
        return;
    };
    let reach = nav.reachable_from(dock_floor, dock_at);
    let mut poses: Vec<Place> = Vec::new();
    let mut tries = 0usize;
    while poses.len() < 2 * queries && tries < 200 * queries.max(1) {
        tries += 1;
        let level = levels[rng.below(levels.len())];
        let p = crate::Point::new(
            r.min.x + rng.unit() * r.width(),
            r.min.y + rng.unit() * r.height(),
        );
        if nav.is_traversable(level, p) && reach.contains(level, p) {
            poses.push(Place {
                floor: level,
                at: p,
            });
        }
    }
    let mut samples = Vec::with_capacity(poses.len() / 2);
    let mut cpu_samples = Vec::with_capacity(poses.len() / 2);
    let (mut failed, mut cross) = (0usize, 0usize);
    for w in poses.chunks_exact(2) {
        let (found, wall, cpu) = timed(|| nav.plan(w[0], w[1]));
        samples.push(wall);
        cpu_samples.push(cpu);
        failed += usize::from(found.is_err());
        cross += usize::from(w[0].floor != w[1].floor);
    }
    if !samples.is_empty() {
        let _ = writeln!(
            o,
            "  single path query, pose to pose (plan, {} random pairs of free poses, {cross} across floors, {failed} without a path): {}{}",
            samples.len(),
            summary(&mut samples),
            cpu_summary(&mut cpu_samples)
        );
    }
}

/// A million oracle lookups, and the travel matrix of the floor with the most offices.
fn oracle_lookups(
    o: &mut String,
    b: &Building,
    times: &TravelTimes,
    names: &[String],
) -> Result<(), BenchError> {
    let n = names.len();
    let t = Instant::now();
    let mut sink = 0.0;
    let lookups = 1_000_000;
    for k in 0..lookups {
        sink += times.time_s(&names[k % n], &names[(k * 7 + 3) % n])?;
    }
    let look_t = t.elapsed();
    let _ = writeln!(
        o,
        "  oracle lookup time_s(a, b): {:.3} µs each (checksum {sink:.0})",
        look_t.as_secs_f64() * 1e6 / lookups as f64
    );
    if let Some(level) = b
        .floors
        .iter()
        .map(|f| f.level)
        .max_by_key(|&l| b.offices(l).len())
    {
        let offices: Vec<&str> = b.offices(level).iter().map(|l| l.name.as_str()).collect();
        if !offices.is_empty() {
            let t = Instant::now();
            let m = times.travel_matrix(&offices)?;
            let _ = writeln!(
                o,
                "  travel_matrix of the {} offices of floor {level}: {:.3} ms",
                m.len(),
                ms(t.elapsed())
            );
        }
    }
    Ok(())
}
