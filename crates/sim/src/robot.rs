//! A robot's own state and the two pure models the world applies to it every step: the base
//! controller (a velocity command, clamped to the speed limits, reached under the
//! acceleration limits) and wheel odometry (the true motion, with seeded noise and drift).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::{ColliderHandle, RigidBodyHandle};
use umr_msgs::{Pose, Twist};

use crate::battery::Battery;
use crate::config::{OdometryConfig, RobotParams};

/// A robot of the fleet.
#[derive(Debug)]
pub(crate) struct Robot {
    pub id: String,
    pub floor: usize,
    /// `None` while it rides an elevator.
    pub body: Option<(RigidBodyHandle, ColliderHandle)>,
    /// The true pose (kept while it rides, for reports).
    pub pose: Pose,
    /// Velocity in the world frame after the last step (vx, vy, ω).
    pub velocity: (f64, f64, f64),
    /// The last accepted command (robot frame) and the step it came at.
    pub cmd: Twist,
    pub cmd_step: u64,
    pub odom: Odometer,
    pub battery: Battery,
    pub distance_m: f64,
    /// Colliders it touches now (a collision event is sent when a contact begins).
    pub touching: Vec<ColliderHandle>,
    pub ride: Option<Ride>,
    /// When the next report of each kind is due, in (fractional) physics steps.
    pub next_odom: f64,
    pub next_scan: f64,
    pub next_laser: f64,
    pub next_battery: f64,
}

/// An elevator ride in progress.
#[derive(Debug, Clone)]
pub(crate) struct Ride {
    pub elevator: usize,
    pub to_floor: usize,
    pub arrive_step: u64,
}

/// A velocity in the world frame: (vx, vy, ω).
pub type WorldVelocity = (f64, f64, f64);

/// The velocity the base reaches within `dt` when it is at `current` and asked for `cmd`
/// (robot frame, heading `theta`): the command is clamped to the speed limits (the linear part
/// as a vector, keeping its direction), then approached at most at the acceleration limits.
pub fn drive(
    current: WorldVelocity,
    cmd: Twist,
    theta: f64,
    params: &RobotParams,
    dt: f64,
) -> WorldVelocity {
    let (s, c) = theta.sin_cos();
    let mut tx = c * cmd.vx - s * cmd.vy;
    let mut ty = s * cmd.vx + c * cmd.vy;
    let speed = tx.hypot(ty);
    if speed > params.max_speed_m_s {
        let k = params.max_speed_m_s / speed;
        tx *= k;
        ty *= k;
    }
    let tw = cmd
        .omega
        .clamp(-params.max_omega_rad_s, params.max_omega_rad_s);
    let (dx, dy) = (tx - current.0, ty - current.1);
    let dv = dx.hypot(dy);
    let max_dv = params.max_accel_m_s2 * dt;
    let (vx, vy) = if dv > max_dv {
        (current.0 + dx * max_dv / dv, current.1 + dy * max_dv / dv)
    } else {
        (tx, ty)
    };
    let max_dw = params.max_alpha_rad_s2 * dt;
    let w = current.2 + (tw - current.2).clamp(-max_dw, max_dw);
    (vx, vy, w)
}

/// Whether a command is bad rather than merely fast: not finite, or beyond the refusal limits.
pub fn command_problem(cmd: &Twist, params: &RobotParams) -> Option<String> {
    if !(cmd.vx.is_finite() && cmd.vy.is_finite() && cmd.omega.is_finite()) {
        return Some(format!(
            "velocity must be finite, got ({}, {}, {})",
            cmd.vx, cmd.vy, cmd.omega
        ));
    }
    let speed = cmd.vx.hypot(cmd.vy);
    if speed > params.refuse_speed_m_s {
        return Some(format!(
            "speed {speed:.2} m/s is beyond any sane command (limit {} m/s)",
            params.refuse_speed_m_s
        ));
    }
    if cmd.omega.abs() > params.refuse_omega_rad_s {
        return Some(format!(
            "turn rate {:.2} rad/s is beyond any sane command (limit {} rad/s)",
            cmd.omega, params.refuse_omega_rad_s
        ));
    }
    None
}

/// Wheel odometry: integrates the true motion, each increment spoiled by noise that grows
/// with the distance driven and the angle turned, plus a systematic heading drift and scale
/// error. Its own seeded generator keeps every robot's noise independent of the others'.
#[derive(Debug, Clone)]
pub struct Odometer {
    pub pose: Pose,
    rng: ChaCha8Rng,
}

impl Odometer {
    pub fn new(start: Pose, rng: ChaCha8Rng) -> Self {
        Self { pose: start, rng }
    }

