//! The sim's configuration: the physics step, the clock, the robots and their sensors, the
//! battery model and the people. Every field has a default describing a CoBot-like robot in
//! an office; a TOML `[sim]` table (or JSON) overrides what it names, and unknown fields are
//! refused. [`SimConfig::check`] refuses values the world could not run with.

use serde::{Deserialize, Serialize};

/// Everything the world is built with, besides the building.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Fixed physics step, seconds.
    pub physics_dt_s: f64,
    /// Simulated time at the start: ms since the Unix epoch.
    pub start_ms: i64,
    /// Real-time factor for the agent: 1 = live, 50 = fifty times faster, 0 = as fast as possible.
    pub rtf: f64,
    /// Seed of every random draw (odometry noise, wandering people).
    pub seed: u64,
    /// The sim agent does not run a robot on for longer than this (simulated seconds) on one
    /// velocity command: when its controller has not answered by then (a loaded machine, a
    /// high real-time factor), the sim waits for it — a while — instead of running on, so
    /// the real-time factor falls rather than the loop's timing. 0 never waits.
    pub control_wait_s: f64,
    pub robot: RobotParams,
    pub odometry: OdometryConfig,
    pub depth_camera: DepthCameraConfig,
    pub laser: LaserConfig,
    pub camera: CameraConfig,
    pub battery: BatteryConfig,
    pub people: PeopleConfig,
    /// The robots, each starting at a named location (usually its dock).
    pub robots: Vec<RobotSpawn>,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            physics_dt_s: 0.02,
            // 2011-03-01 08:00 UTC: a weekday morning, as in the paper's deployment.
            start_ms: 1_298_966_400_000,
            rtf: 1.0,
            seed: 1,
            control_wait_s: 0.15,
            robot: RobotParams::default(),
            odometry: OdometryConfig::default(),
            depth_camera: DepthCameraConfig::default(),
            laser: LaserConfig::default(),
            camera: CameraConfig::default(),
            battery: BatteryConfig::default(),
            people: PeopleConfig::default(),
            robots: Vec::new(),
        }
    }
}

/// The base every robot shares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotParams {
    pub radius_m: f64,
    pub height_m: f64,
    pub mass_kg: f64,
    pub max_speed_m_s: f64,
    pub max_accel_m_s2: f64,
    pub max_omega_rad_s: f64,
    pub max_alpha_rad_s2: f64,
    /// A command faster than this (m/s, or rad/s for the turn rate × radius) is refused as
    /// bad rather than clamped to the limits above.
    pub refuse_speed_m_s: f64,
    pub refuse_omega_rad_s: f64,
    /// The base stops by itself when no command came for this long (a dead link), seconds.
    pub cmd_timeout_s: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            radius_m: 0.25,
            height_m: 1.0,
            mass_kg: 50.0,
            max_speed_m_s: 0.75,
            max_accel_m_s2: 1.0,
            max_omega_rad_s: 1.5,
            max_alpha_rad_s2: 3.0,
            refuse_speed_m_s: 5.0,
            refuse_omega_rad_s: 10.0,
            cmd_timeout_s: 0.5,
        }
    }
}

/// Wheel odometry error: per metre driven and per radian turned, plus a steady heading drift.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryConfig {
    pub rate_hz: f64,
    /// Standard deviation of the translation error per √metre driven.
    pub trans_sigma_per_sqrt_m: f64,
    /// Standard deviation of the heading error per √radian turned.
    pub rot_sigma_per_sqrt_rad: f64,
    /// Systematic heading drift per metre driven, radians (a slightly uneven wheel).
    pub heading_drift_rad_per_m: f64,
    /// Systematic scale error of the distance driven (0.01 = reads 1 % long).
    pub scale_error: f64,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        Self {
            rate_hz: 20.0,
            trans_sigma_per_sqrt_m: 0.01,
            rot_sigma_per_sqrt_rad: 0.01,
            heading_drift_rad_per_m: 0.001,
            scale_error: 0.0,
        }
    }
}

