//! The navigation agent's settings: the base's limits, the safety layer, localization, and
//! blocked handling. Every field has a default for a CoBot-like robot (0.25 m radius, 1 m
//! tall, 0.75 m/s top speed) with the depth camera; a TOML/JSON table overrides what it names,
//! unknown fields are refused and [`NavConfig::check`] names the field that is wrong.

use serde::{Deserialize, Serialize};

/// Everything the navigation core is built with, besides the map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavConfig {
    pub base: BaseLimits,
    pub safety: SafetyConfig,
    pub localization: LocalizationConfig,
    pub blocked: BlockedConfig,
    /// Which scan feeds the safety layer and localization: `scan` (the depth camera, the
    /// default) or `laser` (a planar laser only — it cannot see table tops; kept for comparison).
    pub sensor: SensorChoice,
    /// Progress reports on `nav/status` at most this often, seconds.
    pub progress_period_s: f64,
    /// Within this distance of the goal (and heading) the robot has arrived.
    pub arrive_tolerance_m: f64,
    pub arrive_tolerance_rad: f64,
    /// The carrot the path follower steers to lies this far along the path.
    pub lookahead_m: f64,
}

impl Default for NavConfig {
    fn default() -> Self {
        Self {
            base: BaseLimits::default(),
            safety: SafetyConfig::default(),
            localization: LocalizationConfig::default(),
            blocked: BlockedConfig::default(),
            sensor: SensorChoice::Scan,
            progress_period_s: 0.5,
            arrive_tolerance_m: 0.12,
            arrive_tolerance_rad: 0.2,
            lookahead_m: 0.6,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorChoice {
    Scan,
    Laser,
}

/// The omnidirectional base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BaseLimits {
    pub radius_m: f64,
    pub max_speed_m_s: f64,
    /// Kept below the base's own limit (1 m/s² in the sim) so the base can follow.
    pub max_accel_m_s2: f64,
    /// Deceleration the safety layer counts on when it checks that it can stop in time.
    pub brake_decel_m_s2: f64,
    pub max_omega_rad_s: f64,
    pub max_alpha_rad_s2: f64,
}

impl Default for BaseLimits {
    fn default() -> Self {
        Self {
            radius_m: 0.25,
            max_speed_m_s: 0.75,
            max_accel_m_s2: 0.8,
            brake_decel_m_s2: 0.7,
            max_omega_rad_s: 1.4,
            max_alpha_rad_s2: 2.8,
        }
    }
}

/// The local planner / safety layer (dynamic window over omnidirectional velocities).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyConfig {
    /// Gap kept between the robot's rim and anything seen when it has stopped, metres.
    pub stop_gap_m: f64,
    /// The gap kept instead from what the map does not have (people, a chair, a table moved
    /// in): it may move, or stick out beside the robot where the camera does not look, metres.
    pub unmapped_gap_m: f64,
    /// Time between a command and the base acting on it, seconds (the reaction distance).
    pub reaction_s: f64,
    /// Near obstacles the map does not have (people, chairs, a trolley) the speed falls to
    /// `near_speed_m_s` at `near_gap_m` from the rim and is full again at `far_gap_m`.
    pub near_speed_m_s: f64,
    pub near_gap_m: f64,
    pub far_gap_m: f64,
    /// Moving in a direction the depth camera does not see (it looks ahead, 57°) is capped
    /// at this speed, and only what is remembered guards it.
    pub blind_speed_m_s: f64,
    /// Half the field of view treated as seen, radians (a little less than the camera's).
    pub seen_half_angle_rad: f64,
    /// Obstacles seen are remembered this long (the camera sees nothing closer than 0.5 m).
    pub memory_s: f64,
    /// Remembered obstacles farther than this from the robot are forgotten, metres.
    pub memory_range_m: f64,
    /// Samples per axis of the velocity window.
    pub window_samples: u32,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            stop_gap_m: 0.08,
            unmapped_gap_m: 0.15,
            reaction_s: 0.15,
            near_speed_m_s: 0.3,
            near_gap_m: 0.3,
            far_gap_m: 1.5,
            blind_speed_m_s: 0.05,
            seen_half_angle_rad: 25f64.to_radians(),
            memory_s: 10.0,
            memory_range_m: 3.0,
            window_samples: 11,
        }
    }
}

