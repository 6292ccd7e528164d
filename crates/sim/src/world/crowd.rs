//! How the people move among the robots, each physics step: a person walks on unless a robot
//! (standing or coming) is close in front of them; held up a while, they look for a way round
//! it ([`crate::people::way_round`]); stepped away to let a robot by, they stay while it is
//! near; a standing person steps back from a robot driving past too close; squeezing past a
//! robot, they are not solid until well clear of every robot. Wanderers get their next leg,
//! planned on a coarse map of their own; and a robot may ask people to make way.

use rand::Rng;
use umr_map::{NavMap, Place, PlannerConfig, Point};
use umr_msgs::WalkPoint;

use super::colliders::v;
use super::World;
use crate::people::make_way::{step_aside, RobotWay};
use crate::people::way_round::{way_round, DETOUR_LATERAL_M, DETOUR_YIELD_MAX_S};
use crate::people::{Surroundings, Walk};
use crate::SimError;

/// A person squeezing past a robot is solid (and seen) again only this far from every robot,
/// rim to rim, metres.
const SQUEEZE_CLEAR_M: f64 = 0.5;
/// A standing person steps back from a moving robot passing closer than this (rim to rim).
const BACK_OFF_GAP_M: f64 = 0.25;
/// A robot slower than this stands still (a person may squeeze past it).
const STILL_M_S: f64 = 0.05;

/// The robot in a person's way: where it is and whether it stands still.
type InWay = (f64, f64, bool);

impl World {
    /// Every person's move for this step (before the physics step), their bodies placed
    /// where they walked to.
    pub(super) fn move_people(&mut self, now_s: f64, dt: f64) {
        let yield_gap = self.cfg.people.yield_gap_m;
        let touch = self.cfg.people.radius_m + self.cfg.robot.radius_m;
        let reach = touch + yield_gap;
        for pi in 0..self.people.len() {
            let w = &self.people[pi].walker;
            let heading = w.heading(now_s).filter(|_| yield_gap > 0.0);
            let in_way = heading.and_then(|h| self.robot_in_way(pi, h, reach, touch));
            if let (Some((rx, ry, still)), Some(h)) = (in_way, heading) {
                if self.people[pi].walker.wants_detour() {
                    self.take_way_round(pi, h, (rx, ry), still, now_s);
                }
            }
            self.stay_while_robot_near(pi, now_s, dt, reach);
            let w = &mut self.people[pi].walker;
            let (x0, y0) = (w.x, w.y);
            w.advance(
                now_s,
                dt,
                in_way.is_some(),
                in_way.is_some_and(|(_, _, still)| still),
            );
            if (w.x, w.y) == (x0, y0) {
                self.back_off(pi, dt);
            }
            self.keep_squeezing(pi, now_s, dt, touch);
            self.place_person(pi, now_s);
        }
    }

    /// The nearest robot in person `pi`'s way, walking along `h`: close ahead; on a way round,
    /// only one the person would brush past (the way round passes robots closely by design).
    fn robot_in_way(
        &self,
        pi: usize,
        (hx, hy): (f64, f64),
        reach: f64,
        touch: f64,
    ) -> Option<InWay> {
        let person = &self.people[pi];
        let w = &person.walker;
        self.robots
            .iter()
            .filter(|r| r.body.is_some() && r.floor == person.floor)
            .filter_map(|r| {
                let (dx, dy) = (r.pose.x - w.x, r.pose.y - w.y);
                let d = dx.hypot(dy);
                let ahead = d < reach && (dx * hx + dy * hy) > 0.0;
                let brushed = (dx * hy - dy * hx).abs() < touch + DETOUR_LATERAL_M;
                (ahead && (w.detour == 0 || brushed)).then_some((d, r))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, r)| {
                let still = r.velocity.0.hypot(r.velocity.1) < STILL_M_S;
                (r.pose.x, r.pose.y, still)
            })
    }

    /// Person `pi`, held up long enough by the robot at `robot`, takes a way round it.
    fn take_way_round(
        &mut self,
        pi: usize,
        h: (f64, f64),
        robot: (f64, f64),
        still: bool,
        now_s: f64,
    ) {
        self.people_nav();
        let way = {
            let around = self.surroundings(self.people[pi].floor);
            way_round(&self.people[pi].walker, h, robot, still, &around)
        };
        let spot = way
            .left_from
            .map(|(x, y)| (x, y, now_s + DETOUR_YIELD_MAX_S));
        self.people[pi].walker.detour(way.drop, way.points, spot);
    }

