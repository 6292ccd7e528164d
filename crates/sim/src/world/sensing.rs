//! What the robots' sensors report, each at its own rate: the battery, wheel odometry with
//! the ground truth beside it, the depth camera flattened to a scan, the planar laser; and the
//! camera's pictures, on request.

use rapier2d::prelude::RigidBodyHandle;
use umr_msgs::{BatteryState, CameraImage, CameraRequest, Odometry, Scan, SimTime, Twist};

use super::{Periods, SimOutput, World};
use crate::camera::{self, View};
use crate::config::SimConfig;
use crate::sensors::{self, Fan, Heights};
use crate::SimError;

impl Periods {
    pub fn new(config: &SimConfig) -> Periods {
        let dt = config.physics_dt_s;
        Periods {
            odom: period(config.odometry.rate_hz, dt),
            scan: period(config.depth_camera.rate_hz, dt),
            laser: period(config.laser.rate_hz, dt),
            battery: period(config.battery.rate_hz, dt),
            cmd_timeout: ((config.robot.cmd_timeout_s / dt).round() as u64).max(1),
        }
    }
}

/// A report period in physics steps; fractional, so that 20 Hz on 50 Hz steps is exact on
/// average (a report every 2 or 3 steps), never faster than one report a step.
fn period(rate_hz: f64, dt: f64) -> f64 {
    (1.0 / (rate_hz * dt)).max(1.0)
}

/// Whether a report is due at `step`; if so, moves `next` on by `period`.
fn due(next: &mut f64, period: f64, step: u64) -> bool {
    let now = step as f64;
    if now + 1e-9 < *next {
        return false;
    }
    *next += period;
    if *next <= now {
        *next = now + period;
    }
    true
}

fn scan_msg(stamp: SimTime, fan: &Fan, ranges: Vec<Option<f32>>) -> Scan {
    Scan {
        stamp,
        angle_min: fan.angle_min(),
        angle_step: fan.angle_step(),
        range_min_m: fan.range_min_m,
        range_max_m: fan.range_max_m,
        ranges,
    }
}

impl World {
    /// Robot `ri`'s reports that are due at `step`; a robot riding an elevator reports only
    /// its battery.
    pub(super) fn sense(&mut self, ri: usize, step: u64, stamp: SimTime) {
        self.report_battery(ri, step, stamp);
        let Some((bh, _)) = self.robots[ri].body else {
            return;
        };
        self.report_odometry(ri, step, stamp);
        self.report_depth_scan(ri, bh, step, stamp);
        if self.cfg.laser.enabled {
            self.report_laser(ri, bh, step, stamp);
        }
    }

    fn report_battery(&mut self, ri: usize, step: u64, stamp: SimTime) {
        let r = &mut self.robots[ri];
        if due(&mut r.next_battery, self.periods.battery, step) {
            self.outbox.push(SimOutput::Battery {
                robot: r.id.clone(),
                state: BatteryState {
                    stamp,
                    charge: r.battery.charge,
                    charging: r.battery.charging,
                },
            });
        }
    }

    /// Odometry, and the ground truth at the same instant.
    fn report_odometry(&mut self, ri: usize, step: u64, stamp: SimTime) {
        let r = &mut self.robots[ri];
        if !due(&mut r.next_odom, self.periods.odom, step) {
            return;
        }
        let level = self.floors[r.floor].level;
        let (s, c) = r.pose.theta.sin_cos();
        let (vx, vy, w) = r.velocity;
        // Velocity in the robot's own frame.
        let velocity = Twist {
            vx: c * vx + s * vy,
            vy: -s * vx + c * vy,
            omega: w,
        };
        self.outbox.push(SimOutput::Odometry {
            robot: r.id.clone(),
            odom: Odometry {
                stamp,
                floor: level,
                pose: r.odom.pose,
                velocity,
            },
        });
        self.outbox.push(SimOutput::GroundTruth {
            robot: r.id.clone(),
            odom: Odometry {
                stamp,
                floor: level,
                pose: r.pose,
                velocity,
            },
        });
    }

