//! The local planner and safety layer: every velocity the robot drives at — following a path
//! or a telepresence user's command — comes out of [`SafetyLayer::choose`].
//!
//! It is a dynamic window over an omnidirectional base: the translational velocities
//! reachable within one control period (acceleration limits) are sampled on a grid, each is
//! admitted only if the robot, reacting after `reaction_s` and braking at `brake_decel_m_s2`,
//! stops with its rim at least `stop_gap_m` from every obstacle point it knows that the map
//! explains and `unmapped_gap_m` from one it does not (people move; a table moved in sticks
//! out beside the robot, where the camera does not look), and the admitted one closest to the
//! wanted velocity wins. Speeds are capped near obstacles the map
//! does not have (people, chairs, a trolley — the robot cannot tell a standing person from a
//! chair, so it slows for both), and in directions the camera does not see.
//!
//! What it knows is [`ObstacleMemory`]: the points of recent scans, kept in the odometry
//! frame for a few seconds, because the depth camera sees only 57° ahead and nothing closer
//! than 0.5 m; a fresh scan that sees through a remembered point erases it (people walk on),
//! and what is too near to be measured again is kept until the robot has moved away from it.

use umr_map::Point;
use umr_msgs::{Pose, Scan, SimTime, Twist};

use crate::config::{BaseLimits, SafetyConfig};
use crate::pose::{to_local, to_parent};

/// A remembered obstacle point.
#[derive(Debug, Clone, Copy)]
pub struct SeenPoint {
    /// Odometry frame.
    pub at: Point,
    pub seen: SimTime,
    /// Whether the vector map explains it (a wall or mapped furniture).
    pub mapped: bool,
}

/// Recent obstacle points, odometry frame, thinned to one per 5 cm cell.
#[derive(Debug, Clone, Default)]
pub struct ObstacleMemory {
    points: Vec<SeenPoint>,
}

const VOXEL_M: f64 = 0.05;

impl ObstacleMemory {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn points(&self) -> &[SeenPoint] {
        &self.points
    }

    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// Forgets the points the map does not explain within `within` of `here` (odometry
    /// frame): a person has cleared them. Returns how many went.
    pub fn forget_unmapped_near(&mut self, here: Point, within: f64) -> usize {
        let before = self.points.len();
        self.points
            .retain(|p| p.mapped || p.at.dist(here) >= within);
        before - self.points.len()
    }

    /// Adds the endpoints of `scan` taken at odometry pose `odom`; `mapped(p)` says whether
    /// the odometry-frame point p is explained by the map. Points the scan sees through are
    /// erased; points older than `memory_s` or farther than `range_m` are forgotten.
    pub fn insert(
        &mut self,
        now: SimTime,
        odom: Pose,
        scan: &Scan,
        cfg: &SafetyConfig,
        mapped: impl FnMut(Point) -> bool,
    ) {
        let here = Point::new(odom.x, odom.y);
        // What is nearer than the sensor's minimum range cannot be seen again (nor seen
        // gone): it is kept however old, as long as it stays that near.
        let blind_m = scan.range_min_m + 0.1;
        self.carve(odom, scan, blind_m);
        self.points.retain(|p| {
            let d = p.at.dist(here);
            (now.secs_since(p.seen) <= cfg.memory_s || d < blind_m) && d <= cfg.memory_range_m
        });
        self.add_endpoints(now, odom, scan, cfg, mapped);
    }

    /// Carve: a remembered point inside the field of view, nearer than what its ray sees
    /// now (by a margin), is gone. A ray reading nothing may also mean "too near to
    /// measure": it carves only when nothing is remembered that near along it (`blind_m`).
    fn carve(&mut self, odom: Pose, scan: &Scan, blind_m: f64) {
        let n = scan.ranges.len();
        if !(n > 0 && scan.angle_step.abs() > 0.0) {
            return;
        }
        let ray_of = |p: &SeenPoint| {
            let l = to_local(odom, p.at);
            let r = l.x.hypot(l.y);
            let k = ((l.y.atan2(l.x) - scan.angle_min) / scan.angle_step).round();
            (k >= 0.0 && k < n as f64).then_some((k as usize, r))
        };
        let mut near_known = vec![false; n];
        for p in &self.points {
            if let Some((k, r)) = ray_of(p) {
                if r < blind_m {
                    near_known[k] = true;
                }
            }
        }
        self.points.retain(|p| {
            let Some((k, r)) = ray_of(p) else {
                return true;
            };
            if r < scan.range_min_m {
                return true;
            }
            match scan.ranges[k] {
                Some(v) => r >= v as f64 - 0.15,
                None => near_known[k] || r >= scan.range_max_m - 0.15,
            }
        });
    }

