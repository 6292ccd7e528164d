//! Range sensors from parry ray casts: a fan of rays from the robot's centre, each reporting
//! the nearest collider whose height band the sensor sees. The depth camera sees a range of
//! heights (so table tops and chair seats), the planar laser a single plane (legs only).

use rapier2d::math::Vector;
use rapier2d::parry::bounding_volume::Aabb;
use rapier2d::prelude::{QueryPipeline, Ray, RigidBodyHandle};

use crate::tag::Tag;

/// Which heights a sensor sees.
#[derive(Debug, Clone, Copy)]
pub enum Heights {
    /// A horizontal plane (a planar laser).
    Plane(f32),
    /// Everything between these heights (a depth camera's view, flattened).
    Range(f32, f32),
}

impl Heights {
    pub fn sees(&self, tag: &Tag) -> bool {
        match *self {
            Heights::Plane(z) => tag.contains(z),
            Heights::Range(lo, hi) => tag.overlaps(lo, hi),
        }
    }
}

/// A fan of evenly spaced rays.
#[derive(Debug, Clone, Copy)]
pub struct Fan {
    pub fov_rad: f64,
    pub rays: u32,
    pub range_min_m: f64,
    pub range_max_m: f64,
}

impl Fan {
    pub fn angle_min(&self) -> f64 {
        if self.rays <= 1 {
            0.0
        } else {
            -self.fov_rad / 2.0
        }
    }

    pub fn angle_step(&self) -> f64 {
        if self.rays <= 1 {
            0.0
        } else {
            self.fov_rad / f64::from(self.rays - 1)
        }
    }
}

/// Ranges along the fan from `(x, y)` facing `heading`, ignoring the robot's own body. A ray
/// that meets nothing within range — or something nearer than the sensor's minimum range,
/// which it cannot measure — reads `None`.
///
/// Every ray is a parry ray cast, but not through the whole floor's BVH: one query collects
/// the colliders within range that the sensor sees, and each is cast against only the rays
/// inside its angular extent, nearest hit so far as the cut-off. An office floor has thousands
/// of furniture parts; a ray meets a handful.
pub fn scan(
    query: &QueryPipeline<'_>,
    x: f64,
    y: f64,
    heading: f64,
    fan: &Fan,
    heights: Heights,
    own_body: Option<RigidBodyHandle>,
) -> Vec<Option<f32>> {
    let n = fan.rays as usize;
    let max = fan.range_max_m as f32;
    let mut best = vec![max; n];
    let origin = Vector::new(x as f32, y as f32);
    let (a0, da) = (fan.angle_min(), fan.angle_step());
    let dirs: Vec<Vector> = (0..n)
        .map(|i| {
            let a = heading + a0 + da * i as f64;
            Vector::new(a.cos() as f32, a.sin() as f32)
        })
        .collect();
    let reach = Aabb::new(origin - Vector::splat(max), origin + Vector::splat(max));
    for (_, co) in query.intersect_aabb_conservative(reach) {
        if own_body.is_some() && co.parent() == own_body {
            continue;
        }
        if !Tag::of(co).is_some_and(|t| heights.sees(&t)) {
            continue;
        }
        let (pose, shape) = (co.position(), co.shape());
        for range in ray_span(&co.compute_aabb(), x, y, heading, fan) {
            for i in range {
                let ray = Ray::new(origin, dirs[i]);
                if let Some(toi) = shape.cast_ray(pose, &ray, best[i], true) {
                    best[i] = best[i].min(toi);
                }
            }
        }
    }
    best.into_iter()
        .map(|r| (r < max && f64::from(r) >= fan.range_min_m).then_some(r))
        .collect()
}

