//! The search's per-thread buffers, reused across queries: a generation stamp marks which
//! entries are valid, so a query neither allocates nor clears arrays the size of the building.

use std::cell::RefCell;
use std::collections::BinaryHeap;

use crate::graph::QueueItem;

/// Per-thread buffers of the search: costs and predecessors valid where `stamp == gen`.
#[derive(Default)]
pub(crate) struct Scratch {
    gen: u32,
    stamp: Vec<u32>,
    best: Vec<f64>,
    prev: Vec<u32>,
    pub(crate) heap: BinaryHeap<QueueItem>,
}

impl Scratch {
    /// Starts a search over `n` nodes.
    pub(crate) fn reset(&mut self, n: usize) {
        if self.stamp.len() < n {
            self.stamp.resize(n, 0);
            self.best.resize(n, f64::INFINITY);
            self.prev.resize(n, u32::MAX);
        }
        self.gen = self.gen.wrapping_add(1);
        if self.gen == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.gen = 1;
        }
        self.heap.clear();
    }

    pub(crate) fn best(&self, k: u32) -> f64 {
        if self.stamp[k as usize] == self.gen {
            self.best[k as usize]
        } else {
            f64::INFINITY
        }
    }

    pub(crate) fn set(&mut self, k: u32, g: f64, prev: u32) {
        let k = k as usize;
        self.stamp[k] = self.gen;
        self.best[k] = g;
        self.prev[k] = prev;
    }

    pub(crate) fn prev(&self, k: u32) -> u32 {
        self.prev[k as usize]
    }
}

thread_local! {
    pub(crate) static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}
