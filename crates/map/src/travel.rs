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

/// Cost of a route: seconds (what is minimised) and driving metres along it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cost {
    time_s: f64,
    length_m: f64,
}

const UNREACHED: Cost = Cost {
    time_s: f64::INFINITY,
    length_m: f64::INFINITY,
};

impl Cost {
    fn add(self, o: Cost) -> Cost {
        Cost {
            time_s: self.time_s + o.time_s,
            length_m: self.length_m + o.length_m,
        }
    }
}

/// Dijkstra from `src` over one floor's nodes (`range`), elevator edges ignored, until every
/// node flagged in `targets` (indexed from `range.start`, `count` of them) is settled; fills
/// `out` with the costs (final for the targets).
fn floor_dijkstra(
    nav: &NavMap,
    range: &std::ops::Range<usize>,
    src: usize,
    targets: &[bool],
    count: usize,
    out: &mut [Cost],
) {
    out.iter_mut().for_each(|c| *c = UNREACHED);
    let mut left = count;
    let mut heap = BinaryHeap::new();
    out[src - range.start] = Cost {
        time_s: 0.0,
        length_m: 0.0,
    };
    heap.push(Item(0.0, 0.0, src as u32));
    while let Some(Item(t, l, u)) = heap.pop() {
        if t > out[u as usize - range.start].time_s {
            continue;
        }
        if targets[u as usize - range.start] {
            left -= 1;
            if left == 0 {
                return;
            }
        }
        for e in &nav.adj[u as usize] {
            if e.ride.is_some() {
                continue;
            }
            let v = e.to as usize - range.start;
            let nt = t + e.time_s;
            if nt < out[v].time_s {
                out[v] = Cost {
                    time_s: nt,
                    length_m: l + e.length_m,
                };
                heap.push(Item(nt, l + e.length_m, e.to));
            }
        }
    }
}

impl TravelTimes {
    /// All pairs, floor by floor: one Dijkstra per location over its own floor's roadmap (the
    /// floors in parallel), then routes between floors combined through the elevator lobbies
    /// (shortest lobby-to-lobby costs by Floyd–Warshall over drives and rides). Exactly the
    /// shortest costs on the roadmap, much cheaper than a search over the whole building per
    /// location.
    pub fn compute(nav: &NavMap) -> TravelTimes {
        let names = nav.location_names.clone();
        let n = names.len();
        let index: HashMap<String, usize> = names
            .iter()
            .enumerate()
            .map(|(i, s)| (s.clone(), i))
            .collect();
        let node_of: Vec<usize> = names.iter().map(|s| nav.locations[s].0 as usize).collect();
        let floor_of_node = |k: usize| nav.nodes[k].floor;
        // Same-floor costs between every two locations.
        let mut same = vec![UNREACHED; n * n];
        let per_floor: Vec<Vec<usize>> = (0..nav.floors.len())
            .map(|fi| {
                (0..n)
                    .filter(|&i| floor_of_node(node_of[i]) == fi)
                    .collect()
            })
            .collect();
        let results: Vec<Vec<(usize, usize, Cost)>> = std::thread::scope(|scope| {
            let handles: Vec<_> = per_floor
                .iter()
                .enumerate()
                .map(|(fi, locs)| {
                    let node_of = &node_of;
                    scope.spawn(move || {
                        let range = &nav.floor_nodes[fi];
                        let mut buf = vec![UNREACHED; range.len()];
                        let mut targets = vec![false; range.len()];
                        for &i in locs {
                            targets[node_of[i] - range.start] = true;
                        }
                        let mut out = Vec::with_capacity(locs.len() * locs.len());
                        for &i in locs {
                            floor_dijkstra(nav, range, node_of[i], &targets, locs.len(), &mut buf);
                            for &j in locs {
                                out.push((i, j, buf[node_of[j] - range.start]));
                            }
                        }
                        out
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("a travel-time worker panicked"))
                .collect()
        });
        for (i, j, c) in results.into_iter().flatten() {
            same[i * n + j] = c;
        }
        // Lobbies: locations with elevator edges; their costs to each other over any floors.
        let loc_of_node: HashMap<usize, usize> =
            node_of.iter().enumerate().map(|(i, &k)| (k, i)).collect();
        let lobbies: Vec<usize> = (0..n)
            .filter(|&i| nav.adj[node_of[i]].iter().any(|e| e.ride.is_some()))
            .collect();
        let m = lobbies.len();
        let mut d = vec![UNREACHED; m * m];
        for (a, &la) in lobbies.iter().enumerate() {
            for (b, &lb) in lobbies.iter().enumerate() {
                if floor_of_node(node_of[la]) == floor_of_node(node_of[lb]) {
                    d[a * m + b] = same[la * n + lb];
                }
            }
            for e in nav.adj[node_of[la]].iter().filter(|e| e.ride.is_some()) {
                if let Some(b) = loc_of_node
                    .get(&(e.to as usize))
                    .and_then(|lb| lobbies.iter().position(|x| x == lb))
                {
                    let ride = Cost {
                        time_s: e.time_s,
                        length_m: 0.0,
                    };
                    if ride.time_s < d[a * m + b].time_s {
                        d[a * m + b] = ride;
                    }
                }
            }
        }
        for k in 0..m {
            for a in 0..m {
                for b in 0..m {
                    let via = d[a * m + k].add(d[k * m + b]);
                    if via.time_s < d[a * m + b].time_s {
                        d[a * m + b] = via;
                    }
                }
            }
        }
        let lobbies_on: Vec<Vec<usize>> = (0..nav.floors.len())
            .map(|fi| {
                (0..m)
                    .filter(|&a| floor_of_node(node_of[lobbies[a]]) == fi)
                    .collect()
            })
            .collect();
        let mut time_s = vec![f64::INFINITY; n * n];
        let mut length_m = vec![f64::INFINITY; n * n];
        for i in 0..n {
            let fi = floor_of_node(node_of[i]);
            for j in 0..n {
                let fj = floor_of_node(node_of[j]);
                let mut best = if fi == fj { same[i * n + j] } else { UNREACHED };
                for &a in &lobbies_on[fi] {
                    let to_lobby = same[i * n + lobbies[a]];
                    if to_lobby.time_s >= best.time_s {
                        continue;
                    }
                    for &b in &lobbies_on[fj] {
                        let c = to_lobby.add(d[a * m + b]).add(same[lobbies[b] * n + j]);
                        if c.time_s < best.time_s {
                            best = c;
                        }
                    }
                }
                time_s[i * n + j] = best.time_s;
                length_m[i * n + j] = best.length_m;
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
