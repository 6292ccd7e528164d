//! The solvers against each other and against brute force on small seeded random instances.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use umr_schedule::{solve, Instance, Limits, Objective, Robot, SolverKind, Status, Task};

/// A random instance: `n` tasks on a line of 5 locations (so travel times are shortest paths).
fn random(seed: u64, n: usize, robots: usize, horizon: i64) -> Instance {
    random_shaped(seed, n, robots, horizon, false)
}

/// With `wide`: a third ASAP ([0, horizon]), the rest windows of a quarter to the whole horizon
/// (the shape of the wide-window benchmark set: mostly feasible, many orders to compare).
fn random_shaped(seed: u64, n: usize, robots: usize, horizon: i64, wide: bool) -> Instance {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pos: Vec<i64> = (0..5).map(|_| rng.random_range(0..300)).collect();
    let travel_s = pos
        .iter()
        .map(|a| pos.iter().map(|b| (a - b).abs()).collect())
        .collect();
    let tasks = (0..n)
        .map(|k| {
            let (start, end) = (rng.random_range(0..5), rng.random_range(0..5));
            let a = rng.random_range(0..=horizon);
            let b = if wide {
                if rng.random_range(0..3) == 0 {
                    (0, horizon)
                } else {
                    (a, a + rng.random_range(horizon / 4..=horizon))
                }
            } else if rng.random_bool(0.3) {
                (a, a)
            } else {
                let b = rng.random_range(0..=horizon);
                (a.min(b), a.max(b))
            };
            Task {
                id: format!("t{k}"),
                window_s: [b.0, b.1],
                // A duration includes the drive from start to end.
                duration_s: rng.random_range(60..=900) + (pos[start] - pos[end]).abs(),
                start,
                end,
                fixed: None,
            }
        })
        .collect();
    let robots = (robots > 0).then(|| {
        (0..robots)
            .map(|r| Robot {
                id: format!("r{r}"),
                location: rng.random_range(0..5),
                available_s: rng.random_range(0..300),
                battery: None,
            })
            .collect()
    });
    Instance {
        name: Some(format!("rand-{seed}")),
        locations: (0..5).map(|k| format!("L{k}")).collect(),
        travel_s,
        robots,
        tasks,
        objective: Objective::SumStart,
    }
}

/// The objective of robot-less or robot sequences, timed directly from the definitions (each
/// task as early as possible; a fixed task exactly at its time, on its robot).
fn time_sequence(inst: &Instance, robot: Option<&Robot>, seq: &[usize]) -> Option<i64> {
    let (mut at, mut free) = match robot {
        Some(r) => (Some(r.location), r.available_s),
        None => (None, i64::MIN),
    };
    let (mut sum, mut travel) = (0, 0);
    for &i in seq {
        let t = &inst.tasks[i];
        let mut window = t.window_s;
        if let Some(f) = &t.fixed {
            if robot.is_none_or(|r| r.id != f.robot) {
                return None;
            }
            window = [f.start_s, f.start_s];
        }
        let drive = at.map_or(0, |a| inst.travel_s[a][t.start]);
        let start = (free + drive).max(window[0]);
        if start > window[1] {
            return None;
        }
        sum += start;
        travel += drive;
        free = start + t.duration_s;
        at = Some(t.end);
    }
    Some(match inst.objective {
        Objective::SumStart => sum,
        Objective::Travel => travel,
        Objective::Feasible => 0,
    })
}

fn best_permutation(
    inst: &Instance,
    robot: Option<&Robot>,
    tasks: &mut Vec<usize>,
    k: usize,
) -> Option<i64> {
    if k == tasks.len() {
        return time_sequence(inst, robot, tasks);
    }
    let mut best: Option<i64> = None;
    for j in k..tasks.len() {
        tasks.swap(k, j);
        if let Some(c) = best_permutation(inst, robot, tasks, k + 1) {
            best = Some(best.map_or(c, |b: i64| b.min(c)));
        }
        tasks.swap(k, j);
    }
    best
}

/// Every assignment of tasks to robots and every order on each.
fn brute_force(inst: &Instance) -> Option<i64> {
    let n = inst.tasks.len();
    let robots: Vec<Option<&Robot>> = match &inst.robots {
        Some(rs) => rs.iter().map(Some).collect(),
        None => vec![None],
    };
    let nr = robots.len();
    let mut best: Option<i64> = None;
    for code in 0..nr.pow(n as u32) {
        let mut c = code;
        let mut parts = vec![Vec::new(); nr];
        for i in 0..n {
            parts[c % nr].push(i);
            c /= nr;
        }
        let mut total = Some(0);
        for (r, part) in parts.iter_mut().enumerate() {
            total = match (total, best_permutation(inst, robots[r], part, 0)) {
                (Some(t), Some(x)) => Some(t + x),
                _ => None,
            };
        }
        if let Some(t) = total {
            best = Some(best.map_or(t, |b: i64| b.min(t)));
        }
    }
    best
}