    /// Adds one step's true motion `from` → `to` (map frame).
    pub fn update(&mut self, from: Pose, to: Pose, cfg: &OdometryConfig) {
        // The true increment in the robot's frame at the start of the step.
        let (s, c) = from.theta.sin_cos();
        let (wx, wy) = (to.x - from.x, to.y - from.y);
        let dx = c * wx + s * wy;
        let dy = -s * wx + c * wy;
        let dth = wrap_angle(to.theta - from.theta);
        let dist = dx.hypot(dy);
        let k = 1.0 + cfg.scale_error;
        let mut ex = dx * k;
        let mut ey = dy * k;
        let mut eth = dth + cfg.heading_drift_rad_per_m * dist;
        if dist > 0.0 && cfg.trans_sigma_per_sqrt_m > 0.0 {
            let sigma = cfg.trans_sigma_per_sqrt_m * dist.sqrt();
            ex += sigma * gaussian(&mut self.rng);
            ey += sigma * gaussian(&mut self.rng);
        }
        if dth != 0.0 && cfg.rot_sigma_per_sqrt_rad > 0.0 {
            eth += cfg.rot_sigma_per_sqrt_rad * dth.abs().sqrt() * gaussian(&mut self.rng);
        }
        let (s, c) = self.pose.theta.sin_cos();
        self.pose.x += c * ex - s * ey;
        self.pose.y += s * ex + c * ey;
        self.pose.theta = wrap_angle(self.pose.theta + eth);
    }
}

/// A standard normal draw (Box–Muller; one of the pair is enough here).
pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The angle in (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn drive_clamps_speed_and_acceleration() {
        let p = RobotParams::default();
        let fast = Twist {
            vx: 3.0,
            vy: 0.0,
            omega: 9.0,
        };
        // From rest, one 20 ms step gains at most max_accel · dt.
        let v = drive((0.0, 0.0, 0.0), fast, 0.0, &p, 0.02);
        assert!((v.0 - 0.02).abs() < 1e-12 && v.1 == 0.0, "{v:?}");
        assert!((v.2 - 0.06).abs() < 1e-12);
        // Given time, it settles at the speed limit, in the heading's direction.
        let mut v = (0.0, 0.0, 0.0);
        for _ in 0..200 {
            v = drive(v, fast, std::f64::consts::FRAC_PI_2, &p, 0.02);
        }
        assert!(v.0.abs() < 1e-9 && (v.1 - 0.75).abs() < 1e-9, "{v:?}");
        assert!((v.2 - 1.5).abs() < 1e-9);
    }

    #[test]
    fn bad_commands_are_named() {
        let p = RobotParams::default();
        let ok = Twist {
            vx: 0.9,
            vy: 0.0,
            omega: 0.0,
        };
        assert_eq!(command_problem(&ok, &p), None);
        for bad in [
            Twist {
                vx: f64::NAN,
                vy: 0.0,
                omega: 0.0,
            },
            Twist {
                vx: 0.0,
                vy: 0.0,
                omega: f64::INFINITY,
            },
            Twist {
                vx: 100.0,
                vy: 0.0,
                omega: 0.0,
            },
            Twist {
                vx: 0.0,
                vy: 0.0,
                omega: -50.0,
            },
        ] {
            assert!(command_problem(&bad, &p).is_some(), "{bad:?}");
        }
    }

    #[test]
    fn odometry_without_noise_is_exact_and_noise_is_seeded() {
        let exact = OdometryConfig {
            trans_sigma_per_sqrt_m: 0.0,
            rot_sigma_per_sqrt_rad: 0.0,
            heading_drift_rad_per_m: 0.0,
            ..OdometryConfig::default()
        };
        let start = Pose {
            x: 1.0,
            y: 2.0,
            theta: 0.3,
        };
        let mut o = Odometer::new(start, ChaCha8Rng::seed_from_u64(7));
        let mut truth = start;
        for i in 0..100 {
            let next = Pose {
                x: truth.x + 0.01 * truth.theta.cos(),
                y: truth.y + 0.01 * truth.theta.sin(),
                theta: truth.theta + if i % 2 == 0 { 0.01 } else { 0.0 },
            };
            o.update(truth, next, &exact);
            truth = next;
        }
        assert!((o.pose.x - truth.x).abs() < 1e-9 && (o.pose.y - truth.y).abs() < 1e-9);
        assert!((o.pose.theta - truth.theta).abs() < 1e-9);

        let noisy = OdometryConfig::default();
        let run = |seed| {
            let mut o = Odometer::new(start, ChaCha8Rng::seed_from_u64(seed));
            o.update(start, Pose { x: 2.0, ..start }, &noisy);
            o.pose
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }

    #[test]
    fn angles_wrap() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
    }
}
