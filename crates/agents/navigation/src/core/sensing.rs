//! What comes in from the sensors and the fleet, and the control step each depth scan
//! drives: odometry moves the particle filter (an elevator ride or a jump restarts it); a
//! scan (or a recent planar laser scan) localizes; what the camera saw is remembered, and
//! with the map's outline nearby and the fleet's robots goes to the safety layer; the wanted
//! velocity passes it and goes out with the pose estimate.

use umr_agent::Outputs;
use umr_map::Point;
use umr_msgs::{CmdVel, Localization, Odometry, Pose, Scan, SimTime, Twist};

use super::{Mode, NavCore, OtherRobot};
use crate::localize::{Estimate, ParticleFilter};
use crate::pose::{between, compose, inverse, point, to_local, to_parent};
use crate::safety::{LocalPoint, SafeCommand};
use crate::site::Site;

/// A scan older than this when it is handled is not driven on (the robot brakes), seconds.
const MAX_LAG_S: f64 = 0.5;
/// A scan is placed by the odometry's velocity at most this far from the odometry's instant,
/// seconds (sensors and odometry are sampled tens of milliseconds apart).
const MAX_SENSOR_SKEW_S: f64 = 0.2;
/// The map's outline within this distance of the robot goes to the safety layer, metres.
const OUTLINE_RANGE_M: f64 = 1.5;
/// Laser scans localize the robot while one came this recently, seconds.
const LASER_FRESH_S: f64 = 1.0;
/// Another robot's localization is used this long, seconds; its rim is also placed where it
/// will be this much later; and kept this far, metres.
const FLEET_FRESH_S: f64 = 2.0;
const FLEET_AHEAD_S: f64 = 0.6;
const FLEET_MARGIN_M: f64 = 0.05;

impl NavCore {
    pub(super) fn on_odom(&mut self, odom: Odometry) {
        match (&mut self.filter, &self.odom) {
            (None, _) => {
                self.filter = Some(ParticleFilter::new(&self.cfg.localization, odom.pose));
                self.filter_odom = odom.pose;
                self.floor = odom.floor;
            }
            (Some(f), Some(prev)) => {
                let delta = between(self.filter_odom, odom.pose);
                if odom.floor != prev.floor {
                    // An elevator ride: odometry restarts at the new floor's lobby.
                    f.reset(odom.pose);
                    self.memory.clear();
                } else if delta.x.hypot(delta.y) > 1.0 {
                    // A jump of the base's odometry: keep the believed pose moved by the jump
                    // and spread the particles again.
                    let believed = compose(f.estimate().pose, delta);
                    f.reset(believed);
                    self.memory.clear();
                } else {
                    f.predict(delta);
                }
                self.filter_odom = odom.pose;
                self.floor = odom.floor;
            }
            (Some(_), None) => {}
        }
        self.odom = Some(odom);
    }

    pub(super) fn on_other(&mut self, robot: String, l: Localization) {
        let at = point(l.pose);
        let vel = match self.others.get(&robot) {
            Some(o) if o.floor == l.floor && l.stamp > o.stamp => {
                let dt = l.stamp.secs_since(o.stamp);
                if dt < 1.0 {
                    let v = ((at.x - o.at.x) / dt, (at.y - o.at.y) / dt);
                    // Smoothed: poses are estimates and come at the scan rate.
                    (0.5 * o.vel.0 + 0.5 * v.0, 0.5 * o.vel.1 + 0.5 * v.1)
                } else {
                    (0.0, 0.0)
                }
            }
            Some(o) if l.stamp <= o.stamp && o.floor == l.floor => return,
            _ => (0.0, 0.0),
        };
        self.others.insert(
            robot,
            OtherRobot {
                floor: l.floor,
                at,
                stamp: l.stamp,
                vel,
            },
        );
    }

