//! The travel-time oracle: seconds between every two named locations of a building, from the
//! planner's roadmap (driving length at the nominal speed plus elevator waiting and riding),
//! computed once for all pairs. The scheduler asks it for `dist(a, b)`.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use serde::Serialize;

use crate::plan::NavMap;

/// A location name the oracle does not know.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown location {0:?}")]
pub struct UnknownLocation(pub String);

/// Travel times between all named locations.
#[derive(Debug, Clone, Serialize)]
pub struct TravelTimes {
    names: Vec<String>,
    #[serde(skip)]
    index: HashMap<String, usize>,
    /// Row-major `n × n`, seconds; infinite where no path exists.
    time_s: Vec<f64>,
    /// Row-major `n × n`, driving metres (elevator rides count 0).
    length_m: Vec<f64>,
    speed_m_s: f64,
}

#[derive(PartialEq)]
struct Item(f64, f64, u32);

impl Eq for Item {}

impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0)
    }
}

impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

impl TravelTimes {
    /// Runs one Dijkstra per location over the roadmap of `nav` (all floors and elevators).
    pub fn compute(nav: &NavMap) -> TravelTimes {
        let names = nav.location_names.clone();
        let n = names.len();
        let index: HashMap<String, usize> = names
            .iter()
            .enumerate()
            .map(|(i, s)| (s.clone(), i))
            .collect();
        let targets: Vec<u32> = names.iter().map(|s| nav.locations[s].0).collect();
        let mut node_to_loc = vec![usize::MAX; nav.nodes.len()];
        for (i, &t) in targets.iter().enumerate() {
            node_to_loc[t as usize] = i;
        }
        let mut time_s = vec![f64::INFINITY; n * n];
        let mut length_m = vec![f64::INFINITY; n * n];
        let mut best = vec![f64::INFINITY; nav.nodes.len()];
        let mut len = vec![0.0f64; nav.nodes.len()];
        let mut touched: Vec<u32> = Vec::new();
        let mut heap = BinaryHeap::new();
        for (src, &s) in targets.iter().enumerate() {
            for &k in &touched {
                best[k as usize] = f64::INFINITY;
            }
            touched.clear();
            best[s as usize] = 0.0;
            len[s as usize] = 0.0;
            touched.push(s);
            heap.clear();
            heap.push(Item(0.0, 0.0, s));
            let mut settled = 0usize;
            while let Some(Item(t, l, u)) = heap.pop() {
                if t > best[u as usize] {
                    continue;
                }
                let li = node_to_loc[u as usize];
                if li != usize::MAX {
                    time_s[src * n + li] = t;
                    length_m[src * n + li] = l;
                    settled += 1;
                    if settled == n {
                        break;
                    }
                }
                for e in &nav.adj[u as usize] {
                    let nt = t + e.time_s;
                    let v = e.to as usize;
                    if nt < best[v] {
                        if best[v].is_infinite() {
                            touched.push(e.to);
                        }
                        best[v] = nt;
                        len[v] = l + e.length_m;
                        heap.push(Item(nt, l + e.length_m, e.to));
                    }
                }
            }
        }
        TravelTimes {
            names,
            index,
            time_s,
            length_m,
            speed_m_s: nav.config().speed_m_s,
        }
    }

    /// Every location name, in building order (the matrix's row order).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    fn idx(&self, name: &str) -> Result<usize, UnknownLocation> {
        self.index
            .get(name)
            .copied()
            .ok_or_else(|| UnknownLocation(name.to_string()))
    }

    /// `dist(a, b)`: travel time from `a` to `b`, seconds (infinite if unreachable).
    pub fn time_s(&self, a: &str, b: &str) -> Result<f64, UnknownLocation> {
        let n = self.names.len();
        Ok(self.time_s[self.idx(a)? * n + self.idx(b)?])
    }

    /// Driving length from `a` to `b` along the roadmap, metres.
    pub fn length_m(&self, a: &str, b: &str) -> Result<f64, UnknownLocation> {
        let n = self.names.len();
        Ok(self.length_m[self.idx(a)? * n + self.idx(b)?])
    }

    /// The nominal speed the times assume, m/s.
    pub fn speed_m_s(&self) -> f64 {
        self.speed_m_s
    }

    /// The matrix of travel times, seconds, between the given locations: row i, column j is
    /// the time from `names[i]` to `names[j]`.
    pub fn travel_matrix<S: AsRef<str>>(
        &self,
        names: &[S],
    ) -> Result<Vec<Vec<f64>>, UnknownLocation> {
        let ids: Vec<usize> = names
            .iter()
            .map(|s| self.idx(s.as_ref()))
            .collect::<Result<_, _>>()?;
        let n = self.names.len();
        Ok(ids
            .iter()
            .map(|&i| ids.iter().map(|&j| self.time_s[i * n + j]).collect())
            .collect())
    }
}