#[test]
fn exact_matches_brute_force_on_tiny_instances() {
    let mut feasible = 0;
    for seed in 0..150u64 {
        let robots = (seed % 3) as usize; // batch, one robot, two robots
        let n = if robots == 2 { 5 } else { 6 };
        let inst = random(seed, n, robots, 3000);
        let sol = solve(&inst, SolverKind::Exact, Limits::seconds(10.0)).unwrap();
        let want = brute_force(&inst);
        assert_eq!(sol.objective, want, "seed {seed}");
        assert_eq!(
            sol.status,
            if want.is_some() {
                Status::Optimal
            } else {
                Status::Infeasible
            },
            "seed {seed}"
        );
        feasible += want.is_some() as usize;
    }
    // The set must exercise both answers.
    assert!(
        feasible > 20 && feasible < 130,
        "{feasible} feasible of 150"
    );
}

#[test]
fn exact_and_mip_agree_on_small_random_instances() {
    let mut decided = 0;
    for seed in 1000..1300u64 {
        let robots = (seed % 3) as usize;
        let n = 6 + (seed % 4) as usize;
        let mut inst = random(seed, n, robots, 4000);
        if seed % 5 == 0 {
            inst.objective = Objective::Feasible;
        }
        decided += exact_and_mip_agree(&inst, seed) as usize;
    }
    assert!(decided >= 290, "the MIP decided only {decided} of 300");
}

/// Both decide the same, or the MIP is undecided with no better schedule. True if it decided.
fn exact_and_mip_agree(inst: &Instance, seed: u64) -> bool {
    let exact = solve(inst, SolverKind::Exact, Limits::seconds(10.0)).unwrap();
    assert!(exact.status.decided(), "seed {seed}: exact undecided");
    let mip = solve(inst, SolverKind::Mip, Limits::seconds(2.0)).unwrap();
    if mip.status.decided() {
        assert_eq!(mip.status, exact.status, "seed {seed}");
        assert_eq!(mip.objective, exact.objective, "seed {seed}");
        return true;
    }
    if let Some(o) = mip.objective {
        let best = exact.objective.expect("the MIP's schedule is feasible");
        assert!(
            o >= best,
            "seed {seed}: MIP schedule {o} beats the optimum {best}"
        );
    }
    false
}

fn expect_brute_force(inst: &Instance, sol: &umr_schedule::Solution, what: &str) {
    let want = brute_force(inst);
    assert_eq!(sol.objective, want, "{what}");
    let status = if want.is_some() {
        Status::Optimal
    } else {
        Status::Infeasible
    };
    assert_eq!(sol.status, status, "{what}");
}

#[test]
fn exact_matches_brute_force_on_wide_windows_objectives_and_robots() {
    let mut feasible = 0;
    let mut total = 0;
    for seed in 2000..2240u64 {
        let robots = (seed % 4) as usize; // batch, one, two or three robots
        let n = [7, 7, 6, 5][robots];
        let mut inst = random_shaped(seed, n, robots, 2500, true);
        inst.objective = match seed % 5 {
            0 => Objective::Travel,
            1 => Objective::Feasible,
            _ => Objective::SumStart,
        };
        // Now and then a task already fixed to a robot (the one it is executing).
        if robots > 0 && seed % 3 == 0 {
            let r = (seed as usize / 3) % robots;
            let t = &mut inst.tasks[0];
            t.window_s = [t.window_s[0], t.window_s[0] + 200];
            t.fixed = Some(umr_schedule::Fixed {
                robot: format!("r{r}"),
                start_s: t.window_s[0] + 100,
            });
        }
        let sol = solve(&inst, SolverKind::Exact, Limits::seconds(10.0)).unwrap();
        expect_brute_force(&inst, &sol, &format!("seed {seed}"));
        feasible += sol.objective.is_some() as usize;
        total += 1;
    }
    // Mostly feasible, as the wide set is, but both answers occur.
    assert!(
        feasible > total / 2 && feasible < total,
        "{feasible} feasible of {total}"
    );
}

#[test]
fn exact_and_mip_agree_on_wide_windows() {
    let mut decided = 0;
    for seed in 3000..3100u64 {
        let robots = (seed % 3) as usize;
        let n = 7 + (seed % 2) as usize;
        let inst = random_shaped(seed, n, robots, 3000, true);
        decided += exact_and_mip_agree(&inst, seed) as usize;
    }
    assert!(decided >= 80, "the MIP decided only {decided} of 100");
}
