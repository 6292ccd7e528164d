//! Travel times between the map's named locations, in whole seconds, and the nearest named
//! location to a pose (where a robot "is" for the scheduler).
//!
//! The map gives each trip its driving length and the seconds that do not depend on the speed
//! (elevator waits and rides); at the planner's nominal speed that is the nominal table. A robot's
//! travel-time fit (`duration = intercept + distance / speed`, from the KBase's record of its
//! navigation legs) turns the same lengths into that robot's table ([`TravelTable::calibrated`]);
//! [`Calibration`] keeps one table per robot.
//!
//! The scheduling agent plans on these tables and the executing manager times each robot's
//! departure by them: both depend on this crate, neither on the other.

use std::collections::{BTreeMap, HashMap};

use umr_msgs::kbase::{FitLegs, FitMethod, TravelFit};

/// A location's floor and position, for finding the one nearest a robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spot {
    pub floor: i32,
    pub x: f64,
    pub y: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TravelTable {
    names: Vec<String>,
    index: HashMap<String, usize>,
    spots: Vec<Spot>,
    /// Seconds, row = from.
    secs: Vec<Vec<i64>>,
    /// Driving metres of each trip, row = from.
    length_m: Vec<Vec<f64>>,
    /// Seconds of each trip that do not depend on the driving speed (elevators), row = from.
    fixed_s: Vec<Vec<f64>>,
    nominal_speed_mps: f64,
}

impl TravelTable {
    /// `secs[i][j]` is the drive from `names[i]` to `names[j]`, at a nominal 1 m/s on one floor
    /// (each trip's length in metres is its seconds; nothing else takes time).
    pub fn new(names: Vec<String>, spots: Vec<Spot>, secs: Vec<Vec<i64>>) -> TravelTable {
        let length_m = secs
            .iter()
            .map(|r| r.iter().map(|&s| s as f64).collect())
            .collect();
        let fixed_s = vec![vec![0.0; names.len()]; names.len()];
        Self::with_lengths(names, spots, secs, length_m, fixed_s, 1.0)
    }

    /// A table with each trip's driving length and speed-independent seconds, at the nominal
    /// speed that `secs` assume.
    pub fn with_lengths(
        names: Vec<String>,
        spots: Vec<Spot>,
        secs: Vec<Vec<i64>>,
        length_m: Vec<Vec<f64>>,
        fixed_s: Vec<Vec<f64>>,
        nominal_speed_mps: f64,
    ) -> TravelTable {
        let n = names.len();
        assert_eq!(n, spots.len(), "one spot per location");
        for m in [&length_m, &fixed_s] {
            assert!(
                m.len() == n && m.iter().all(|r| r.len() == n),
                "a square matrix over the locations"
            );
        }
        assert!(
            secs.len() == n && secs.iter().all(|r| r.len() == n),
            "a square matrix over the locations"
        );
        assert!(nominal_speed_mps > 0.0, "a positive nominal speed");
        let index = names
            .iter()
            .enumerate()
            .map(|(i, n)| (n.clone(), i))
            .collect();
        TravelTable {
            names,
            index,
            spots,
            secs,
            length_m,
            fixed_s,
            nominal_speed_mps,
        }
    }

    /// The speed the nominal table assumes, m/s (the fallback of a fit without history).
    pub fn nominal_speed_mps(&self) -> f64 {
        self.nominal_speed_mps
    }

    /// Driving metres from `from` to `to`.
    pub fn length_m(&self, from: usize, to: usize) -> f64 {
        self.length_m[from][to]
    }

