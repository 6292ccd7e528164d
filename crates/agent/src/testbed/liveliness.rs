//! Liveliness on the testbed: each live core holds the token `umr/alive/{agent}/{instance}`,
//! which appears when it starts and vanishes when it is killed; and the router, which can die
//! (every message lost, every `get` ended unanswered) and come back (every session declares
//! itself again, so each liveliness subscriber hears every token alive).

use umr_msgs::{keys, SimTime};

use super::{any_intersects, ke, Environment, Testbed};
use crate::Input;

impl<W: Environment> Testbed<W> {
    /// Tells every liveliness subscriber that slot `i`'s token appeared or vanished (and, when
    /// it appears, tells `i` of every token alive that it subscribes to).
    pub(super) fn announce(&mut self, i: usize, alive: bool) {
        if self.router_down_until.is_some() {
            // Nobody hears it; the others learn who is alive when the router is back.
            return;
        }
        let token = self.token_of(i);
        self.tell_subscribers(i, &token, alive);
        if alive {
            self.tell_of_the_living(i);
        }
    }

    fn token_of(&self, i: usize) -> String {
        let (a, inst) = &self.slots[i].name;
        keys::alive(a, inst)
    }

    /// Tells the outside watch and every other live core subscribed that `token` (slot `i`'s)
    /// appeared or vanished.
    fn tell_subscribers(&mut self, i: usize, token: &str, alive: bool) {
        let tk = ke(token);
        if any_intersects(&self.watch_live, &tk) {
            self.watched_live.push((token.to_string(), alive));
        }
        for j in 0..self.slots.len() {
            if j != i
                && self.slots[j].core.is_some()
                && any_intersects(&self.slots[j].live_subs, &tk)
            {
                let input = Input::Liveliness {
                    key: token.to_string(),
                    alive,
                };
                self.queue.push_back((j, input));
            }
        }
    }

    /// Tells slot `i` of every other live core's token that it subscribes to.
    fn tell_of_the_living(&mut self, i: usize) {
        for j in 0..self.slots.len() {
            if j == i || self.slots[j].core.is_none() {
                continue;
            }
            let other = self.token_of(j);
            if any_intersects(&self.slots[i].live_subs, &ke(&other)) {
                let input = Input::Liveliness {
                    key: other,
                    alive: true,
                };
                self.queue.push_back((i, input));
            }
        }
    }

    /// The bus router dies now and is back `down_s` later: meanwhile every message is lost and
    /// every `get` (and those pending now) ends unanswered; the cores and the world run on.
    pub fn router_outage(&mut self, down_s: f64) {
        self.router_down_until = Some(self.now.plus_secs(down_s));
        self.end_gets(|_| true);
    }

    /// Whether the router is down.
    pub fn router_down(&self) -> bool {
        self.router_down_until.is_some()
    }

    /// When the router is back, if it is down.
    pub fn router_back_at(&self) -> Option<SimTime> {
        self.router_down_until
    }

    /// The router is back: every liveliness subscriber hears every token alive.
    pub fn router_back(&mut self) {
        self.router_down_until = None;
        let text = format!(
            "the router is back; {} messages were lost while it was down",
            self.dropped_while_down
        );
        self.log.push((self.now, "bus".into(), text));
        self.dropped_while_down = 0;
        let alive: Vec<(usize, String)> = (0..self.slots.len())
            .filter(|&i| self.slots[i].core.is_some())
            .map(|i| (i, self.token_of(i)))
            .collect();
        for (i, token) in &alive {
            self.tell_subscribers(*i, token, true);
        }
        self.pump();
    }
}