/// The depth camera, flattened to a scan: the nearest thing each ray meets in the heights the
/// camera sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthCameraConfig {
    pub rate_hz: f64,
    pub fov_deg: f64,
    pub rays: u32,
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// Heights above the floor the camera sees within its range, metres.
    pub band_bottom_m: f64,
    pub band_top_m: f64,
}

impl Default for DepthCameraConfig {
    fn default() -> Self {
        Self {
            rate_hz: 10.0,
            fov_deg: 57.0,
            rays: 64,
            range_min_m: 0.5,
            range_max_m: 4.0,
            band_bottom_m: 0.05,
            band_top_m: 1.5,
        }
    }
}

/// The planar laser (CoBot-2's Hokuyo): a single plane at `height_m`. Navigation localizes
/// with it; `enabled = false` models a robot without one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaserConfig {
    pub enabled: bool,
    pub rate_hz: f64,
    pub fov_deg: f64,
    pub rays: u32,
    pub range_min_m: f64,
    pub range_max_m: f64,
    pub height_m: f64,
}

impl Default for LaserConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            rate_hz: 10.0,
            fov_deg: 240.0,
            rays: 241,
            range_min_m: 0.02,
            range_max_m: 5.6,
            height_m: 0.3,
        }
    }
}

/// The telepresence camera (images on request).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    pub height_m: f64,
    pub hfov_deg: f64,
    pub vfov_deg: f64,
    pub width: u32,
    pub height: u32,
    pub range_m: f64,
    pub ceiling_m: f64,
    pub jpeg_quality: u8,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            height_m: 1.1,
            hfov_deg: 60.0,
            vfov_deg: 45.0,
            width: 320,
            height: 240,
            range_m: 15.0,
            ceiling_m: 2.7,
            jpeg_quality: 80,
        }
    }
}

/// Battery: fractions of a full charge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BatteryConfig {
    pub initial: f64,
    /// Drain per metre driven.
    pub drain_per_m: f64,
    /// Drain per hour, whatever the robot does (computers, sensors).
    pub drain_per_hour: f64,
    /// Charge gained per hour on the dock.
    pub charge_per_hour: f64,
    /// A robot whose centre is this close to a dock's pose, and slower than
    /// `dock_speed_m_s`, is charging.
    pub dock_radius_m: f64,
    pub dock_speed_m_s: f64,
    pub rate_hz: f64,
}

impl Default for BatteryConfig {
    fn default() -> Self {
        Self {
            initial: 1.0,
            // About 10 km on a charge from driving alone, 8 hours idle.
            drain_per_m: 1.0e-4,
            drain_per_hour: 0.125,
            charge_per_hour: 0.5,
            dock_radius_m: 0.3,
            dock_speed_m_s: 0.05,
            rate_hz: 1.0,
        }
    }
}

/// People walking in the building.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PeopleConfig {
    pub radius_m: f64,
    pub height_m: f64,
    pub speed_m_s: f64,
    /// How long a wanderer stays at each location, seconds (uniform in [min, max]).
    pub pause_min_s: f64,
    pub pause_max_s: f64,
    /// A walking person waits while a robot is this close ahead (centre to centre, beyond the
    /// two radii), metres; 0 walks into robots.
    pub yield_gap_m: f64,
}

impl Default for PeopleConfig {
    fn default() -> Self {
        Self {
            radius_m: 0.22,
            height_m: 1.75,
            speed_m_s: 1.2,
            pause_min_s: 2.0,
            pause_max_s: 20.0,
            yield_gap_m: 0.6,
        }
    }
}

/// One robot of the fleet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpawn {
    /// Its id on the bus (`cobot1`).
    pub id: String,
    /// The location where it starts (its dock).
    pub start: String,
}