    fn report_depth_scan(&mut self, ri: usize, bh: RigidBodyHandle, step: u64, stamp: SimTime) {
        if !due(&mut self.robots[ri].next_scan, self.periods.scan, step) {
            return;
        }
        let d = &self.cfg.depth_camera;
        let fan = Fan {
            fov_rad: d.fov_deg.to_radians(),
            rays: d.rays,
            range_min_m: d.range_min_m,
            range_max_m: d.range_max_m,
        };
        let heights = Heights::Range(d.band_bottom_m as f32, d.band_top_m as f32);
        let scan = self.cast_scan(ri, bh, &fan, heights, stamp);
        let robot = self.robots[ri].id.clone();
        self.outbox.push(SimOutput::Scan { robot, scan });
    }

    fn report_laser(&mut self, ri: usize, bh: RigidBodyHandle, step: u64, stamp: SimTime) {
        if !due(&mut self.robots[ri].next_laser, self.periods.laser, step) {
            return;
        }
        let l = &self.cfg.laser;
        let fan = Fan {
            fov_rad: l.fov_deg.to_radians(),
            rays: l.rays,
            range_min_m: l.range_min_m,
            range_max_m: l.range_max_m,
        };
        let heights = Heights::Plane(l.height_m as f32);
        let scan = self.cast_scan(ri, bh, &fan, heights, stamp);
        let robot = self.robots[ri].id.clone();
        self.outbox.push(SimOutput::Laser { robot, scan });
    }

    /// A scan of `fan` in `heights` from robot `ri`, which does not see its own body `bh`.
    fn cast_scan(
        &self,
        ri: usize,
        bh: RigidBodyHandle,
        fan: &Fan,
        heights: Heights,
        stamp: SimTime,
    ) -> Scan {
        let r = &self.robots[ri];
        let query = self.floors[r.floor].phys.query_pipeline();
        let ranges = sensors::scan(
            &query,
            r.pose.x,
            r.pose.y,
            r.pose.theta,
            fan,
            heights,
            Some(bh),
        );
        scan_msg(stamp, fan, ranges)
    }

    /// A camera picture from the robot, as the request asks (pan, tilt, size, PNG or JPEG).
    pub fn camera_image(&self, robot: &str, req: &CameraRequest) -> Result<CameraImage, SimError> {
        use base64::Engine as _;
        let r = &self.robots[self
            .robot_index(robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?];
        let bad = |detail: String| SimError::BadCommand {
            robot: robot.to_string(),
            detail,
        };
        umr_msgs::Validate::validate(req).map_err(bad)?;
        let c = &self.cfg.camera;
        let view = View {
            x: r.pose.x,
            y: r.pose.y,
            z_m: c.height_m,
            yaw: r.pose.theta + req.pan,
            tilt: req.tilt.clamp(-1.2, 1.2),
            hfov_rad: c.hfov_deg.to_radians(),
            vfov_rad: c.vfov_deg.to_radians(),
            width: req.width.unwrap_or(c.width),
            height: req.height.unwrap_or(c.height),
            range_m: c.range_m,
            ceiling_m: c.ceiling_m,
        };
        let query = self.floors[r.floor].phys.query_pipeline();
        let image = camera::render(&query, &view, r.body.map(|(b, _)| b));
        let format = req.format.clone().unwrap_or_else(|| "png".into());
        let bytes = match format.as_str() {
            "jpeg" => image.to_jpeg(c.jpeg_quality),
            _ => image.to_png(),
        }
        .map_err(|e| bad(e.to_string()))?;
        Ok(CameraImage {
            stamp: self.now(),
            format,
            width: image.width,
            height: image.height,
            data_base64: base64::engine::general_purpose::STANDARD.encode(bytes),
        })
    }
}
