//! The scenario's commands to the world: obstacles placed and removed, people added (on a
//! route or wandering) and removed, doors opened and closed, batteries set. Each is checked
//! before it changes anything; the reply says what was done.

use rand::Rng;
use rapier2d::prelude::{ColliderBuilder, RigidBodyBuilder};
use umr_msgs::{ObstacleShape, SimCommand, WalkPoint};

use super::colliders::{fixed, groups, v, G_PERSON, G_ROBOT};
use super::{Obstacle, World};
use crate::battery;
use crate::people::{Person, Walk, Walker};
use crate::tag::{Kind, Tag};
use crate::SimError;

impl World {
    /// Carries out a scenario command; the reply text says what was done. Refusals are counted.
    pub fn command(&mut self, cmd: &SimCommand) -> Result<String, SimError> {
        let result = self.try_command(cmd);
        if result.is_err() {
            self.refused += 1;
        }
        result
    }

    fn try_command(&mut self, cmd: &SimCommand) -> Result<String, SimError> {
        match cmd {
            SimCommand::PlaceObstacle {
                id,
                floor,
                shape,
                height_m,
            } => self.place_obstacle(id, *floor, shape, *height_m),
            SimCommand::RemoveObstacle { id } => self.remove_obstacle(id),
            SimCommand::AddPerson {
                id,
                floor,
                route,
                looped,
                speed_m_s,
            } => self.add_route_person(id, *floor, route, *looped, *speed_m_s),
            SimCommand::AddWanderer {
                id,
                floor,
                locations,
            } => self.add_wanderer(id, *floor, locations),
            SimCommand::RemovePerson { id } => self.remove_person(id),
            SimCommand::SetDoor {
                floor,
                door,
                closed,
            } => self.set_door(*floor, door, *closed),
            SimCommand::SetBattery { robot, charge } => {
                self.set_battery(robot, *charge)?;
                Ok(format!("{robot}'s battery is at {:.0} %", charge * 100.0))
            }
            SimCommand::SetRtf { .. } => Err(SimError::BadScenario(
                "the real-time factor belongs to the sim agent, not the world".into(),
            )),
        }
    }

    /// An obstacle as a fixed collider, in the first free slot (its tag names the slot).
    fn place_obstacle(
        &mut self,
        id: &str,
        floor: i32,
        shape: &ObstacleShape,
        height_m: f64,
    ) -> Result<String, SimError> {
        let fi = self.floor_index(floor)?;
        if self.obstacles.iter().flatten().any(|o| o.id == id) {
            return Err(SimError::Duplicate(format!("obstacle {id}")));
        }
        check_finite_shape(shape)?;
        let slot = self
            .obstacles
            .iter()
            .position(Option::is_none)
            .unwrap_or(self.obstacles.len());
        let builder = match *shape {
            ObstacleShape::Disc { x, y, radius } => {
                ColliderBuilder::ball(radius as f32).translation(v(x, y))
            }
            ObstacleShape::Box {
                x,
                y,
                half_x,
                half_y,
                theta,
            } => ColliderBuilder::cuboid(half_x as f32, half_y as f32)
                .translation(v(x, y))
                .rotation(theta as f32),
        };
        let tag = Tag::new(Kind::Obstacle, slot, 0.0, height_m);
        let blocks = height_m > 0.0;
        let collider = self.floors[fi]
            .phys
            .insert_collider(fixed(builder, tag, blocks), None);
        let o = Some(Obstacle {
            id: id.to_string(),
            floor: fi,
            collider,
        });
        if slot == self.obstacles.len() {
            self.obstacles.push(o);
        } else {
            self.obstacles[slot] = o;
        }
        Ok(format!("obstacle {id} placed on floor {floor}"))
    }

    fn remove_obstacle(&mut self, id: &str) -> Result<String, SimError> {
        let slot = self
            .obstacles
            .iter()
            .position(|o| o.as_ref().is_some_and(|o| o.id == id))
            .ok_or_else(|| SimError::UnknownObstacle(id.to_string()))?;
        if let Some(o) = self.obstacles[slot].take() {
            self.floors[o.floor].phys.remove_collider(o.collider);
        }
        Ok(format!("obstacle {id} removed"))
    }

    fn add_route_person(
        &mut self,
        id: &str,
        floor: i32,
        route: &[WalkPoint],
        looped: bool,
        speed_m_s: Option<f64>,
    ) -> Result<String, SimError> {
        let fi = self.floor_index(floor)?;
        let first = route
            .first()
            .ok_or_else(|| SimError::BadScenario("a route needs at least one point".into()))?;
        if route
            .iter()
            .any(|p| !(p.x.is_finite() && p.y.is_finite() && p.pause_s.is_finite()))
        {
            return Err(SimError::BadScenario("route points must be finite".into()));
        }
        let speed = speed_m_s.unwrap_or(self.cfg.people.speed_m_s);
        if !(speed.is_finite() && speed > 0.0) {
            return Err(SimError::BadScenario(format!(
                "speed must be positive, got {speed}"
            )));
        }
        let mut walker = Walker::new(first.x, first.y, speed);
        walker.queue.extend(route.iter().copied());
        let walk = Walk::Route {
            points: route.to_vec(),
            looped,
        };
        self.add_person(id, fi, walker, walk)?;
        Ok(format!(
            "person {id} walks a route of {} points on floor {floor}",
            route.len()
        ))
    }