impl SimConfig {
    /// Refuses a configuration the world cannot run: non-finite or non-positive rates and
    /// sizes, inverted ranges, bad robot ids. The message names the field.
    pub fn check(&self) -> Result<(), String> {
        self.check_clock()?;
        self.robot.check()?;
        self.odometry.check()?;
        self.depth_camera.check()?;
        self.laser.check()?;
        self.camera.check()?;
        self.battery.check()?;
        self.people.check()?;
        self.check_robot_ids()
    }

    /// The physics step and the pace.
    fn check_clock(&self) -> Result<(), String> {
        positive("physics_dt_s", self.physics_dt_s)?;
        if self.physics_dt_s > 0.1 {
            return Err(format!(
                "physics_dt_s must be at most 0.1 s, got {}",
                self.physics_dt_s
            ));
        }
        non_negative("rtf", self.rtf)?;
        non_negative("control_wait_s", self.control_wait_s)
    }

    /// Every robot has a valid id of its own.
    fn check_robot_ids(&self) -> Result<(), String> {
        let mut seen = std::collections::BTreeSet::new();
        for spawn in &self.robots {
            if !umr_msgs::keys::valid_id(&spawn.id) {
                return Err(format!(
                    "robot id {:?} must be 1 to 64 ASCII letters, digits, '-' or '_'",
                    spawn.id
                ));
            }
            if !seen.insert(spawn.id.as_str()) {
                return Err(format!("robot id {:?} appears twice", spawn.id));
            }
        }
        Ok(())
    }
}

impl RobotParams {
    fn check(&self) -> Result<(), String> {
        let r = self;
        for (what, v) in [
            ("robot.radius_m", r.radius_m),
            ("robot.height_m", r.height_m),
            ("robot.mass_kg", r.mass_kg),
            ("robot.max_speed_m_s", r.max_speed_m_s),
            ("robot.max_accel_m_s2", r.max_accel_m_s2),
            ("robot.max_omega_rad_s", r.max_omega_rad_s),
            ("robot.max_alpha_rad_s2", r.max_alpha_rad_s2),
            ("robot.refuse_speed_m_s", r.refuse_speed_m_s),
            ("robot.refuse_omega_rad_s", r.refuse_omega_rad_s),
            ("robot.cmd_timeout_s", r.cmd_timeout_s),
        ] {
            positive(what, v)?;
        }
        Ok(())
    }
}

impl OdometryConfig {
    fn check(&self) -> Result<(), String> {
        let o = self;
        positive("odometry.rate_hz", o.rate_hz)?;
        non_negative("odometry.trans_sigma_per_sqrt_m", o.trans_sigma_per_sqrt_m)?;
        non_negative("odometry.rot_sigma_per_sqrt_rad", o.rot_sigma_per_sqrt_rad)?;
        if !o.heading_drift_rad_per_m.is_finite() || !o.scale_error.is_finite() {
            return Err("odometry drift and scale error must be finite".into());
        }
        Ok(())
    }
}

impl DepthCameraConfig {
    fn check(&self) -> Result<(), String> {
        let d = self;
        positive("depth_camera.rate_hz", d.rate_hz)?;
        check_fan(
            "depth_camera",
            d.fov_deg,
            d.rays,
            d.range_min_m,
            d.range_max_m,
        )?;
        if !(d.band_bottom_m.is_finite() && d.band_top_m.is_finite())
            || d.band_bottom_m >= d.band_top_m
        {
            return Err("depth_camera band_bottom_m must be below band_top_m".into());
        }
        Ok(())
    }
}

impl LaserConfig {
    fn check(&self) -> Result<(), String> {
        let l = self;
        positive("laser.rate_hz", l.rate_hz)?;
        check_fan("laser", l.fov_deg, l.rays, l.range_min_m, l.range_max_m)?;
        non_negative("laser.height_m", l.height_m)
    }
}