    /// This table as a robot with travel-time model `fit` drives it: each trip takes its
    /// speed-independent seconds plus `intercept + length / speed` (the intercept never below
    /// 0), rounded up; then every entry is shortened to the quickest chain of trips, so the
    /// table stays a shortest-path metric (the solvers rely on the triangle inequality). A
    /// nominal fit leaves the table as it is.
    pub fn calibrated(&self, fit: &TravelFit) -> TravelTable {
        let usable = fit.method == FitMethod::TheilSen
            && fit.speed_mps.is_finite()
            && fit.speed_mps > 0.0
            && fit.intercept_s.is_finite();
        if !usable {
            return self.clone();
        }
        let n = self.names.len();
        let intercept = fit.intercept_s.max(0.0);
        let mut secs = vec![vec![0i64; n]; n];
        for (i, row) in secs.iter_mut().enumerate() {
            for (j, s) in row.iter_mut().enumerate() {
                if i == j {
                    continue;
                }
                let (len, fixed) = (self.length_m[i][j], self.fixed_s[i][j]);
                *s = if len.is_finite() && fixed.is_finite() {
                    (fixed + intercept + len / fit.speed_mps).ceil() as i64
                } else {
                    self.secs[i][j]
                };
            }
        }
        for k in 0..n {
            let through = secs[k].clone();
            for row in secs.iter_mut() {
                let ik = row[k];
                for (s, &kj) in row.iter_mut().zip(&through) {
                    *s = (*s).min(ik.saturating_add(kj));
                }
            }
        }
        let mut t = self.clone();
        t.secs = secs;
        t
    }

    /// The entry-wise slowest of `tables` (all over the same locations): a shortest-path metric
    /// again, since the maximum of metrics is one.
    pub fn slowest<'a>(
        first: &TravelTable,
        rest: impl IntoIterator<Item = &'a TravelTable>,
    ) -> TravelTable {
        let mut t = first.clone();
        for o in rest {
            assert_eq!(o.names, t.names, "tables over the same locations");
            for (row, orow) in t.secs.iter_mut().zip(&o.secs) {
                for (s, &os) in row.iter_mut().zip(orow) {
                    *s = (*s).max(os);
                }
            }
        }
        t
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    pub fn index(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }

    pub fn secs(&self, from: usize, to: usize) -> i64 {
        self.secs[from][to]
    }

    pub fn matrix(&self) -> &[Vec<i64>] {
        &self.secs
    }

    /// The table of every named location of a map file, from driveable paths at the planner's
    /// nominal speed (plus elevator rides between floors).
    pub fn from_map(path: &std::path::Path) -> anyhow::Result<TravelTable> {
        let building = umr_map::load(path)
            .map_err(|e| anyhow::anyhow!("cannot load the map {}: {e}", path.display()))?;
        Self::of_building(&building)
    }

    /// [`TravelTable::from_map`] of a map already loaded.
    pub fn of_building(building: &umr_map::Building) -> anyhow::Result<TravelTable> {
        let nav = umr_map::NavMap::build(building, &umr_map::PlannerConfig::default());
        let times = umr_map::TravelTimes::compute(&nav);
        let names: Vec<String> = times.names().to_vec();
        let speed = times.speed_m_s();
        let mut spots = Vec::with_capacity(names.len());
        for n in &names {
            let loc = building
                .location(n)
                .ok_or_else(|| anyhow::anyhow!("travel table names unknown location {n}"))?;
            spots.push(Spot {
                floor: loc.floor,
                x: loc.pose.x,
                y: loc.pose.y,
            });
        }
        let seconds = times
            .travel_matrix(&names)
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let mut length_m = Vec::with_capacity(names.len());
        let mut fixed_s = Vec::with_capacity(names.len());
        for (a, row) in names.iter().zip(&seconds) {
            let mut lens = Vec::with_capacity(names.len());
            let mut fixed = Vec::with_capacity(names.len());
            for (b, &t) in names.iter().zip(row) {
                let len = times.length_m(a, b).map_err(|e| anyhow::anyhow!("{e}"))?;
                lens.push(len);
                fixed.push(if t.is_finite() && len.is_finite() {
                    (t - len / speed).max(0.0)
                } else {
                    t
                });
            }
            length_m.push(lens);
            fixed_s.push(fixed);
        }
        let secs = seconds
            .into_iter()
            .map(|row| row.into_iter().map(|s| s.ceil() as i64).collect())
            .collect();
        Ok(TravelTable::with_lengths(
            names, spots, secs, length_m, fixed_s, speed,
        ))
    }

    /// The named location nearest `(x, y)` on `floor` (any floor's if the floor has none).
    pub fn nearest(&self, floor: i32, x: f64, y: f64) -> Option<usize> {
        let d = |s: &Spot| (s.x - x).powi(2) + (s.y - y).powi(2);
        let on_floor = self
            .spots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.floor == floor)
            .min_by(|a, b| d(a.1).total_cmp(&d(b.1)))
            .map(|(i, _)| i);
        on_floor.or_else(|| {
            self.spots
                .iter()
                .enumerate()
                .min_by(|a, b| d(a.1).total_cmp(&d(b.1)))
                .map(|(i, _)| i)
        })
    }
}