    /// The scan's endpoints within `memory_range_m`, one point a voxel: a voxel already
    /// remembered is seen again `now`.
    fn add_endpoints(
        &mut self,
        now: SimTime,
        odom: Pose,
        scan: &Scan,
        cfg: &SafetyConfig,
        mut mapped: impl FnMut(Point) -> bool,
    ) {
        let mut taken: std::collections::HashMap<(i64, i64), usize> = self
            .points
            .iter()
            .enumerate()
            .map(|(k, p)| (voxel(p.at), k))
            .collect();
        for (i, r) in scan.ranges.iter().enumerate() {
            let Some(r) = r else { continue };
            let r = *r as f64;
            if r > cfg.memory_range_m || r < scan.range_min_m * 0.5 {
                continue;
            }
            let a = scan.angle_min + i as f64 * scan.angle_step;
            let p = to_parent(odom, Point::new(r * a.cos(), r * a.sin()));
            match taken.entry(voxel(p)) {
                std::collections::hash_map::Entry::Vacant(e) => {
                    e.insert(self.points.len());
                    self.points.push(SeenPoint {
                        at: p,
                        seen: now,
                        mapped: mapped(p),
                    });
                }
                std::collections::hash_map::Entry::Occupied(e) => {
                    self.points[*e.get()].seen = now;
                }
            }
        }
    }
}

fn voxel(p: Point) -> (i64, i64) {
    (
        (p.x / VOXEL_M).floor() as i64,
        (p.y / VOXEL_M).floor() as i64,
    )
}

/// An obstacle point in the robot frame, for one decision.
#[derive(Debug, Clone, Copy)]
pub struct LocalPoint {
    pub x: f64,
    pub y: f64,
    pub mapped: bool,
}

/// What the safety layer decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeCommand {
    /// The velocity to send (robot frame).
    pub twist: Twist,
    /// Whether the wanted velocity was cut (by an obstacle, the near-obstacle cap or the
    /// blind-direction cap; not by acceleration limits alone).
    pub limited: bool,
    /// Distance from the robot's rim to the nearest known point, metres (∞ if none).
    pub nearest_gap_m: f64,
    /// No admissible velocity existed: braking as hard as allowed.
    pub emergency: bool,
}

/// The dynamic-window safety layer.
#[derive(Debug, Clone)]
pub struct SafetyLayer {
    pub base: BaseLimits,
    pub cfg: SafetyConfig,
    /// How late what the layer knows is, seconds (the scan's age when it is handled): a
    /// command takes about as long again to reach the base, so it adds to `reaction_s`.
    pub delay_s: f64,
}

impl SafetyLayer {
    pub fn new(base: &BaseLimits, cfg: &SafetyConfig) -> Self {
        Self {
            base: base.clone(),
            cfg: cfg.clone(),
            delay_s: 0.0,
        }
    }