    /// Stepped away to let a robot by, person `pi` stays while one is near the spot left.
    fn stay_while_robot_near(&mut self, pi: usize, now_s: f64, dt: f64, reach: f64) {
        let w = &self.people[pi].walker;
        let Some((sx, sy, until)) = w.yield_spot else {
            return;
        };
        let reach = w.yield_reach_m.unwrap_or(reach);
        let pausing = now_s < w.pause_until_s;
        if pausing
            && now_s < until
            && self.robots.iter().any(|r| {
                r.body.is_some()
                    && r.floor == self.people[pi].floor
                    && (r.pose.x - sx).hypot(r.pose.y - sy) < reach
            })
        {
            self.people[pi].walker.pause_until_s = now_s + 2.0 * dt;
        }
    }

    /// Squeezing past a robot, a person steps round it: in this flat world they pass without
    /// touching (a kinematic body would shove the robot into the wall). They are past only
    /// once well clear of every robot (reappearing right beside a robot that is driving on,
    /// which could not see them, would be a collision).
    fn keep_squeezing(&mut self, pi: usize, now_s: f64, dt: f64, touch: f64) {
        let person = &mut self.people[pi];
        let w = &mut person.walker;
        if now_s < w.squeeze_until_s && w.squeeze_until_s <= now_s + dt {
            let overlapping = self.robots.iter().any(|r| {
                r.body.is_some()
                    && r.floor == person.floor
                    && (r.pose.x - w.x).hypot(r.pose.y - w.y) < touch + SQUEEZE_CLEAR_M
            });
            if overlapping {
                w.squeeze_until_s = now_s + dt * 2.0;
            }
        }
    }

    /// Person `pi`'s body goes where they walked to; solid unless squeezing past.
    fn place_person(&mut self, pi: usize, now_s: f64) {
        let person = &self.people[pi];
        let w = &person.walker;
        let squeezing = now_s < w.squeeze_until_s;
        let phys = &mut self.floors[person.floor].phys;
        if let Some(co) = phys.colliders.get_mut(person.collider) {
            if co.is_enabled() == squeezing {
                co.set_enabled(!squeezing);
            }
        }
        let body = &mut phys.bodies[person.body];
        body.set_next_kinematic_translation(v(w.x, w.y));
    }

    /// A person standing (held up, or pausing) whom a moving robot passes closer than
    /// [`BACK_OFF_GAP_M`] rim to rim steps back from it at walking pace, where the floor lets
    /// them: people do not let a robot brush past them, and a robot that near cannot see them.
    fn back_off(&mut self, pi: usize, dt: f64) {
        let rp = self.cfg.people.radius_m;
        let touch = rp + self.cfg.robot.radius_m;
        let fi = self.people[pi].floor;
        let (px, py) = (self.people[pi].walker.x, self.people[pi].walker.y);
        let near = self
            .robots
            .iter()
            .filter(|r| r.body.is_some() && r.floor == fi)
            .filter(|r| r.velocity.0.hypot(r.velocity.1) >= STILL_M_S)
            .map(|r| ((r.pose.x - px).hypot(r.pose.y - py), r.pose.x, r.pose.y))
            .filter(|(d, _, _)| *d < touch + BACK_OFF_GAP_M && *d > 1e-6)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let Some((d, rx, ry)) = near else {
            return;
        };
        let step = self.cfg.people.speed_m_s * dt;
        let (nx, ny) = (px + (px - rx) / d * step, py + (py - ry) / d * step);
        let others_clear = self.robots.iter().all(|r| {
            r.body.is_none()
                || r.floor != fi
                || (r.pose.x - rx).hypot(r.pose.y - ry) < 1e-6
                || (r.pose.x - nx).hypot(r.pose.y - ny) >= touch + 0.05
        });
        let level = self.floors[fi].level;
        let free = self
            .people_nav()
            .exact_clearance_m(level, umr_map::Point::new(nx, ny))
            >= rp + 0.02;
        if free && others_clear {
            let w = &mut self.people[pi].walker;
            w.x = nx;
            w.y = ny;
        }
    }

    /// After the physics step: wanderers that finished a leg get the next one, looped routes
    /// start again (`then_s`: the time at the end of the step).
    pub(super) fn next_legs(&mut self, then_s: f64) {
        for pi in 0..self.people.len() {
            if matches!(self.people[pi].walk, Walk::Wander { .. })
                && self.people[pi].walker.is_idle(then_s)
            {
                self.next_wander_leg(pi);
            } else if let Walk::Route {
                points,
                looped: true,
            } = &self.people[pi].walk
            {
                if self.people[pi].walker.is_idle(then_s) {
                    let pts = points.clone();
                    self.people[pi].walker.queue.extend(pts);
                }
            }
        }
    }