    /// A wanderer between `locations` of the floor (none named: every location but the
    /// docks), starting at a random one of them.
    fn add_wanderer(
        &mut self,
        id: &str,
        floor: i32,
        locations: &[String],
    ) -> Result<String, SimError> {
        let fi = self.floor_index(floor)?;
        let all = &self.floors[fi].locations;
        let picked: Vec<usize> = if locations.is_empty() {
            self.floors[fi].wander.clone()
        } else {
            locations
                .iter()
                .map(|name| {
                    all.iter()
                        .position(|(n, _)| n == name)
                        .ok_or_else(|| SimError::UnknownLocation(name.clone()))
                })
                .collect::<Result<_, _>>()?
        };
        if picked.len() < 2 {
            return Err(SimError::BadScenario(format!(
                "a wanderer needs at least two locations on floor {floor}"
            )));
        }
        let start = picked[self.rng.random_range(0..picked.len())];
        let p = all[start].1;
        let walker = Walker::new(p.x, p.y, self.cfg.people.speed_m_s);
        let walk = Walk::Wander {
            locations: picked,
            at: start,
        };
        self.add_person(id, fi, walker, walk)?;
        Ok(format!("person {id} wanders on floor {floor}"))
    }

    fn add_person(
        &mut self,
        id: &str,
        fi: usize,
        walker: Walker,
        walk: Walk,
    ) -> Result<(), SimError> {
        if !umr_msgs::keys::valid_id(id) {
            return Err(SimError::BadScenario(format!(
                "person id {id:?} is not a valid id"
            )));
        }
        if self.people.iter().any(|p| p.id == id) {
            return Err(SimError::Duplicate(format!("person {id}")));
        }
        let pc = &self.cfg.people;
        let body = RigidBodyBuilder::kinematic_position_based().translation(v(walker.x, walker.y));
        let collider = ColliderBuilder::ball(pc.radius_m as f32)
            .collision_groups(groups(G_PERSON, G_ROBOT))
            .user_data(Tag::new(Kind::Person, self.people.len(), 0.0, pc.height_m).encode());
        let floor = &mut self.floors[fi];
        let (body, collider) = floor.phys.insert(body, collider);
        floor.movers += 1;
        self.people.push(Person {
            id: id.to_string(),
            floor: fi,
            body,
            collider,
            walk,
            walker,
        });
        Ok(())
    }

    fn remove_person(&mut self, id: &str) -> Result<String, SimError> {
        let pi = self
            .people
            .iter()
            .position(|p| p.id == id)
            .ok_or_else(|| SimError::UnknownPerson(id.to_string()))?;
        let p = self.people.remove(pi);
        let floor = &mut self.floors[p.floor];
        floor.phys.remove_body(p.body);
        floor.movers -= 1;
        // Tags carry person indices: renumber the ones after the removed person.
        for (i, p) in self.people.iter().enumerate().skip(pi) {
            let tag = Tag::new(Kind::Person, i, 0.0, self.cfg.people.height_m);
            if let Some(co) = self.floors[p.floor].phys.colliders.get_mut(p.collider) {
                co.user_data = tag.encode();
            }
        }
        Ok(format!("person {id} removed"))
    }

    /// A closed door is a fixed segment across the doorway; an open one is none.
    fn set_door(&mut self, floor: i32, door: &str, closed: bool) -> Result<String, SimError> {
        let fi = self.floor_index(floor)?;
        let f = &mut self.floors[fi];
        let di = f
            .doors
            .iter()
            .position(|d| d.name == door)
            .ok_or_else(|| SimError::UnknownDoor(door.to_string()))?;
        let d = &mut f.doors[di];
        match (closed, d.closed) {
            (true, None) => {
                let b = ColliderBuilder::segment(v(d.a.0, d.a.1), v(d.b.0, d.b.1));
                d.closed = Some(
                    f.phys
                        .insert_collider(fixed(b, Tag::full_height(Kind::Door, di), true), None),
                );
            }
            (false, Some(h)) => {
                d.closed = None;
                f.phys.remove_collider(h);
            }
            _ => {}
        }
        Ok(format!(
            "door {door} on floor {floor} is {}",
            if closed { "closed" } else { "open" }
        ))
    }

    /// Sets a robot's battery charge (0..=1), e.g. a robot that starts its day low.
    pub fn set_battery(&mut self, robot: &str, charge: f64) -> Result<(), SimError> {
        let r = self
            .robots
            .iter_mut()
            .find(|r| r.id == robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?;
        r.battery.charge = charge.clamp(0.0, 1.0);
        Ok(())
    }

    /// Gives a robot a worn battery holding `capacity` (0.01..=1) of a new one's charge: as a
    /// fraction of its charge it drains and charges 1/capacity times as fast.
    pub fn set_battery_capacity(&mut self, robot: &str, capacity: f64) -> Result<(), SimError> {
        battery::check_capacity(capacity)
            .map_err(|e| SimError::Config(format!("robot {robot}: {e}")))?;
        let r = self
            .robots
            .iter_mut()
            .find(|r| r.id == robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?;
        r.battery.capacity = capacity;
        Ok(())
    }
}

fn check_finite_shape(shape: &ObstacleShape) -> Result<(), SimError> {
    umr_msgs::Validate::validate(shape).map_err(SimError::BadScenario)
}
