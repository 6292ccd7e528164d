//! People: kinematic bodies walking a queue of points at walking pace, pausing where a point
//! says, waiting while a robot stands close ahead of them. A route person walks a fixed list
//! (once, then stands at its end — in the way, if the scenario wants — or round and round);
//! a wanderer is given a new leg to a random location by the world whenever its queue runs
//! out and its pause is over.

use std::collections::VecDeque;

use rapier2d::prelude::{ColliderHandle, RigidBodyHandle};
use umr_msgs::WalkPoint;

/// How a person chooses where to go next.
#[derive(Debug, Clone)]
pub(crate) enum Walk {
    /// A fixed route; refilled from the start when `looped`.
    Route {
        points: Vec<WalkPoint>,
        looped: bool,
    },
    /// Between these locations of the floor (indices into the floor's location list); `at`
    /// is where the person is, or is walking to.
    Wander { locations: Vec<usize>, at: usize },
}

#[derive(Debug)]
pub(crate) struct Person {
    pub id: String,
    pub floor: usize,
    pub body: RigidBodyHandle,
    pub collider: ColliderHandle,
    pub walk: Walk,
    pub walker: Walker,
}

/// The pure walking logic: a position, a queue of points, a pause.
#[derive(Debug, Clone)]
pub struct Walker {
    pub x: f64,
    pub y: f64,
    pub speed_m_s: f64,
    pub queue: VecDeque<WalkPoint>,
    /// Standing still until this simulated second.
    pub pause_until_s: f64,
    /// How long the person has been waiting for a robot in the way.
    pub waited_s: f64,
    /// After waiting too long, the person squeezes past until this simulated second.
    pub squeeze_until_s: f64,
}

/// A person waits this long for a robot in the way, then squeezes past it (a robot that keeps
/// standing in a doorway would otherwise hold them, and itself, for ever).
pub const MAX_WAIT_S: f64 = 6.0;
/// How long squeezing past lasts.
pub const SQUEEZE_S: f64 = 3.0;

impl Walker {
    pub fn new(x: f64, y: f64, speed_m_s: f64) -> Self {
        Self {
            x,
            y,
            speed_m_s,
            queue: VecDeque::new(),
            pause_until_s: 0.0,
            waited_s: 0.0,
            squeeze_until_s: 0.0,
        }
    }

    /// The unit direction the person means to walk in now, if walking.
    pub fn heading(&self, now_s: f64) -> Option<(f64, f64)> {
        if now_s < self.pause_until_s {
            return None;
        }
        let p = self.queue.front()?;
        let (dx, dy) = (p.x - self.x, p.y - self.y);
        let d = dx.hypot(dy);
        (d > 1e-9).then(|| (dx / d, dy / d))
    }

    /// Walks for `dt_s` unless paused or `blocked`. Reaching a point starts its pause.
    pub fn advance(&mut self, now_s: f64, dt_s: f64, blocked: bool) {
        if now_s < self.pause_until_s {
            return;
        }
        if blocked && now_s >= self.squeeze_until_s {
            self.waited_s += dt_s;
            if self.waited_s < MAX_WAIT_S {
                return;
            }
            self.waited_s = 0.0;
            self.squeeze_until_s = now_s + SQUEEZE_S;
        } else if !blocked {
            self.waited_s = 0.0;
        }
        let mut budget = self.speed_m_s * dt_s;
        while let Some(p) = self.queue.front().copied() {
            let (dx, dy) = (p.x - self.x, p.y - self.y);
            let d = dx.hypot(dy);
            if d > budget {
                self.x += dx / d * budget;
                self.y += dy / d * budget;
                return;
            }
            self.x = p.x;
            self.y = p.y;
            budget -= d;
            self.queue.pop_front();
            if p.pause_s > 0.0 {
                self.pause_until_s = now_s + p.pause_s;
                return;
            }
        }
    }

    /// Nothing left to walk and not pausing: time for a new leg.
    pub fn is_idle(&self, now_s: f64) -> bool {
        self.queue.is_empty() && now_s >= self.pause_until_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wp(x: f64, y: f64, pause_s: f64) -> WalkPoint {
        WalkPoint { x, y, pause_s }
    }

    #[test]
    fn a_person_held_up_too_long_squeezes_past() {
        let mut w = Walker::new(0.0, 0.0, 1.0);
        w.queue.push_back(wp(10.0, 0.0, 0.0));
        let mut t = 0.0;
        while t < MAX_WAIT_S - 0.5 {
            w.advance(t, 0.1, true);
            t += 0.1;
        }
        assert_eq!(w.x, 0.0, "waits at first");
        for _ in 0..20 {
            w.advance(t, 0.1, true);
            t += 0.1;
        }
        assert!(w.x > 0.5, "then walks on: {}", w.x);
    }

    #[test]
    fn walks_pauses_and_waits_when_blocked() {
        let mut w = Walker::new(0.0, 0.0, 1.0);
        w.queue.extend([wp(1.0, 0.0, 2.0), wp(1.0, 1.0, 0.0)]);
        let mut t = 0.0;
        let dt = 0.1;
        // 1 m at 1 m/s: there after 10 steps, then a 2 s pause.
        for _ in 0..10 {
            w.advance(t, dt, false);
            t += dt;
        }
        assert!((w.x - 1.0).abs() < 1e-9 && w.y.abs() < 1e-9, "{w:?}");
        assert_eq!(w.heading(t), None);
        w.advance(t, dt, false);
        assert!(w.y.abs() < 1e-9, "moved while pausing");
        t += 2.0;
        // Blocked: it stays put.
        w.advance(t, dt, true);
        assert!(w.y.abs() < 1e-9);
        assert_eq!(w.heading(t), Some((0.0, 1.0)));
        for _ in 0..11 {
            w.advance(t, dt, false);
            t += dt;
        }
        assert!((w.y - 1.0).abs() < 1e-9);
        assert!(w.is_idle(t));
    }
}
