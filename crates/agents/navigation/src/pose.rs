//! Planar pose arithmetic: composing and inverting SE(2) transforms, wrapping angles.
//! Poses are [`umr_msgs::Pose`] (map or odometry frame); points are [`umr_map::Point`].

use umr_map::Point;
use umr_msgs::Pose;

/// `a` wrapped into (-π, π].
pub fn wrap(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

/// `a ∘ b`: the pose `b` (expressed in `a`'s frame) in `a`'s parent frame.
pub fn compose(a: Pose, b: Pose) -> Pose {
    let (s, c) = a.theta.sin_cos();
    Pose {
        x: a.x + c * b.x - s * b.y,
        y: a.y + s * b.x + c * b.y,
        theta: wrap(a.theta + b.theta),
    }
}

/// The inverse transform of `a`.
pub fn inverse(a: Pose) -> Pose {
    let (s, c) = a.theta.sin_cos();
    Pose {
        x: -c * a.x - s * a.y,
        y: s * a.x - c * a.y,
        theta: wrap(-a.theta),
    }
}

/// `b` seen from `a`: `inverse(a) ∘ b` (the motion from `a` to `b` in `a`'s frame).
pub fn between(a: Pose, b: Pose) -> Pose {
    compose(inverse(a), b)
}

/// The point `p` given in the frame of `pose`, in the pose's parent frame.
pub fn to_parent(pose: Pose, p: Point) -> Point {
    let (s, c) = pose.theta.sin_cos();
    Point::new(pose.x + c * p.x - s * p.y, pose.y + s * p.x + c * p.y)
}

/// The parent-frame point `p` in the frame of `pose`.
pub fn to_local(pose: Pose, p: Point) -> Point {
    let (s, c) = pose.theta.sin_cos();
    let (dx, dy) = (p.x - pose.x, p.y - pose.y);
    Point::new(c * dx + s * dy, -s * dx + c * dy)
}

/// Where a base driving at `twist` (its own frame) for `t_s` seconds gets to, as a pose in its
/// frame at the start: the velocity turns with the base, so it drives an arc (the chord of
/// which points along the velocity turned by half the turn).
pub fn drift(twist: umr_msgs::Twist, t_s: f64) -> Pose {
    let phi = twist.omega * t_s;
    let half = phi / 2.0;
    let chord = if half.abs() < 1e-9 {
        t_s
    } else {
        t_s * half.sin() / half
    };
    let (s, c) = half.sin_cos();
    Pose {
        x: (c * twist.vx - s * twist.vy) * chord,
        y: (s * twist.vx + c * twist.vy) * chord,
        theta: phi,
    }
}

pub fn point(p: Pose) -> Point {
    Point::new(p.x, p.y)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Pose, b: Pose) -> bool {
        (a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9 && wrap(a.theta - b.theta).abs() < 1e-9
    }

    #[test]
    fn compose_and_between_are_inverse() {
        let a = Pose {
            x: 1.0,
            y: -2.0,
            theta: 2.5,
        };
        let b = Pose {
            x: -0.3,
            y: 0.7,
            theta: -2.9,
        };
        assert!(close(compose(a, between(a, b)), b));
        assert!(close(compose(a, inverse(a)), Pose::default()));
        let p = Point::new(0.4, -1.1);
        let q = to_local(a, to_parent(a, p));
        assert!((q.x - p.x).abs() < 1e-12 && (q.y - p.y).abs() < 1e-12);
    }

    #[test]
    fn drift_follows_the_turning_base() {
        let tw = |vx, vy, omega| umr_msgs::Twist { vx, vy, omega };
        // Straight on: no turn.
        let d = drift(tw(0.5, 0.0, 0.0), 0.2);
        assert!(close(
            d,
            Pose {
                x: 0.1,
                y: 0.0,
                theta: 0.0
            }
        ));
        // Turning left while driving ahead: it ends up left of straight ahead, turned.
        let d = drift(tw(0.5, 0.0, 1.0), 0.4);
        assert!((d.theta - 0.4).abs() < 1e-12);
        assert!(d.y > 0.0 && d.x < 0.2);
        // On the arc: radius 0.5 m, 0.4 rad.
        let (ax, ay) = (0.5 * 0.4f64.sin(), 0.5 * (1.0 - 0.4f64.cos()));
        assert!((d.x - ax).hypot(d.y - ay) < 1e-12, "{d:?}");
        // Sideways (an omnidirectional base), and no time: nothing.
        let d = drift(tw(0.0, -0.3, 0.0), 1.0);
        assert!(close(
            d,
            Pose {
                x: 0.0,
                y: -0.3,
                theta: 0.0
            }
        ));
        assert!(close(drift(tw(0.7, 0.2, 1.5), 0.0), Pose::default()));
    }

    #[test]
    fn wrap_stays_in_range() {
        for a in [-10.0, -3.2, 0.0, 3.2, 7.0, std::f64::consts::PI] {
            let w = wrap(a);
            assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI + 1e-12);
            assert!(
                ((w - a) / std::f64::consts::TAU).fract().abs() < 1e-9
                    || ((w - a) / std::f64::consts::TAU).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