/// One travel table per robot: the map's nominal table, calibrated by the robot's latest fit.
#[derive(Debug, Clone)]
pub struct Calibration {
    nominal: TravelTable,
    fits: BTreeMap<String, TravelFit>,
    tables: BTreeMap<String, TravelTable>,
    slowest: TravelTable,
}

impl Calibration {
    /// A trip must change by more than this many seconds …
    pub const MIN_CHANGE_S: i64 = 1;
    /// … and this fraction of its time for a new fit to replace a robot's table.
    pub const MIN_CHANGE: f64 = 0.02;

    /// Every robot on the nominal table until its fit arrives.
    pub fn new(nominal: TravelTable, robots: &[String]) -> Calibration {
        let tables = robots
            .iter()
            .map(|r| (r.clone(), nominal.clone()))
            .collect();
        Calibration {
            slowest: nominal.clone(),
            nominal,
            fits: BTreeMap::new(),
            tables,
        }
    }

    /// The map's table at its nominal speed.
    pub fn nominal(&self) -> &TravelTable {
        &self.nominal
    }

    /// Robot `robot`'s table (the nominal one for a robot it does not know).
    pub fn robot(&self, robot: &str) -> &TravelTable {
        self.tables.get(robot).unwrap_or(&self.nominal)
    }

    /// The entry-wise slowest table over every robot: what a plan made before the robot is
    /// chosen may rely on.
    pub fn slowest(&self) -> &TravelTable {
        &self.slowest
    }

