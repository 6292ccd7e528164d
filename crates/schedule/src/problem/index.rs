//! The validated, index-based form of an instance that every solver works on.

use super::instance::{Battery, Objective};

/// Largest absolute time accepted; keeps every sum of times far from i64 overflow.
pub const TIME_LIMIT_S: i64 = 1 << 40;

/// Marks the batch robot's missing start location.
pub const NO_LOCATION: usize = usize::MAX;

/// A robot in index form.
#[derive(Clone, Debug)]
pub struct RobotP {
    pub location: usize,
    pub available_s: i64,
    pub battery: Option<Battery>,
}

/// A validated instance in index form: what the solvers work on.
#[derive(Clone, Debug)]
pub struct Problem {
    pub n: usize,
    pub s: Vec<i64>,
    pub e: Vec<i64>,
    pub d: Vec<i64>,
    pub ls: Vec<usize>,
    pub le: Vec<usize>,
    /// The only robot a task may use (fixed tasks).
    pub only_robot: Vec<Option<usize>>,
    pub robots: Vec<RobotP>,
    /// True for the paper's batch form (one robot without start location).
    pub batch: bool,
    pub locations: usize,
    pub(super) travel: Vec<i64>,
    pub objective: Objective,
}

impl Problem {
    /// Travel seconds between two locations; from the batch robot's missing location it is 0.
    #[inline]
    pub fn travel(&self, from: usize, to: usize) -> i64 {
        if from == NO_LOCATION {
            0
        } else {
            self.travel[from * self.locations + to]
        }
    }

    /// Seconds from the start of task i to the earliest start of task j right after it.
    #[inline]
    pub fn gap(&self, i: usize, j: usize) -> i64 {
        self.d[i] + self.travel(self.le[i], self.ls[j])
    }

    /// May robot r do task i at all?
    #[inline]
    pub fn allowed(&self, r: usize, i: usize) -> bool {
        self.only_robot[i].is_none_or(|o| o == r)
    }

    /// Earliest start of task i as robot r's first task.
    #[inline]
    pub fn first_start(&self, r: usize, i: usize) -> i64 {
        let rb = &self.robots[r];
        self.s[i].max(rb.available_s + self.travel(rb.location, self.ls[i]))
    }

    pub fn has_battery(&self) -> bool {
        self.robots.iter().any(|r| r.battery.is_some())
    }
}