/// The particle filter against the vector map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocalizationConfig {
    pub particles: u32,
    /// Rays of each scan used (evenly picked).
    pub rays_used: u32,
    /// Standard deviation of a range reading around the map's surface, metres.
    pub hit_sigma_m: f64,
    /// Share of readings explained by things the map does not have (people, clutter).
    pub unexplained_share: f64,
    /// Motion noise: translation per metre, rotation per radian, rotation per metre.
    pub trans_noise_per_m: f64,
    pub rot_noise_per_rad: f64,
    pub rot_noise_per_m: f64,
    /// A scan is used once the robot moved this far or turned this much since the last one.
    pub update_min_m: f64,
    pub update_min_rad: f64,
    /// Spread of the particles around the first odometry pose, metres and radians.
    pub initial_sigma_m: f64,
    pub initial_sigma_rad: f64,
    /// Likelihood field cell, metres.
    pub field_cell_m: f64,
    pub seed: u64,
    /// Localize with the planar laser's scans while they come (CoBot-2's Hokuyo: 240° and
    /// 5.6 m see the walls beside the robot, where the depth camera's 57° and 4 m see nothing
    /// across an open lobby), and with the depth camera's while they do not. With
    /// `sensor = "laser"` the laser is used for both anyway.
    pub use_laser: bool,
}

impl Default for LocalizationConfig {
    fn default() -> Self {
        Self {
            particles: 400,
            rays_used: 31,
            hit_sigma_m: 0.12,
            unexplained_share: 0.3,
            trans_noise_per_m: 0.05,
            rot_noise_per_rad: 0.05,
            rot_noise_per_m: 0.02,
            update_min_m: 0.05,
            update_min_rad: 0.04,
            initial_sigma_m: 0.05,
            initial_sigma_rad: 0.02,
            field_cell_m: 0.05,
            seed: 7,
            use_laser: true,
        }
    }
}

/// When a path stays blocked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BlockedConfig {
    /// No progress along the path for this long counts as stalled: the obstacles ahead become
    /// temporary obstacles of the planner and it replans, seconds.
    pub stall_s: f64,
    /// With no way through for this long, the goal ends `Blocked`, seconds.
    pub give_up_s: f64,
    /// How often to try again while there is no way through, seconds.
    pub retry_s: f64,
    /// Temporary obstacles are forgotten after this long, seconds.
    pub obstacle_ttl_s: f64,
    /// Obstacle points within this distance of the path ahead block it, metres.
    pub path_corridor_m: f64,
    /// Look this far along the path for what blocks it, metres.
    pub path_ahead_m: f64,
    /// With no progress along the path for this long — whatever replanning found — the goal
    /// ends `Blocked`, seconds (a robot that keeps replanning the same way it cannot drive).
    pub stuck_s: f64,
    /// Stalled by something unmapped on the path ahead (people, perhaps), the robot says
    /// "Excuse me" and waits this long for them to make way before it replans, seconds.
    pub excuse_wait_s: f64,
    /// Still blocked, it asks again this often, seconds.
    pub excuse_every_s: f64,
}

impl Default for BlockedConfig {
    fn default() -> Self {
        Self {
            stall_s: 2.0,
            give_up_s: 20.0,
            retry_s: 2.0,
            obstacle_ttl_s: 120.0,
            path_corridor_m: 1.0,
            path_ahead_m: 4.0,
            stuck_s: 90.0,
            excuse_wait_s: 4.0,
            excuse_every_s: 10.0,
        }
    }
}

impl NavConfig {
    /// Refuses values the core cannot run with; the message names the field.
    pub fn check(&self) -> Result<(), String> {
        self.check_driving()?;
        self.safety.check()?;
        self.localization.check()?;
        self.blocked.check()
    }

    /// The base's limits and how goals are driven.
    fn check_driving(&self) -> Result<(), String> {
        let b = &self.base;
        for (w, v) in [
            ("base.radius_m", b.radius_m),
            ("base.max_speed_m_s", b.max_speed_m_s),
            ("base.max_accel_m_s2", b.max_accel_m_s2),
            ("base.brake_decel_m_s2", b.brake_decel_m_s2),
            ("base.max_omega_rad_s", b.max_omega_rad_s),
            ("base.max_alpha_rad_s2", b.max_alpha_rad_s2),
            ("progress_period_s", self.progress_period_s),
            ("arrive_tolerance_m", self.arrive_tolerance_m),
            ("arrive_tolerance_rad", self.arrive_tolerance_rad),
            ("lookahead_m", self.lookahead_m),
        ] {
            positive(w, v)?;
        }
        Ok(())
    }
}