    /// The entry-wise slowest table of `robots` (the nominal one for none).
    pub fn slowest_of<'a>(&self, robots: impl IntoIterator<Item = &'a str>) -> TravelTable {
        let mut tables = robots.into_iter().map(|r| self.robot(r));
        match tables.next() {
            Some(first) => TravelTable::slowest(first, tables),
            None => self.nominal.clone(),
        }
    }

    /// The fit a robot's table comes from, if one arrived.
    pub fn fit(&self, robot: &str) -> Option<&TravelFit> {
        self.fits.get(robot)
    }

    /// The KBase query that asks for every robot's fit, with the map's nominal speed as the
    /// fallback.
    pub fn request(&self) -> FitLegs {
        FitLegs {
            robot: None,
            nominal_speed_mps: Some(self.nominal.nominal_speed_mps()),
        }
    }

    /// Takes the KBase's fits (robots it does not know are ignored; a robot without a fit in
    /// `fits` keeps its table). A robot's table is replaced only when some trip changes by more
    /// than [`Calibration::MIN_CHANGE_S`] and [`Calibration::MIN_CHANGE`] of its time, so that
    /// every new leg does not move every booking by a second. Returns whether any table
    /// changed.
    pub fn update(&mut self, fits: Vec<TravelFit>) -> bool {
        let mut changed = false;
        for fit in fits {
            let Some(table) = self.tables.get_mut(&fit.robot) else {
                continue;
            };
            let new = self.nominal.calibrated(&fit);
            let material = new
                .secs
                .iter()
                .flatten()
                .zip(table.secs.iter().flatten())
                .any(|(&a, &b)| {
                    let d = (a - b).abs();
                    d > Self::MIN_CHANGE_S && d as f64 > Self::MIN_CHANGE * a.max(b) as f64
                });
            if material {
                *table = new;
                changed = true;
            }
            self.fits.insert(fit.robot.clone(), fit);
        }
        if changed {
            let mut all = self.tables.values();
            self.slowest = match all.next() {
                Some(first) => TravelTable::slowest(first, all),
                None => self.nominal.clone(),
            };
        }
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line() -> TravelTable {
        // Three stops on a line, 10 m apart; the far one needs an elevator (30 s) on the way.
        let spot = |x| Spot {
            floor: 7,
            x,
            y: 0.0,
        };
        let len = vec![
            vec![0.0, 10.0, 20.0],
            vec![10.0, 0.0, 10.0],
            vec![20.0, 10.0, 0.0],
        ];
        let fixed = vec![
            vec![0.0, 0.0, 30.0],
            vec![0.0, 0.0, 30.0],
            vec![30.0, 30.0, 0.0],
        ];
        // At the nominal 0.5 m/s.
        let secs = vec![vec![0, 20, 70], vec![20, 0, 50], vec![70, 50, 0]];
        TravelTable::with_lengths(
            vec!["a".into(), "b".into(), "c".into()],
            vec![spot(0.0), spot(10.0), spot(20.0)],
            secs,
            len,
            fixed,
            0.5,
        )
    }

    fn fit(robot: &str, method: FitMethod, intercept_s: f64, speed_mps: f64) -> TravelFit {
        TravelFit {
            robot: robot.into(),
            method,
            intercept_s,
            speed_mps,
            legs_total: 10,
            legs_used: 10,
            outliers: 0,
            median_abs_error_s: 0.0,
            inlier_rmse_s: 0.0,
            nominal_median_abs_error_s: 0.0,
            note: None,
        }
    }

    #[test]
    fn a_fit_rescales_the_driving_and_keeps_the_elevator_time() {
        let t = line();
        let slow = t.calibrated(&fit("r1", FitMethod::TheilSen, 2.0, 0.25));
        // 2 s + 10 m at 0.25 m/s; the elevator's 30 s do not scale.
        assert_eq!(slow.secs(0, 1), 42);
        assert_eq!(slow.secs(0, 2), 30 + 2 + 80);
        assert_eq!(slow.secs(1, 1), 0);
        // A nominal fit (no history) keeps the map's table.
        assert_eq!(
            t.calibrated(&fit("r1", FitMethod::Nominal, 0.0, 0.5))
                .matrix(),
            t.matrix()
        );
        // A negative intercept is not believed (short trips would take no time).
        let quick = t.calibrated(&fit("r1", FitMethod::TheilSen, -50.0, 1.0));
        assert_eq!(quick.secs(0, 1), 10);
    }

    #[test]
    fn calibrated_tables_keep_the_triangle_inequality() {
        // A large intercept makes one long trip cheaper than two short ones, never the reverse.
        let t = line().calibrated(&fit("r1", FitMethod::TheilSen, 40.0, 1.0));
        let m = t.matrix();
        for a in 0..3 {
            for b in 0..3 {
                for c in 0..3 {
                    assert!(m[a][c] <= m[a][b] + m[b][c], "{a}->{c} via {b}: {m:?}");
                }
            }
        }
    }

    #[test]
    fn calibration_keeps_a_table_per_robot_and_the_slowest_of_them() {
        let robots = vec!["r1".to_string(), "r2".to_string()];
        let mut c = Calibration::new(line(), &robots);
        assert_eq!(c.robot("r1").matrix(), line().matrix());
        assert_eq!(c.request().nominal_speed_mps, Some(0.5));
        assert!(c.update(vec![fit("r1", FitMethod::TheilSen, 0.0, 0.25)]));
        assert_eq!(c.robot("r1").secs(0, 1), 40);
        assert_eq!(c.robot("r2").secs(0, 1), 20);
        assert_eq!(c.slowest().secs(0, 1), 40);
        // The same fit again changes nothing; an unknown robot is ignored.
        assert!(!c.update(vec![
            fit("r1", FitMethod::TheilSen, 0.0, 0.25),
            fit("r9", FitMethod::TheilSen, 0.0, 0.1)
        ]));
        // A fit that moves no trip by more than 2 % (and 1 s) keeps the table.
        assert!(!c.update(vec![fit("r1", FitMethod::TheilSen, 0.0, 0.249)]));
        assert_eq!(c.fit("r1").unwrap().speed_mps, 0.249);
        assert!(c.update(vec![fit("r1", FitMethod::TheilSen, 0.0, 0.2)]));
        assert_eq!(c.robot("r1").secs(0, 1), 50);
        assert!(c.update(vec![fit("r2", FitMethod::TheilSen, 0.0, 0.1)]));
        assert_eq!(c.slowest().secs(0, 1), 100);
        assert_eq!(c.slowest_of(["r1"]).secs(0, 1), 50);
        assert_eq!(c.slowest_of([]).secs(0, 1), 20);
        assert_eq!(c.fit("r2").unwrap().speed_mps, 0.1);
    }
}