impl CameraConfig {
    fn check(&self) -> Result<(), String> {
        let c = self;
        positive("camera.height_m", c.height_m)?;
        positive("camera.range_m", c.range_m)?;
        positive("camera.ceiling_m", c.ceiling_m)?;
        for (what, v) in [
            ("camera.hfov_deg", c.hfov_deg),
            ("camera.vfov_deg", c.vfov_deg),
        ] {
            if !(v.is_finite() && v > 1.0 && v < 170.0) {
                return Err(format!("{what} must be within 1..170 degrees, got {v}"));
            }
        }
        Ok(())
    }
}

impl BatteryConfig {
    fn check(&self) -> Result<(), String> {
        let b = self;
        if !(0.0..=1.0).contains(&b.initial) {
            return Err(format!(
                "battery.initial must be within 0..=1, got {}",
                b.initial
            ));
        }
        non_negative("battery.drain_per_m", b.drain_per_m)?;
        non_negative("battery.drain_per_hour", b.drain_per_hour)?;
        non_negative("battery.charge_per_hour", b.charge_per_hour)?;
        positive("battery.dock_radius_m", b.dock_radius_m)?;
        non_negative("battery.dock_speed_m_s", b.dock_speed_m_s)?;
        positive("battery.rate_hz", b.rate_hz)
    }
}

impl PeopleConfig {
    fn check(&self) -> Result<(), String> {
        let p = self;
        positive("people.radius_m", p.radius_m)?;
        positive("people.height_m", p.height_m)?;
        positive("people.speed_m_s", p.speed_m_s)?;
        non_negative("people.pause_min_s", p.pause_min_s)?;
        non_negative("people.yield_gap_m", p.yield_gap_m)?;
        if !(p.pause_max_s.is_finite() && p.pause_max_s >= p.pause_min_s) {
            return Err("people.pause_max_s must be >= people.pause_min_s".into());
        }
        Ok(())
    }
}

/// `what` must be a finite number above 0.
fn positive(what: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("{what} must be a positive number, got {v}"))
    }
}

/// `what` must be a finite number, 0 or above.
fn non_negative(what: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(format!("{what} must be a finite number >= 0, got {v}"))
    }
}

fn check_fan(what: &str, fov_deg: f64, rays: u32, min_m: f64, max_m: f64) -> Result<(), String> {
    if !(fov_deg.is_finite() && fov_deg > 0.0 && fov_deg <= 360.0) {
        return Err(format!(
            "{what}.fov_deg must be within (0, 360], got {fov_deg}"
        ));
    }
    if !(1..=4096).contains(&rays) {
        return Err(format!("{what}.rays must be within 1..=4096, got {rays}"));
    }
    if !(min_m.is_finite() && max_m.is_finite() && 0.0 <= min_m && min_m < max_m) {
        return Err(format!(
            "{what} needs 0 <= range_min_m < range_max_m, got {min_m} and {max_m}"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_pass_and_bad_values_are_named() {
        SimConfig::default().check().unwrap();
        let c = SimConfig {
            physics_dt_s: f64::NAN,
            ..SimConfig::default()
        };
        assert!(c.check().unwrap_err().contains("physics_dt_s"));
        let mut c = SimConfig::default();
        c.depth_camera.range_min_m = 5.0;
        assert!(c.check().unwrap_err().contains("depth_camera"));
        let c = SimConfig {
            robots: vec![
                RobotSpawn {
                    id: "a".into(),
                    start: "d".into(),
                },
                RobotSpawn {
                    id: "a".into(),
                    start: "d".into(),
                },
            ],
            ..SimConfig::default()
        };
        assert!(c.check().unwrap_err().contains("twice"));
    }

    #[test]
    fn unknown_fields_are_refused() {
        let err = serde_json::from_str::<SimConfig>(r#"{"physics_dt": 0.01}"#).unwrap_err();
        assert!(err.to_string().contains("physics_dt"), "{err}");
        let c: SimConfig = serde_json::from_str(r#"{"laser": {"enabled": true}}"#).unwrap();
        assert!(c.laser.enabled);
        assert_eq!(c.laser.rays, 241);
    }
}