impl SafetyConfig {
    fn check(&self) -> Result<(), String> {
        let s = self;
        for (w, v) in [
            ("safety.stop_gap_m", s.stop_gap_m),
            ("safety.unmapped_gap_m", s.unmapped_gap_m),
            ("safety.reaction_s", s.reaction_s),
            ("safety.near_gap_m", s.near_gap_m),
            ("safety.blind_speed_m_s", s.blind_speed_m_s),
        ] {
            non_negative(w, v)?;
        }
        for (w, v) in [
            ("safety.near_speed_m_s", s.near_speed_m_s),
            ("safety.seen_half_angle_rad", s.seen_half_angle_rad),
            ("safety.memory_s", s.memory_s),
            ("safety.memory_range_m", s.memory_range_m),
        ] {
            positive(w, v)?;
        }
        if !(s.far_gap_m.is_finite() && s.far_gap_m > s.near_gap_m) {
            return Err(format!(
                "safety.far_gap_m must be above safety.near_gap_m ({}), got {}",
                s.near_gap_m, s.far_gap_m
            ));
        }
        if !(3..=41).contains(&s.window_samples) {
            return Err(format!(
                "safety.window_samples must be within 3..=41, got {}",
                s.window_samples
            ));
        }
        Ok(())
    }
}

impl LocalizationConfig {
    fn check(&self) -> Result<(), String> {
        let l = self;
        if !(10..=20_000).contains(&l.particles) {
            return Err(format!(
                "localization.particles must be within 10..=20000, got {}",
                l.particles
            ));
        }
        if !(1..=4096).contains(&l.rays_used) {
            return Err(format!(
                "localization.rays_used must be within 1..=4096, got {}",
                l.rays_used
            ));
        }
        positive("localization.hit_sigma_m", l.hit_sigma_m)?;
        if !(l.unexplained_share > 0.0 && l.unexplained_share < 1.0) {
            return Err(format!(
                "localization.unexplained_share must be within (0, 1), got {}",
                l.unexplained_share
            ));
        }
        for (w, v) in [
            ("localization.trans_noise_per_m", l.trans_noise_per_m),
            ("localization.rot_noise_per_rad", l.rot_noise_per_rad),
            ("localization.rot_noise_per_m", l.rot_noise_per_m),
            ("localization.update_min_m", l.update_min_m),
            ("localization.update_min_rad", l.update_min_rad),
            ("localization.initial_sigma_m", l.initial_sigma_m),
            ("localization.initial_sigma_rad", l.initial_sigma_rad),
        ] {
            non_negative(w, v)?;
        }
        if !(l.field_cell_m.is_finite() && (0.01..=0.5).contains(&l.field_cell_m)) {
            return Err(format!(
                "localization.field_cell_m must be within 0.01..=0.5, got {}",
                l.field_cell_m
            ));
        }
        Ok(())
    }
}

impl BlockedConfig {
    fn check(&self) -> Result<(), String> {
        let k = self;
        for (w, v) in [
            ("blocked.stall_s", k.stall_s),
            ("blocked.give_up_s", k.give_up_s),
            ("blocked.retry_s", k.retry_s),
            ("blocked.stuck_s", k.stuck_s),
            ("blocked.obstacle_ttl_s", k.obstacle_ttl_s),
            ("blocked.path_corridor_m", k.path_corridor_m),
            ("blocked.path_ahead_m", k.path_ahead_m),
            ("blocked.excuse_wait_s", k.excuse_wait_s),
            ("blocked.excuse_every_s", k.excuse_every_s),
        ] {
            positive(w, v)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_pass_and_bad_values_are_named() {
        NavConfig::default().check().unwrap();
        let mut c = NavConfig::default();
        c.base.max_speed_m_s = f64::NAN;
        assert!(c.check().unwrap_err().contains("base.max_speed_m_s"));
        let mut c = NavConfig::default();
        c.safety.far_gap_m = 0.1;
        assert!(c.check().unwrap_err().contains("far_gap_m"));
        let mut c = NavConfig::default();
        c.localization.particles = 1;
        assert!(c.check().unwrap_err().contains("particles"));
    }

    #[test]
    fn unknown_fields_are_refused() {
        let err = serde_json::from_str::<NavConfig>(r#"{"base": {"speed": 1}}"#).unwrap_err();
        assert!(err.to_string().contains("speed"), "{err}");
        let c: NavConfig = serde_json::from_str(r#"{"sensor": "laser"}"#).unwrap();
        assert_eq!(c.sensor, SensorChoice::Laser);
    }
}