    /// A planar laser scan, used to localize (the depth camera's scans feed the safety layer).
    pub(super) fn on_laser(&mut self, now: SimTime, scan: Scan) {
        let Some(odom) = &self.odom else {
            return;
        };
        let (Some(f), Some(field)) = (&mut self.filter, self.site.laser_field(self.floor)) else {
            return;
        };
        self.last_laser = Some(now);
        if f.wants_scan() {
            f.update(&scan, field, taken_at(odom, &scan));
        }
    }

    /// One control step: localize, update what is seen, decide the velocity, report.
    pub(super) fn on_scan(&mut self, now: SimTime, scan: Scan, out: &mut Outputs) {
        self.check_pending(now, out);
        let dt = self
            .last_scan
            .map(|t| now.secs_since(t))
            .unwrap_or(0.1)
            .clamp(0.02, 0.3);
        self.last_scan = Some(now);
        self.blind_m = scan.range_min_m + 0.1;
        let Some(odom) = self.odom.clone() else {
            return;
        };
        let site = self.site.clone();
        let Some(field) = site.field(self.floor) else {
            return;
        };
        let taken_at = taken_at(&odom, &scan);
        let scan_odom = compose(odom.pose, taken_at);
        self.localize_on_scan(now, &scan, field, taken_at);
        let Some((floor, est)) = self.estimate() else {
            return;
        };
        // Map pose of the odometry frame: turns odometry-frame points into map points.
        let map_from_odom = compose(est.pose, inverse(odom.pose));
        self.memory
            .insert(now, scan_odom, &scan, &self.cfg.safety, |p| {
                let m = to_parent(map_from_odom, p);
                field.distance(m.x, m.y) < 0.15
            });
        let mut local = self.remembered_local(odom.pose);
        outline_local(&site, floor, est.pose, &mut local);
        self.fleet_local(now, floor, est.pose, &mut local);
        // What the robot knows is as of the odometry; the base has gone on at the last
        // command since (the bus and a loaded machine delay it by tens or hundreds of
        // milliseconds of simulated time at a high real-time factor), and goes on at it until
        // the new command takes hold: steer and check from where it will be then, turned as
        // it will be. Sensing older than `MAX_LAG_S` is not driven on at all.
        let lag = now.secs_since(scan.stamp).clamp(0.0, 1.0);
        let ahead = now.secs_since(odom.stamp).clamp(0.0, 1.0);
        let moved = crate::pose::drift(self.last_cmd, ahead);
        if ahead > 0.0 {
            for p in &mut local {
                let l = to_local(moved, Point::new(p.x, p.y));
                p.x = l.x;
                p.y = l.y;
            }
        }
        let stale = lag > MAX_LAG_S;
        self.temp.retain(|t| t.until > now);
        let (wanted, max_speed) = self.wanted(now, floor, est, moved, out);
        let wanted = if stale { Twist::default() } else { wanted };
        self.drive_safely(now, &local, (wanted, max_speed), dt, lag, out);
        self.publish_localization(&odom, floor, est, out);
    }

    /// The depth camera's scan localizes unless a planar laser scan did lately.
    fn localize_on_scan(
        &mut self,
        now: SimTime,
        scan: &Scan,
        field: &crate::localize::LikelihoodField,
        taken_at: Pose,
    ) {
        let laser_fresh = self
            .last_laser
            .is_some_and(|t| now.secs_since(t) <= LASER_FRESH_S);
        if let Some(f) = &mut self.filter {
            if f.wants_scan() && !laser_fresh {
                f.update(scan, field, taken_at);
            }
        }
    }

    /// What the robot remembers seeing, in its frame at odometry pose `odom`.
    fn remembered_local(&self, odom: Pose) -> Vec<LocalPoint> {
        self.memory
            .points()
            .iter()
            .map(|p| {
                let l = to_local(odom, p.at);
                LocalPoint {
                    x: l.x,
                    y: l.y,
                    mapped: p.mapped,
                }
            })
            .collect()
    }

