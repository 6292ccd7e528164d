//! One physics step, in its stages: the robots' base controllers set their bodies'
//! velocities, the people move, rapier steps every floor with someone on it, and then each
//! robot's true pose, odometry, battery and contacts are read back; collisions that began,
//! elevator arrivals, the wanderers' next legs and the sensor reports that are due follow.

use rapier2d::prelude::ColliderHandle;
use umr_msgs::{Collision, Pose, SimTime, Twist};

use super::colliders::v;
use super::{SimOutput, World};
use crate::robot;
use crate::tag::{Kind, Tag};

/// Rapier's contacts are speculative: the solver stops a body up to its prediction distance
/// (2 cm) short of what it drives into. So a collision begins when a contact this near first
/// needs an impulse (the robot would otherwise have gone in), and lasts while it stays near;
/// passing a wall closely without pushing it is not one.
const NEAR_M: f32 = 0.025;

/// A contact that began this step: robot index, the other collider, where (map frame).
type Began = (usize, ColliderHandle, f64, f64);

impl World {
    pub(super) fn physics_step(&mut self) {
        let dt = self.cfg.physics_dt_s;
        let now_s = self.elapsed_s();
        self.drive_robots(dt);
        self.move_people(now_s, dt);
        for f in &mut self.floors {
            if f.movers > 0 {
                f.phys.step();
            }
        }
        self.step += 1;
        let step = self.step;
        let stamp = self.now();
        let mut began = Vec::new();
        for ri in 0..self.robots.len() {
            self.follow_body(ri, dt);
            self.read_contacts(ri, &mut began);
        }
        self.report_collisions(began, stamp);
        for ri in 0..self.robots.len() {
            let due = matches!(&self.robots[ri].ride, Some(ride) if ride.arrive_step <= step);
            if due {
                self.arrive(ri);
            }
        }
        self.next_legs(now_s + dt);
        for ri in 0..self.robots.len() {
            self.sense(ri, step, stamp);
        }
    }

    /// The base controllers: each body's velocity from its robot's command (none when the
    /// command is stale or the battery empty).
    fn drive_robots(&mut self, dt: f64) {
        for r in &mut self.robots {
            let Some((bh, _)) = r.body else { continue };
            let stale = self.step.saturating_sub(r.cmd_step) > self.periods.cmd_timeout;
            let cmd = if stale || r.battery.is_empty() {
                Twist::default()
            } else {
                r.cmd
            };
            let body = &mut self.floors[r.floor].phys.bodies[bh];
            let lv = body.linvel();
            let cur = (f64::from(lv.x), f64::from(lv.y), f64::from(body.angvel()));
            let (vx, vy, w) = robot::drive(cur, cmd, r.pose.theta, &self.cfg.robot, dt);
            body.set_linvel(v(vx, vy), true);
            body.set_angvel(w as f32, true);
        }
    }

    /// Robot `ri` after the physics step: its true pose and velocity, the distance driven,
    /// its odometry, and its battery (charging when it stands slowly enough on a dock).
    fn follow_body(&mut self, ri: usize, dt: f64) {
        let r = &mut self.robots[ri];
        let Some((bh, _)) = r.body else { return };
        let body = &self.floors[r.floor].phys.bodies[bh];
        let t = body.translation();
        let new = Pose {
            x: f64::from(t.x),
            y: f64::from(t.y),
            theta: robot::wrap_angle(f64::from(body.rotation().angle())),
        };
        let lv = body.linvel();
        r.velocity = (f64::from(lv.x), f64::from(lv.y), f64::from(body.angvel()));
        let driven = (new.x - r.pose.x).hypot(new.y - r.pose.y);
        r.distance_m += driven;
        r.odom.update(r.pose, new, &self.cfg.odometry);
        r.pose = new;
        let speed = r.velocity.0.hypot(r.velocity.1);
        let on_dock = speed <= self.cfg.battery.dock_speed_m_s
            && self.docks.iter().any(|&(fi, x, y)| {
                fi == r.floor && (x - new.x).hypot(y - new.y) <= self.cfg.battery.dock_radius_m
            });
        r.battery.step(&self.cfg.battery, dt, driven, on_dock);
    }

    /// What robot `ri` touches now; contacts that began go to `began`.
    fn read_contacts(&mut self, ri: usize, began: &mut Vec<Began>) {
        let r = &mut self.robots[ri];
        let Some((_, ch)) = r.body else { return };
        let floor = &self.floors[r.floor];
        let mut touching = Vec::new();
        for pair in floor.phys.narrow_phase.contact_pairs_with(ch) {
            let Some((_, contact)) = pair.find_deepest_contact() else {
                continue;
            };
            if !pair.has_any_active_contact() || contact.dist > NEAR_M {
                continue;
            }
            let other = if pair.collider1 == ch {
                pair.collider2
            } else {
                pair.collider1
            };
            let was = r.touching.contains(&other);
            // A contact begins when the solver first has to push; it lasts while near.
            if !was && pair.total_impulse_magnitude() <= 0.0 {
                continue;
            }
            touching.push(other);
            if !was {
                let p = floor.phys.colliders[pair.collider1]
                    .position()
                    .transform_point(contact.local_p1);
                began.push((ri, other, f64::from(p.x), f64::from(p.y)));
            }
        }
        r.touching = touching;
    }

    /// A collision event for every contact that began, named by what it was with.
    fn report_collisions(&mut self, began: Vec<Began>, stamp: SimTime) {
        for (ri, other, x, y) in began {
            let r = &self.robots[ri];
            let floor = &self.floors[r.floor];
            let with = floor
                .phys
                .colliders
                .get(other)
                .and_then(Tag::of)
                .map_or_else(|| "unknown".into(), |tag| self.describe(r.floor, tag));
            self.collisions += 1;
            self.outbox.push(SimOutput::Collision {
                robot: r.id.clone(),
                collision: Collision {
                    stamp,
                    floor: floor.level,
                    x,
                    y,
                    with,
                },
            });
        }
    }

    /// What a collision was with, as the event names it.
    fn describe(&self, fi: usize, tag: Tag) -> String {
        let floor = &self.floors[fi];
        let i = tag.index as usize;
        match tag.kind {
            Kind::Wall => "wall".into(),
            Kind::Door => floor
                .doors
                .get(i)
                .map_or_else(|| "door".into(), |d| format!("door:{}", d.name)),
            Kind::Furniture => floor
                .furniture
                .get(i)
                .cloned()
                .unwrap_or_else(|| "furniture".into()),
            Kind::Shaft => self
                .elevators
                .get(i)
                .map_or_else(|| "elevator".into(), |e| format!("elevator:{}", e.name)),
            Kind::Obstacle => self
                .obstacles
                .get(i)
                .and_then(Option::as_ref)
                .map_or_else(|| "obstacle".into(), |o| format!("obstacle:{}", o.id)),
            Kind::Person => self
                .people
                .get(i)
                .map_or_else(|| "person".into(), |p| format!("person:{}", p.id)),
            Kind::Robot => self
                .robots
                .get(i)
                .map_or_else(|| "robot".into(), |r| format!("robot:{}", r.id)),
        }
    }
}