    fn next_wander_leg(&mut self, pi: usize) {
        let Walk::Wander { locations, at } = &self.people[pi].walk else {
            return;
        };
        let (locations, at) = (locations.clone(), *at);
        let fi = self.people[pi].floor;
        let (pmin, pmax) = (self.cfg.people.pause_min_s, self.cfg.people.pause_max_s);
        // A few tries: some locations may be out of a person's reach (inside furniture).
        for _ in 0..4 {
            let target = locations[self.rng.random_range(0..locations.len())];
            if target == at {
                continue;
            }
            let Some(mut points) = self.walk_between(fi, at, target) else {
                continue;
            };
            let pause = if pmax > pmin {
                self.rng.random_range(pmin..pmax)
            } else {
                pmin
            };
            if let Some(last) = points.last_mut() {
                last.pause_s = pause;
            }
            let person = &mut self.people[pi];
            person.walker.queue.extend(points);
            person.walk = Walk::Wander {
                locations,
                at: target,
            };
            return;
        }
        // Nowhere to go from here for now: stand a while and try again.
        let now = self.elapsed_s();
        self.people[pi].walker.pause_until_s = now + pmax.max(1.0);
    }

    /// The planner's map for people, built when first needed.
    fn people_nav(&mut self) -> &NavMap {
        self.nav.get_or_insert_with(|| {
            // People need no fine paths: a coarse grid plans them quickly.
            let cfg = PlannerConfig {
                robot_radius_m: self.cfg.people.radius_m,
                robot_height_m: self.cfg.people.height_m,
                cell_m: 0.2,
                margin_m: 0.2,
                ..PlannerConfig::default()
            };
            NavMap::build(&self.building, &cfg)
        })
    }

    /// What a person on floor `fi` finds around them; the people's map must be built.
    fn surroundings(&self, fi: usize) -> Surroundings<'_> {
        let rp = self.cfg.people.radius_m;
        Surroundings {
            nav: self.nav.as_ref().expect("the people's map is built first"),
            level: self.floors[fi].level,
            robots: self
                .robots
                .iter()
                .filter(|o| o.body.is_some() && o.floor == fi)
                .map(|o| Point::new(o.pose.x, o.pose.y))
                .collect(),
            radius_m: rp,
            touch_m: rp + self.cfg.robot.radius_m,
        }
    }

    /// A walk from one location of a floor to another (indices into its locations), planned
    /// once and remembered: wanderers go back and forth between the same places.
    fn walk_between(&mut self, fi: usize, from: usize, to: usize) -> Option<Vec<WalkPoint>> {
        if let Some(points) = self.walks.get(&(fi, from, to)) {
            return points.clone();
        }
        self.people_nav();
        let nav = self.nav.as_ref().expect("built above");
        let level = self.floors[fi].level;
        let (a, b) = (
            self.floors[fi].locations[from].1,
            self.floors[fi].locations[to].1,
        );
        let points = nav
            .plan(Place::new(level, a.x, a.y), Place::new(level, b.x, b.y))
            .ok()
            .map(|path| {
                let mut points = Vec::new();
                for leg in &path.legs {
                    if let umr_map::Leg::Drive {
                        floor, waypoints, ..
                    } = leg
                    {
                        if *floor == level {
                            points.extend(waypoints.iter().map(|p| WalkPoint {
                                x: p.x,
                                y: p.y,
                                pause_s: 0.0,
                            }));
                        }
                    }
                }
                points
            })
            .filter(|p| !p.is_empty());
        self.walks.insert((fi, from, to), points.clone());
        points
    }

    /// Robot `robot` asks to be let by ([`umr_msgs::ExcuseMe`]): who stands on or beside the
    /// first metres of `path` (map frame, floor `level`), near the robot, steps off it (see
    /// [`crate::people::make_way`]). How many make way.
    pub fn excuse_me(
        &mut self,
        robot: &str,
        level: i32,
        path: &[[f64; 2]],
    ) -> Result<usize, SimError> {
        let ri = self
            .robot_index(robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?;
        let fi = self.floor_index(level)?;
        let r = &self.robots[ri];
        if r.body.is_none() || r.floor != fi {
            return Ok(0);
        }
        let touch = self.cfg.people.radius_m + self.cfg.robot.radius_m;
        let way = RobotWay::new(Point::new(r.pose.x, r.pose.y), path, touch);
        let now_s = self.elapsed_s();
        let askees: Vec<usize> = (0..self.people.len())
            .filter(|&pi| {
                let p = &self.people[pi];
                p.floor == fi && way.asks(&p.walker, now_s)
            })
            .collect();
        if askees.is_empty() {
            return Ok(0);
        }
        self.people_nav();
        let mut moved = 0;
        let mut taken: Vec<Point> = Vec::new();
        for pi in askees {
            let w = &self.people[pi].walker;
            let p = Point::new(w.x, w.y);
            let Some(c) = way.aside(p, &self.surroundings(fi), &taken) else {
                continue;
            };
            taken.push(c);
            step_aside(&mut self.people[pi].walker, now_s, c);
            moved += 1;
        }
        Ok(moved)
    }
}
