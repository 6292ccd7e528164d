//! The pure walking logic of one person: a position, a queue of points walked at walking
//! pace, pauses where a point says, waiting while a robot stands close ahead; ways round a
//! robot walked before the person's own points; and, after a few tries, squeezing past a robot
//! that stands still.

use std::collections::VecDeque;

use umr_msgs::WalkPoint;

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
    /// How many points at the front of the queue are a way round a robot, not the person's
    /// own.
    pub detour: usize,
    /// Ways round a robot taken since the person last reached a point of its own.
    pub tries: u32,
    /// Stepped aside or back from this spot, the person stays there while a robot is near it,
    /// until the given simulated second at most.
    pub yield_spot: Option<(f64, f64, f64)>,
    /// Asked by a robot to make way, the person waits aside while a robot is this near the
    /// spot left (instead of just near enough to be in the way), metres.
    pub yield_reach_m: Option<f64>,
}

/// A person held up this long by a robot looks for a way round it.
pub const DETOUR_AFTER_S: f64 = 1.5;
/// Ways round a robot a person tries before squeezing past it.
pub const MAX_TRIES: u32 = 2;
/// After its tries, a person waits this long for a robot standing in the way, then squeezes
/// past it (a robot that keeps standing in a doorway would otherwise hold them, and itself,
/// for ever).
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
            detour: 0,
            tries: 0,
            yield_spot: None,
            yield_reach_m: None,
        }
    }

    /// Whether the person, held up, should look for a way round the robot now.
    pub fn wants_detour(&self) -> bool {
        self.waited_s >= DETOUR_AFTER_S && self.tries < MAX_TRIES
    }

    /// Takes a way round a robot instead of what is left of an earlier one: drops the first
    /// `drop` of the person's own points (those the robot stands on) and walks `points` first; `yield_spot` is where the person stepped away
    /// from to let a robot by (see [`Walker::yield_spot`]). With no `points` (no way round
    /// now) this still counts as a try, and the person waits on before trying again.
    pub fn detour(
        &mut self,
        drop: usize,
        points: Vec<WalkPoint>,
        yield_spot: Option<(f64, f64, f64)>,
    ) {
        self.tries += 1;
        self.waited_s = 0.0;
        if points.is_empty() {
            return;
        }
        self.yield_spot = yield_spot;
        self.yield_reach_m = None;
        for _ in 0..(self.detour + drop).min(self.queue.len()) {
            self.queue.pop_front();
        }
        self.detour = points.len();
        for p in points.into_iter().rev() {
            self.queue.push_front(p);
        }
    }

    /// Asked by a robot to let it by: walks to `aside` and stands there `wait_s` (and while a
    /// robot is within `reach_m` of where they stood, until `yield_until_s` at most: see
    /// [`Walker::yield_spot`]), then back, to stand out the rest of their pause there, and on
    /// with their own points (what is left of an earlier way round is given up).
    pub fn make_way(
        &mut self,
        now_s: f64,
        aside: (f64, f64),
        wait_s: f64,
        yield_until_s: f64,
        reach_m: f64,
    ) {
        let rest = (self.pause_until_s - now_s).max(0.0);
        self.pause_until_s = now_s;
        for _ in 0..self.detour.min(self.queue.len()) {
            self.queue.pop_front();
        }
        self.queue.push_front(WalkPoint {
            x: self.x,
            y: self.y,
            pause_s: rest,
        });
        self.queue.push_front(WalkPoint {
            x: aside.0,
            y: aside.1,
            pause_s: wait_s,
        });
        self.detour = 2;
        self.waited_s = 0.0;
        self.yield_spot = Some((self.x, self.y, yield_until_s));
        self.yield_reach_m = Some(reach_m);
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

    /// Walks for `dt_s` unless paused or `blocked`; a person who has tried every way round
    /// may squeeze past when `may_squeeze` (the robot in the way stands still). Reaching a
    /// point starts its pause.
    pub fn advance(&mut self, now_s: f64, dt_s: f64, blocked: bool, may_squeeze: bool) {
        if now_s < self.pause_until_s {
            return;
        }
        if blocked && now_s >= self.squeeze_until_s {
            self.waited_s += dt_s;
            if self.tries < MAX_TRIES || self.waited_s < MAX_WAIT_S || !may_squeeze {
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
            if self.detour > 0 {
                self.detour -= 1;
            } else {
                self.tries = 0;
            }
            if self.detour == 0 {
                self.yield_spot = None;
                self.yield_reach_m = None;
            }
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
        // Every way round is tried first: until then the person waits (and looks for one).
        for _ in 0..MAX_TRIES {
            while !w.wants_detour() {
                w.advance(t, 0.1, true, true);
                t += 0.1;
            }
            assert_eq!(w.x, 0.0, "waits for a way round");
            w.detour(0, Vec::new(), None);
        }
        assert!(!w.wants_detour());
        let tried = t;
        while t < tried + MAX_WAIT_S - 0.5 {
            w.advance(t, 0.1, true, true);
            t += 0.1;
        }
        assert_eq!(w.x, 0.0, "waits at first");
        for _ in 0..20 {
            w.advance(t, 0.1, true, true);
            t += 0.1;
        }
        assert!(w.x > 0.5, "then walks on: {}", w.x);
    }

    #[test]
    fn a_person_never_squeezes_past_a_moving_robot() {
        let mut w = Walker::new(0.0, 0.0, 1.0);
        w.queue.push_back(wp(10.0, 0.0, 0.0));
        w.tries = MAX_TRIES;
        let mut t = 0.0;
        while t < 3.0 * MAX_WAIT_S {
            w.advance(t, 0.1, true, false);
            t += 0.1;
        }
        assert_eq!(w.x, 0.0);
        assert!(t >= w.squeeze_until_s);
    }

    #[test]
    fn a_way_round_is_walked_first_and_its_tries_end_at_the_persons_own_point() {
        let mut w = Walker::new(0.0, 0.0, 1.0);
        // The second point is where the robot stands: the way round drops it.
        w.queue
            .extend([wp(2.0, 0.0, 0.0), wp(3.0, 0.0, 0.0), wp(5.0, 0.0, 0.0)]);
        let mut t = 0.0;
        while !w.wants_detour() {
            w.advance(t, 0.1, true, true);
            t += 0.1;
        }
        // A first way round, then a second instead of what is left of it.
        w.detour(0, vec![wp(9.0, 9.0, 0.0)], None);
        assert_eq!((w.tries, w.detour, w.queue.len()), (1, 1, 4));
        w.detour(2, vec![wp(0.0, 1.0, 0.0), wp(4.0, 1.0, 0.0)], None);
        assert_eq!((w.tries, w.detour, w.queue.len()), (2, 2, 3));
        assert!(!w.wants_detour(), "waiting starts again");
        let mut visited_side = false;
        while !w.queue.is_empty() {
            w.advance(t, 0.1, false, true);
            t += 0.1;
            visited_side |= (w.y - 1.0).abs() < 1e-9;
            if w.detour == 0 && w.queue.len() == 1 {
                assert_eq!(w.tries, 2, "still on the way round");
            }
        }
        assert!(visited_side);
        assert!((w.x - 5.0).abs() < 1e-9 && w.y.abs() < 1e-9, "{w:?}");
        assert_eq!((w.tries, w.detour), (0, 0), "back on its own route");
    }

    #[test]
    fn walks_pauses_and_waits_when_blocked() {
        let mut w = Walker::new(0.0, 0.0, 1.0);
        w.queue.extend([wp(1.0, 0.0, 2.0), wp(1.0, 1.0, 0.0)]);
        let mut t = 0.0;
        let dt = 0.1;
        // 1 m at 1 m/s: there after 10 steps, then a 2 s pause.
        for _ in 0..10 {
            w.advance(t, dt, false, true);
            t += dt;
        }
        assert!((w.x - 1.0).abs() < 1e-9 && w.y.abs() < 1e-9, "{w:?}");
        assert_eq!(w.heading(t), None);
        w.advance(t, dt, false, true);
        assert!(w.y.abs() < 1e-9, "moved while pausing");
        t += 2.0;
        // Blocked: it stays put.
        w.advance(t, dt, true, true);
        assert!(w.y.abs() < 1e-9);
        assert_eq!(w.heading(t), Some((0.0, 1.0)));
        for _ in 0..11 {
            w.advance(t, dt, false, true);
            t += dt;
        }
        assert!((w.y - 1.0).abs() < 1e-9);
        assert!(w.is_idle(t));
    }
}