    /// Whether driving straight at velocity (vx, vy) and braking keeps clear of `pts`.
    fn admissible(&self, vx: f64, vy: f64, pts: &[LocalPoint]) -> bool {
        let v = vx.hypot(vy);
        let mapped_reach = self.base.radius_m + self.cfg.stop_gap_m;
        let unmapped_reach = self.base.radius_m + self.cfg.unmapped_gap_m;
        if v < 1e-6 {
            return true;
        }
        let (ux, uy) = (vx / v, vy / v);
        let reaction = self.cfg.reaction_s + self.delay_s.clamp(0.0, 1.0);
        let travel = v * reaction + v * v / (2.0 * self.base.brake_decel_m_s2);
        for p in pts {
            let reach = if p.mapped {
                mapped_reach
            } else {
                unmapped_reach
            };
            let s = p.x * ux + p.y * uy;
            let lat2 = p.x * p.x + p.y * p.y - s * s;
            let d2 = p.x * p.x + p.y * p.y;
            if d2 < reach * reach {
                // Already too close: only moving away from it is allowed.
                if s > 0.0 {
                    return false;
                }
                continue;
            }
            if s <= 0.0 {
                continue;
            }
            if s <= travel {
                if lat2 < reach * reach {
                    return false;
                }
            } else {
                let (ex, ey) = (p.x - travel * ux, p.y - travel * uy);
                if ex * ex + ey * ey < reach * reach {
                    return false;
                }
            }
        }
        true
    }

    /// The speed cap in direction (ux, uy) from the nearest unmapped obstacle ahead and
    /// from what the camera sees.
    fn speed_cap(&self, ux: f64, uy: f64, pts: &[LocalPoint], max_speed: f64) -> f64 {
        let mut cap = max_speed;
        let dir = uy.atan2(ux).abs();
        if dir > self.cfg.seen_half_angle_rad {
            cap = cap.min(self.cfg.blind_speed_m_s);
        }
        let mut nearest = f64::INFINITY;
        for p in pts.iter().filter(|p| !p.mapped) {
            // Only what lies ahead of the motion matters for slowing down.
            if p.x * ux + p.y * uy > -0.1 {
                nearest = nearest.min(p.x.hypot(p.y) - self.base.radius_m);
            }
        }
        let c = &self.cfg;
        if nearest.is_finite() {
            let t = ((nearest - c.near_gap_m) / (c.far_gap_m - c.near_gap_m)).clamp(0.0, 1.0);
            cap = cap.min(c.near_speed_m_s + (max_speed - c.near_speed_m_s).max(0.0) * t);
        }
        cap
    }

    /// The velocity to drive at, given what is known around the robot (`pts`, robot frame),
    /// the velocity commanded last (`current`), the wanted one, the control period `dt_s` and
    /// this leg's speed cap.
    pub fn choose(
        &self,
        pts: &[LocalPoint],
        current: Twist,
        wanted: Twist,
        dt_s: f64,
        max_speed: f64,
    ) -> SafeCommand {
        let b = &self.base;
        let vmax = max_speed.min(b.max_speed_m_s);
        let dt = dt_s.clamp(0.02, 0.5);
        let dv = b.max_accel_m_s2 * dt;
        let nearest_gap_m = pts
            .iter()
            .map(|p| p.x.hypot(p.y) - b.radius_m)
            .fold(f64::INFINITY, f64::min);
        // The wanted velocity clipped to the top speed.
        let (mut wx, mut wy) = (wanted.vx, wanted.vy);
        let w = wx.hypot(wy);
        if w > vmax {
            wx *= vmax / w;
            wy *= vmax / w;
        }
        // The wanted velocity itself, if reachable in one period.
        let (ex, ey) = (wx - current.vx, wy - current.vy);
        let e = ex.hypot(ey);
        let (rx, ry) = if e <= dv {
            (wx, wy)
        } else {
            (current.vx + ex * dv / e, current.vy + ey * dv / e)
        };
        let best = self.best_in_window(pts, current, (wx, wy), (rx, ry), dv, vmax);
        let cv = current.vx.hypot(current.vy);
        let (vx, vy, emergency) = match best {
            Some((_, vx, vy)) => (vx, vy, false),
            None => {
                let k = if cv > 0.0 {
                    (cv - dv).max(0.0) / cv
                } else {
                    0.0
                };
                (current.vx * k, current.vy * k, true)
            }
        };
        let da = b.max_alpha_rad_s2 * dt;
        let omega = wanted
            .omega
            .clamp(-b.max_omega_rad_s, b.max_omega_rad_s)
            .clamp(current.omega - da, current.omega + da);
        let reachable_gap = (vx - rx).hypot(vy - ry);
        SafeCommand {
            twist: Twist { vx, vy, omega },
            limited: emergency || reachable_gap > 0.02,
            nearest_gap_m,
            emergency,
        }
    }

