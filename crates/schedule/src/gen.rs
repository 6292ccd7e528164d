//! Seeded benchmark instances: the paper's (15 tasks, durations 2–30 min, a 4-hour horizon,
//! locations among 88 offices), a wide-window set, and multi-robot scale sets.
//!
//! Instance k of a set depends only on (seed, k), so any count gives the same first instances.
//! Each instance carries only the locations its tasks and robots use, with their travel times.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::problem::{Instance, Objective, Robot, Task};

/// Travel seconds between named locations (the map's oracle, or the stand-in floor).
#[derive(Clone, Debug)]
pub struct TravelTable {
    pub names: Vec<String>,
    pub travel_s: Vec<Vec<i64>>,
}

/// The stand-in floor used when no map is given: 88 offices evenly spaced along a rectangular
/// corridor loop of 300 m (120 m × 30 m), named "7001".."7088"; travel between two offices is
/// the shorter way round the loop at 0.8 m/s plus 20 s to leave and enter the rooms, rounded up.
/// (Same size as the paper's floor; times 24–208 s.)
pub fn standin_floor() -> TravelTable {
    const N: usize = 88;
    const LOOP_M: f64 = 300.0;
    const SPEED: f64 = 0.8;
    let names = (1..=N).map(|k| format!("7{k:03}")).collect();
    let travel_s = (0..N)
        .map(|a| {
            (0..N)
                .map(|b| {
                    if a == b {
                        return 0;
                    }
                    let along = (a as f64 - b as f64).abs() * LOOP_M / N as f64;
                    let d = along.min(LOOP_M - along);
                    (d / SPEED + 20.0).ceil() as i64
                })
                .collect()
        })
        .collect();
    TravelTable { names, travel_s }
}

/// How request windows are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Windows {
    /// The paper set: 20% "as soon as possible" ([request time, horizon end], the request time
    /// uniform in the horizon), 20% exact times ([t, t]), 60% windows with both ends uniform in
    /// the horizon.
    Mixed,
    /// Both window ends uniform in the horizon (the shape of the outside study).
    Uniform,
    /// Wide: one third ASAP ([0, horizon]), the rest windows of 1–4 h starting uniformly in
    /// [0, horizon − 1 h] (they may end after the horizon). Mostly feasible.
    Wide,
}

impl Windows {
    pub fn name(self) -> &'static str {
        match self {
            Windows::Mixed => "paper",
            Windows::Uniform => "uniform",
            Windows::Wide => "wide",
        }
    }
}

/// The shape of a generated set.
#[derive(Clone, Copy, Debug)]
pub struct SetSpec {
    pub windows: Windows,
    pub tasks: usize,
    /// 0: the paper's batch form (no robots).
    pub robots: usize,
    pub horizon_s: i64,
}

impl SetSpec {
    /// The paper's benchmark: 15 tasks, one robot in batch form, a 4-hour horizon.
    pub fn paper(windows: Windows) -> SetSpec {
        SetSpec {
            windows,
            tasks: 15,
            robots: 0,
            horizon_s: 4 * 3600,
        }
    }

    /// Several robots and many tasks; the horizon grows so each robot has about the paper's
    /// load (15 tasks per 4 hours).
    pub fn scale(robots: usize, tasks: usize) -> SetSpec {
        let per_robot = tasks as f64 / robots.max(1) as f64;
        let horizon_s = ((4.0 * 3600.0) * (per_robot / 15.0).max(1.0)).round() as i64;
        SetSpec {
            windows: Windows::Wide,
            tasks,
            robots,
            horizon_s,
        }
    }
}

/// Durations: uniform in [2, 30] minutes (seconds resolution).
pub const DURATION_S: (i64, i64) = (120, 1800);

/// Instance `index` of the set `spec` from `seed`, with locations from `table`.
pub fn instance(table: &TravelTable, spec: SetSpec, seed: u64, index: usize) -> Instance {
    let mut rng =
        ChaCha8Rng::seed_from_u64(seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let h = spec.horizon_s;
    let offices = table.names.len();
    let mut used: Vec<usize> = Vec::new();
    let local = |office: usize, used: &mut Vec<usize>| match used.iter().position(|&u| u == office)
    {
        Some(k) => k,
        None => {
            used.push(office);
            used.len() - 1
        }
    };
    let mut tasks = Vec::with_capacity(spec.tasks);
    for k in 0..spec.tasks {
        let from = rng.random_range(0..offices);
        // Two thirds stay in one office (go to a room, deliver a message), one third move
        // between two (transport, escort), whose duration then includes that drive.
        let to = if rng.random_bool(2.0 / 3.0) {
            from
        } else {
            rng.random_range(0..offices)
        };
        let mut duration = rng.random_range(DURATION_S.0..=DURATION_S.1);
        duration = duration.max(table.travel_s[from][to] + 60);
        let window = match spec.windows {
            Windows::Uniform => sorted(rng.random_range(0..=h), rng.random_range(0..=h)),
            Windows::Mixed => match rng.random_range(0..10) {
                0 | 1 => [rng.random_range(0..=h), h],
                2 | 3 => {
                    let t = rng.random_range(0..=h);
                    [t, t]
                }
                _ => sorted(rng.random_range(0..=h), rng.random_range(0..=h)),
            },
            Windows::Wide => {
                if rng.random_range(0..3) == 0 {
                    [0, h]
                } else {
                    let w = rng.random_range(3600..=4 * 3600);
                    let s = rng.random_range(0..=(h - 3600).max(0));
                    [s, s + w]
                }
            }
        };
        let (start, end) = (local(from, &mut used), local(to, &mut used));
        tasks.push(Task {
            id: format!("t{k}"),
            window_s: window,
            duration_s: duration,
            start,
            end,
            fixed: None,
        });
    }
    let robots = (spec.robots > 0).then(|| {
        (0..spec.robots)
            .map(|r| {
                let office = rng.random_range(0..offices);
                Robot {
                    id: format!("r{r}"),
                    location: local(office, &mut used),
                    available_s: 0,
                    battery: None,
                }
            })
            .collect()
    });
    let travel_s = used
        .iter()
        .map(|&a| used.iter().map(|&b| table.travel_s[a][b]).collect())
        .collect();
    Instance {
        name: Some(format!("{}-{index:04}", spec.windows.name())),
        locations: used.iter().map(|&u| table.names[u].clone()).collect(),
        travel_s,
        robots,
        tasks,
        objective: Objective::SumStart,
    }
}

fn sorted(a: i64, b: i64) -> [i64; 2] {
    [a.min(b), a.max(b)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instances_are_seeded_valid_and_shaped() {
        let t = standin_floor();
        assert_eq!(t.names.len(), 88);
        let a = instance(&t, SetSpec::paper(Windows::Mixed), 7, 3);
        assert_eq!(a, instance(&t, SetSpec::paper(Windows::Mixed), 7, 3));
        assert_ne!(a, instance(&t, SetSpec::paper(Windows::Mixed), 7, 4));
        let p = a.validate().unwrap();
        assert_eq!(p.n, 15);
        assert!(p.batch);
        assert!(a
            .tasks
            .iter()
            .all(|t| (120..=1800).contains(&t.duration_s) || t.start != t.end));
        assert!(a
            .tasks
            .iter()
            .all(|t| t.window_s[0] >= 0 && t.window_s[1] <= 14400));
        let s = instance(&t, SetSpec::scale(3, 45), 1, 0);
        assert_eq!(s.robots.as_ref().unwrap().len(), 3);
        assert!(s.validate().is_ok());
    }
}