/// The rays of the fan (index ranges) that can meet something inside `aabb`.
fn ray_span(aabb: &Aabb, x: f64, y: f64, heading: f64, fan: &Fan) -> Vec<std::ops::Range<usize>> {
    let n = fan.rays as usize;
    let (min, max) = (aabb.mins, aabb.maxs);
    let inside = f64::from(min.x) <= x
        && x <= f64::from(max.x)
        && f64::from(min.y) <= y
        && y <= f64::from(max.y);
    if inside || n == 1 {
        return std::iter::once(0..n).collect();
    }
    // Seen from outside, a box spans less than half a turn: the corners' angles around the
    // direction of its centre give the extent.
    let (cx, cy) = (
        f64::from(min.x + max.x) / 2.0 - x,
        f64::from(min.y + max.y) / 2.0 - y,
    );
    let centre = cy.atan2(cx);
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for (px, py) in [
        (min.x, min.y),
        (min.x, max.y),
        (max.x, min.y),
        (max.x, max.y),
    ] {
        let a = (f64::from(py) - y).atan2(f64::from(px) - x);
        let d = crate::robot::wrap_angle(a - centre);
        lo = lo.min(d);
        hi = hi.max(d);
    }
    let rel = crate::robot::wrap_angle(centre - heading);
    let (a0, da) = (fan.angle_min(), fan.angle_step());
    let mut spans = Vec::new();
    for turn in [-1.0, 0.0, 1.0] {
        let shift = turn * std::f64::consts::TAU;
        let (l, h) = (rel + lo + shift, rel + hi + shift);
        // Ray i points at a0 + i·da; keep the ones within [l, h] (a little slack for rounding).
        let first = ((l - a0) / da - 1e-6).ceil().max(0.0);
        let last = ((h - a0) / da + 1e-6).floor().min(n as f64 - 1.0);
        if first <= last {
            spans.push(first as usize..last as usize + 1);
        }
    }
    spans
}

#[cfg(test)]
#[allow(clippy::single_range_in_vec_init)] // one span of rays is what the tests expect
mod tests {
    use super::*;

    #[test]
    fn a_box_ahead_spans_the_middle_rays_and_one_behind_none() {
        let fan = Fan {
            fov_rad: std::f64::consts::FRAC_PI_2,
            rays: 91,
            range_min_m: 0.0,
            range_max_m: 10.0,
        };
        // 1 m wide, 5 m ahead: ±5.7°, so rays 45 ± 5.
        let ahead = Aabb::new(Vector::new(5.0, -0.5), Vector::new(5.2, 0.5));
        let spans = ray_span(&ahead, 0.0, 0.0, 0.0, &fan);
        assert_eq!(spans, [40..51]);
        let behind = Aabb::new(Vector::new(-5.2, -0.5), Vector::new(-5.0, 0.5));
        assert!(ray_span(&behind, 0.0, 0.0, 0.0, &fan).is_empty());
        // Facing west, the box behind is ahead.
        assert_eq!(
            ray_span(&behind, 0.0, 0.0, std::f64::consts::PI, &fan),
            vec![40..51]
        );
        // Around the sensor: every ray.
        let around = Aabb::new(Vector::new(-1.0, -1.0), Vector::new(1.0, 1.0));
        assert_eq!(ray_span(&around, 0.0, 0.0, 0.0, &fan), [0..91]);
    }

    #[test]
    fn a_full_turn_fan_wraps() {
        let fan = Fan {
            fov_rad: std::f64::consts::TAU * 359.0 / 360.0,
            rays: 360,
            range_min_m: 0.0,
            range_max_m: 10.0,
        };
        // Straight behind: rays near both ends of the fan (which starts at -179.5°).
        let behind = Aabb::new(Vector::new(-5.2, -0.5), Vector::new(-5.0, 0.5));
        let spans = ray_span(&behind, 0.0, 0.0, 0.0, &fan);
        let covered: usize = spans.iter().map(|r| r.len()).sum();
        assert_eq!(covered, 12, "{spans:?}");
        assert!(spans.iter().any(|r| r.start == 0) && spans.iter().any(|r| r.end == 360));
    }
}