    /// Of the velocities reachable from `current` within `dv` (the reachable one nearest the
    /// wanted `w`, a grid over the window, braking), the admissible one nearest `w`.
    fn best_in_window(
        &self,
        pts: &[LocalPoint],
        current: Twist,
        (wx, wy): (f64, f64),
        (rx, ry): (f64, f64),
        dv: f64,
        vmax: f64,
    ) -> Option<(f64, f64, f64)> {
        let n = self.cfg.window_samples.max(3) as i32;
        let half = (n - 1) / 2;
        let mut best: Option<(f64, f64, f64)> = None;
        let consider = |vx: f64, vy: f64, best: &mut Option<(f64, f64, f64)>| {
            let v = vx.hypot(vy);
            if v > vmax + 1e-9 {
                return;
            }
            if v > 1e-6 && v > self.speed_cap(vx / v, vy / v, pts, vmax) + 1e-9 {
                return;
            }
            if !self.admissible(vx, vy, pts) {
                return;
            }
            let cost = (vx - wx).powi(2) + (vy - wy).powi(2);
            if best.is_none_or(|(c, _, _)| cost < c) {
                *best = Some((cost, vx, vy));
            }
        };
        consider(rx, ry, &mut best);
        for i in -half..=half {
            for j in -half..=half {
                let vx = current.vx + dv * i as f64 / half as f64;
                let vy = current.vy + dv * j as f64 / half as f64;
                consider(vx, vy, &mut best);
            }
        }
        // Braking along the current direction, and a shrunken wanted velocity (for when the
        // window holds no admissible grid point but a slower one would do).
        let cv = current.vx.hypot(current.vy);
        if cv > 0.0 {
            let k = (cv - dv).max(0.0) / cv;
            consider(current.vx * k, current.vy * k, &mut best);
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer() -> SafetyLayer {
        SafetyLayer::new(&BaseLimits::default(), &SafetyConfig::default())
    }

    fn wall_ahead(at_x: f64) -> Vec<LocalPoint> {
        (-10..=10)
            .map(|k| LocalPoint {
                x: at_x,
                y: k as f64 * 0.05,
                mapped: false,
            })
            .collect()
    }

    /// Drives the robot straight at something and integrates: it must stop short of it.
    fn approach(pts_at: f64, wanted: f64) -> (f64, f64) {
        let s = layer();
        let mut x = 0.0;
        let mut v = Twist::default();
        let mut top = 0.0f64;
        for _ in 0..400 {
            let pts: Vec<LocalPoint> = wall_ahead(pts_at - x);
            let c = s.choose(
                &pts,
                v,
                Twist {
                    vx: wanted,
                    vy: 0.0,
                    omega: 0.0,
                },
                0.1,
                0.75,
            );
            v = c.twist;
            x += v.vx * 0.1;
            top = top.max(v.vx);
        }
        (x, top)
    }

    #[test]
    fn never_drives_into_what_it_sees() {
        let (x, top) = approach(4.0, 0.75);
        let gap = 4.0 - x - 0.25;
        assert!(gap > 0.05, "stopped with a gap of {gap:.3} m");
        assert!(gap < 0.4, "stopped too early: gap {gap:.3} m");
        assert!(top <= 0.75 + 1e-9);
    }

    #[test]
    fn slows_near_unmapped_obstacles_but_not_near_walls() {
        let s = layer();
        let fast = Twist {
            vx: 0.75,
            vy: 0.0,
            omega: 0.0,
        };
        // A person 0.9 m to the side-ahead: capped.
        let person = [LocalPoint {
            x: 0.9,
            y: 0.6,
            mapped: false,
        }];
        let c = s.choose(&person, fast, fast, 0.1, 0.75);
        assert!(c.twist.vx < 0.7, "{:?}", c.twist);
        assert!(c.limited);
        // The same point as a mapped wall: full speed.
        let wall = [LocalPoint {
            x: 0.9,
            y: 0.6,
            mapped: true,
        }];
        let c = s.choose(&wall, fast, fast, 0.1, 0.75);
        assert!((c.twist.vx - 0.75).abs() < 1e-9, "{:?}", c.twist);
    }

    #[test]
    fn respects_acceleration_and_blind_directions() {
        let s = layer();
        let c = s.choose(
            &[],
            Twist::default(),
            Twist {
                vx: 0.75,
                vy: 0.0,
                omega: 3.0,
            },
            0.1,
            0.75,
        );
        assert!((c.twist.vx - 0.08).abs() < 1e-9, "{:?}", c.twist);
        assert!(c.twist.omega <= 0.28 + 1e-9);
        // Sideways is outside the camera's view: capped at the blind speed.
        let side = Twist {
            vx: 0.0,
            vy: 0.5,
            omega: 0.0,
        };
        let mut v = Twist::default();
        for _ in 0..30 {
            v = s.choose(&[], v, side, 0.1, 0.75).twist;
            assert!(v.vy <= 0.05 + 1e-9, "{v:?}");
        }
        assert!(v.vy > 0.04, "{v:?}");
        // Already faster than the cap: it brakes as hard as allowed.
        let c = s.choose(&[], side, side, 0.1, 0.75);
        assert!((c.twist.vy - 0.42).abs() < 1e-9, "{:?}", c.twist);
    }

    #[test]
    fn backs_away_when_too_close_and_keeps_passing_alongside() {
        let s = layer();
        let close = [LocalPoint {
            x: 0.3,
            y: 0.0,
            mapped: false,
        }];
        let c = s.choose(
            &close,
            Twist::default(),
            Twist {
                vx: 0.3,
                vy: 0.0,
                omega: 0.0,
            },
            0.1,
            0.75,
        );
        assert!(c.twist.vx <= 1e-9, "{:?}", c.twist);
        // A wall 0.5 m to the left does not stop forward motion.
        let side: Vec<LocalPoint> = (0..40)
            .map(|k| LocalPoint {
                x: k as f64 * 0.1 - 1.0,
                y: 0.5,
                mapped: true,
            })
            .collect();
        let v = Twist {
            vx: 0.6,
            vy: 0.0,
            omega: 0.0,
        };
        let c = s.choose(&side, v, v, 0.1, 0.75);
        assert!((c.twist.vx - 0.6).abs() < 1e-9, "{:?}", c.twist);
    }

    #[test]
    fn memory_forgets_what_the_scan_sees_through() {
        let cfg = SafetyConfig::default();
        let mut m = ObstacleMemory::new();
        let scan = |r: Option<f32>| Scan {
            stamp: SimTime(0),
            angle_min: -0.5,
            angle_step: 0.1,
            range_min_m: 0.5,
            range_max_m: 4.0,
            ranges: vec![r; 11],
        };
        m.insert(SimTime(0), Pose::default(), &scan(Some(1.5)), &cfg, |_| {
            false
        });
        assert!(!m.points().is_empty());
        let n = m.points().len();
        // Turned away: still remembered.
        let turned = Pose {
            x: 0.0,
            y: 0.0,
            theta: 2.0,
        };
        m.insert(SimTime(1000), turned, &scan(None), &cfg, |_| false);
        assert_eq!(m.points().len(), n);
        // Looking again and seeing nothing there: erased.
        m.insert(SimTime(2000), Pose::default(), &scan(None), &cfg, |_| false);
        assert!(m.points().is_empty());
        // Old points expire.
        m.insert(
            SimTime(2000),
            Pose::default(),
            &scan(Some(1.0)),
            &cfg,
            |_| false,
        );
        m.insert(SimTime(13000), turned, &scan(None), &cfg, |_| false);
        assert!(m.points().is_empty());
        // …but not what is too near to be measured again.
        let at = SimTime(13000);
        m.insert(at, Pose::default(), &scan(Some(0.55)), &cfg, |_| false);
        let near = Pose {
            x: 0.2,
            y: 0.0,
            theta: 0.0,
        };
        m.insert(SimTime(30000), near, &scan(None), &cfg, |_| false);
        assert!(!m.points().is_empty());
    }
}
