//! Range sensors from parry ray casts: a fan of rays from the robot's centre, each reporting
//! the nearest collider whose height band the sensor sees. The depth camera sees a range of
//! heights (so table tops and chair seats), the planar laser a single plane (legs only).

use rapier2d::math::Vector;
use rapier2d::prelude::{QueryFilter, QueryPipeline, Ray, RigidBodyHandle};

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
pub fn scan(
    query: &QueryPipeline<'_>,
    x: f64,
    y: f64,
    heading: f64,
    fan: &Fan,
    heights: Heights,
    own_body: Option<RigidBodyHandle>,
) -> Vec<Option<f32>> {
    let sees =
        move |_, co: &rapier2d::prelude::Collider| Tag::of(co).is_some_and(|t| heights.sees(&t));
    let mut filter = QueryFilter::default().predicate(&sees);
    if let Some(b) = own_body {
        filter = filter.exclude_rigid_body(b);
    }
    let q = query.with_filter(filter);
    let origin = Vector::new(x as f32, y as f32);
    let (a0, da) = (fan.angle_min(), fan.angle_step());
    (0..fan.rays)
        .map(|i| {
            let a = heading + a0 + da * f64::from(i);
            let ray = Ray::new(origin, Vector::new(a.cos() as f32, a.sin() as f32));
            q.cast_ray(&ray, fan.range_max_m as f32, true)
                .map(|(_, toi)| toi)
                .filter(|&toi| f64::from(toi) >= fan.range_min_m)
        })
        .collect()
}
