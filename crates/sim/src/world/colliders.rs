//! The map's shapes and the world's bodies as rapier colliders, and the physics groups that
//! say what touches what: walls, doors, shafts, furniture and obstacles are fixed colliders
//! that only robots run into; robots are dynamic discs; people kinematic ones.

use rapier2d::math::Vector;
use rapier2d::prelude::{
    CoefficientCombineRule, ColliderBuilder, ColliderHandle, Group, InteractionGroups,
    InteractionTestMode, RigidBodyBuilder, RigidBodyHandle,
};
use umr_map::Shape;
use umr_msgs::Pose;

use super::FloorWorld;
use crate::config::RobotParams;
use crate::tag::{Kind, Tag};

/// Physics groups: fixed things only need contacts with robots (kinematic people pass
/// through them by construction: they walk planned paths), people with robots.
pub(super) const G_STATIC: Group = Group::GROUP_1;
pub(super) const G_ROBOT: Group = Group::GROUP_2;
pub(super) const G_PERSON: Group = Group::GROUP_3;
/// Parts above every robot's head: seen by sensors, touched by nothing.
const G_PASSIVE: Group = Group::GROUP_4;

pub(super) fn groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

pub(super) fn v(x: f64, y: f64) -> Vector {
    Vector::new(x as f32, y as f32)
}

/// A collider for a map shape (segments for walls, boxes, discs, polygon outlines).
pub(super) fn shape_collider(shape: &Shape) -> ColliderBuilder {
    match shape {
        Shape::Rect(r) => {
            let c = r.center();
            ColliderBuilder::cuboid((r.width() / 2.0) as f32, (r.height() / 2.0) as f32)
                .translation(v(c.x, c.y))
        }
        Shape::Circle { center, radius } => {
            ColliderBuilder::ball(*radius as f32).translation(v(center.x, center.y))
        }
        Shape::Segment { a, b } => ColliderBuilder::segment(v(a.x, a.y), v(b.x, b.y)),
        Shape::Polygon(points) => {
            let pts: Vec<Vector> = points.iter().map(|p| v(p.x, p.y)).collect();
            ColliderBuilder::convex_hull(&pts)
                .filter(|_| is_convex(points))
                .unwrap_or_else(|| {
                    let n = pts.len() as u32;
                    let idx = (0..n).map(|i| [i, (i + 1) % n]).collect();
                    ColliderBuilder::polyline(pts, Some(idx))
                })
        }
    }
}

fn is_convex(points: &[umr_map::Point]) -> bool {
    let n = points.len();
    if n < 3 {
        return false;
    }
    let mut sign = 0.0f64;
    for i in 0..n {
        let (a, b, c) = (points[i], points[(i + 1) % n], points[(i + 2) % n]);
        let cross = (b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x);
        if cross.abs() > 1e-12 {
            if sign != 0.0 && cross.signum() != sign {
                return false;
            }
            sign = cross.signum();
        }
    }
    true
}

/// Puts a robot's body on a floor at `pose`; `index` is its place in the world's robots.
pub(super) fn robot_body(
    floor: &mut FloorWorld,
    p: &RobotParams,
    index: usize,
    pose: Pose,
) -> (RigidBodyHandle, ColliderHandle) {
    let body = RigidBodyBuilder::dynamic()
        .translation(v(pose.x, pose.y))
        .rotation(pose.theta as f32)
        .can_sleep(false);
    let collider = ColliderBuilder::ball(p.radius_m as f32)
        .mass(p.mass_kg as f32)
        .friction(0.0)
        .friction_combine_rule(CoefficientCombineRule::Min)
        .restitution(0.0)
        .collision_groups(groups(G_ROBOT, G_STATIC | G_ROBOT | G_PERSON))
        .user_data(Tag::new(Kind::Robot, index, 0.0, p.height_m).encode());
    floor.movers += 1;
    floor.phys.insert(body, collider)
}

/// A fixed collider with its tag: it blocks robots, or (above every robot's head) only
/// sensors see it.
pub(super) fn fixed(builder: ColliderBuilder, tag: Tag, blocks_robots: bool) -> ColliderBuilder {
    let g = if blocks_robots {
        groups(G_STATIC, G_ROBOT)
    } else {
        groups(G_PASSIVE, Group::NONE)
    };
    builder.user_data(tag.encode()).collision_groups(g)
}
