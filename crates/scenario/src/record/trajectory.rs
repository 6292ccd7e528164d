//! A robot's trajectory as the figures draw it and the report counts its distance: polylines
//! per floor, thinned, with jumps (an elevator ride, a reset) not counted as driving.

use serde::Serialize;

/// A robot's trajectory: polylines per floor (a floor change starts a new one).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Trajectory {
    pub segments: Vec<(i32, Vec<[f64; 2]>)>,
    pub distance_m: f64,
    last: Option<(i32, f64, f64)>,
}

/// Points closer than this to the last one are not kept (the distance still counts).
const KEEP_EVERY_M: f64 = 0.2;
/// A jump longer than this between two samples is not driving (an elevator ride, a reset).
const JUMP_M: f64 = 3.0;

impl Trajectory {
    pub fn add(&mut self, floor: i32, x: f64, y: f64) {
        match self.last {
            Some((f, lx, ly)) if f == floor => {
                let d = (x - lx).hypot(y - ly);
                if d > JUMP_M {
                    self.segments.push((floor, vec![[x, y]]));
                    self.last = Some((floor, x, y));
                } else if d >= KEEP_EVERY_M {
                    self.distance_m += d;
                    if let Some((_, seg)) = self.segments.last_mut() {
                        seg.push([x, y]);
                    }
                    self.last = Some((floor, x, y));
                }
            }
            _ => {
                self.segments.push((floor, vec![[x, y]]));
                self.last = Some((floor, x, y));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectory_counts_driving_and_splits_at_floor_changes_and_jumps() {
        let mut t = Trajectory::default();
        for i in 0..=100 {
            t.add(7, i as f64 * 0.1, 0.0);
        }
        assert!((t.distance_m - 10.0).abs() < 0.11, "{}", t.distance_m);
        t.add(8, 10.0, 0.0);
        t.add(8, 10.5, 0.0);
        t.add(8, 30.0, 0.0); // a jump, not driving
        assert_eq!(t.segments.len(), 3);
        assert!((t.distance_m - 10.5).abs() < 0.11);
    }
}