    /// The other robots of the fleet on this floor, where they are and where they will be
    /// in a moment: their rims, as obstacles the map does not have (robot frame at `est`).
    fn fleet_local(&self, now: SimTime, floor: i32, est: Pose, local: &mut Vec<LocalPoint>) {
        let here = point(est);
        for o in self.others.values() {
            let age = now.secs_since(o.stamp);
            if o.floor != floor || !(0.0..=FLEET_FRESH_S).contains(&age) {
                continue;
            }
            let (vx, vy) = o.vel;
            for dt in [age, age + FLEET_AHEAD_S] {
                let c = Point::new(o.at.x + vx * dt, o.at.y + vy * dt);
                if c.dist(here) > OUTLINE_RANGE_M + 1.0 {
                    continue;
                }
                let r = self.cfg.base.radius_m + FLEET_MARGIN_M;
                for k in 0..16 {
                    let a = std::f64::consts::TAU * k as f64 / 16.0;
                    let l = to_local(est, Point::new(c.x + r * a.cos(), c.y + r * a.sin()));
                    local.push(LocalPoint {
                        x: l.x,
                        y: l.y,
                        mapped: false,
                    });
                }
            }
        }
    }

    /// The wanted velocity passes the safety layer and goes to the base (also a last stop
    /// after moving; nothing while idle and standing).
    fn drive_safely(
        &mut self,
        now: SimTime,
        local: &[LocalPoint],
        (wanted, max_speed): (Twist, f64),
        dt: f64,
        lag: f64,
        out: &mut Outputs,
    ) {
        self.safety.delay_s = lag;
        let safe: SafeCommand = self
            .safety
            .choose(local, self.last_cmd, wanted, dt, max_speed);
        self.info.nearest_gap_m = safe.nearest_gap_m;
        self.info.limited = safe.limited;
        self.info.emergency = safe.emergency;
        let idle = matches!(self.mode, Mode::Idle);
        let moving = safe.twist != Twist::default() || self.last_cmd != Twist::default();
        if !idle || moving {
            out.publish_lossy(
                self.keys.cmd_vel.clone(),
                &CmdVel {
                    stamp: now,
                    twist: safe.twist,
                },
            );
        }
        self.last_cmd = safe.twist;
    }

    /// The pose estimate, as of the odometry `odom`, with the path left to drive.
    fn publish_localization(&self, odom: &Odometry, floor: i32, est: Estimate, out: &mut Outputs) {
        let path = match &self.mode {
            Mode::Goal(run) => run
                .follower
                .remaining()
                .iter()
                .map(|p| [p.x, p.y])
                .collect(),
            _ => Vec::new(),
        };
        out.publish_lossy(
            self.keys.localization.clone(),
            &Localization {
                // The estimate is of the robot where the odometry last placed it.
                stamp: odom.stamp,
                floor,
                pose: est.pose,
                std_xy_m: est.std_xy_m,
                std_theta_rad: est.std_theta_rad,
                path,
            },
        );
    }
}

/// The map's outline around the robot, placed by the pose estimate `est`: the walls and
/// furniture beside and behind it, and those too near for the camera (robot frame).
fn outline_local(site: &Site, floor: i32, est: Pose, local: &mut Vec<LocalPoint>) {
    if let Some(o) = site.outline(floor) {
        o.near(point(est), OUTLINE_RANGE_M, |m| {
            let l = to_local(est, m);
            local.push(LocalPoint {
                x: l.x,
                y: l.y,
                mapped: true,
            });
        });
    }
}

/// Where the robot was when `scan` was taken, in the frame of the odometry sample `odom`:
/// sensors and odometry are sampled apart, and a turning robot has turned between them.
fn taken_at(odom: &Odometry, scan: &Scan) -> Pose {
    crate::pose::drift(
        odom.velocity,
        scan.stamp
            .secs_since(odom.stamp)
            .clamp(-MAX_SENSOR_SKEW_S, MAX_SENSOR_SKEW_S),
    )
}
