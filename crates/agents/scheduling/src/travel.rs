//! Travel times between the map's named locations, in whole seconds, and the nearest named
//! location to a pose (where a robot "is" for the scheduler).

use std::collections::HashMap;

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
}

impl TravelTable {
    /// `secs[i][j]` is the drive from `names[i]` to `names[j]`.
    pub fn new(names: Vec<String>, spots: Vec<Spot>, secs: Vec<Vec<i64>>) -> TravelTable {
        assert_eq!(names.len(), spots.len(), "one spot per location");
        assert!(
            secs.len() == names.len() && secs.iter().all(|r| r.len() == names.len()),
            "a square matrix over the locations"
        );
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
        }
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
        let nav = umr_map::NavMap::build(&building, &umr_map::PlannerConfig::default());
        let times = umr_map::TravelTimes::compute(&nav);
        let names: Vec<String> = times.names().to_vec();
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
        let secs = times
            .travel_matrix(&names)
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .into_iter()
            .map(|row| row.into_iter().map(|s| s.ceil() as i64).collect())
            .collect();
        Ok(TravelTable::new(names, spots, secs))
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
