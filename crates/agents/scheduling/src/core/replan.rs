//! How the scheduling core reschedules every active booking after a change: bookings whose
//! window passed unstarted are abandoned; when no schedule fits the rest, the fewest bookings
//! are abandoned (`umr_schedule::advice::fewest_to_abandon`) and their owners told why.

use std::collections::BTreeSet;

use umr_agent::Outputs;
use umr_msgs::SimTime;
use umr_schedule::advice;

use super::instance::{booking_of, rel_window, Built, Key};
use super::solve::{Fit, Placement};
use super::SchedulingCore;

impl SchedulingCore {
    /// Reschedules every active booking. Bookings whose window passed unstarted are
    /// abandoned; when no schedule fits the rest, the fewest bookings are abandoned
    /// (`advice::fewest_to_abandon`) and their owners told why.
    /// `cause` (what changed: "booking #3 ran over its planned end") is what an abandoned
    /// booking's owner is told.
    pub(super) fn replan(&mut self, now: SimTime, cause: &str, out: &mut Outputs) {
        if !self.robots.values().any(|r| self.schedulable(r, now)) {
            // No robot at all: keep every booking as it is until one comes back (or its window
            // passes, which the next replan with a robot will tell its owner).
            self.publish_plans(now, out);
            return;
        }
        self.abandon_passed(now, out);
        let none = BTreeSet::new();
        let placed = match self.build(now, None, &none) {
            Ok(b) => match self.solve_built(now, &b, self.settings.solve_limit_s()) {
                Fit::Placed(p) => p,
                Fit::Impossible(why) => {
                    let (dropped, placed) = self.fewest_to_abandon(now, &b);
                    let why = format!("{cause}, and the bookings no longer all fit ({why})");
                    for id in dropped {
                        self.abandon(id, &why, now, out);
                    }
                    placed
                }
            },
            Err(_) => Placement::default(),
        };
        self.charges = placed.charges.clone();
        let moves = self.moves(&placed);
        self.apply(moves, now, out);
        self.publish_plans(now, out);
    }

    /// Abandons every booking whose window passed before a robot could start it.
    fn abandon_passed(&mut self, now: SimTime, out: &mut Outputs) {
        let passed: Vec<u64> = self
            .active
            .values()
            .filter(|a| a.executing_since.is_none())
            .filter(|a| {
                let (lo, hi) = rel_window(now, a.window);
                hi < lo
            })
            .map(|a| a.id)
            .collect();
        for id in passed {
            self.abandon(
                id,
                "its time window passed before a robot could start it",
                now,
                out,
            );
        }
    }

    /// The fewest bookings to give up so that the rest fit, and where the rest go. Exact by
    /// `advice::fewest_to_abandon` (ties: Σ starts); if that is undecided in time, the newest
    /// bookings go first until the rest fit.
    fn fewest_to_abandon(&self, now: SimTime, b: &Built) -> (Vec<u64>, Placement) {
        if let Ok(ab) = advice::fewest_to_abandon(&b.inst, self.advice_deadline()) {
            let (schedule, charges) = ab.plan.to_assignments(&b.inst);
            let dropped = ab.abandon.iter().filter_map(|id| booking_of(id)).collect();
            return (dropped, self.place(now, b, &schedule, &charges));
        }
        let limit = self.settings.fallback_limit_s();
        let mut ids: Vec<u64> = b
            .keys
            .iter()
            .filter_map(|k| match k {
                Key::Booking(id) => Some(*id),
                Key::New => None,
            })
            .collect();
        ids.reverse(); // newest first
        let mut skip = BTreeSet::new();
        for &a in &ids {
            skip.insert(a);
            if let Fit::Placed(p) = self.solve(now, None, &skip, limit) {
                return (skip.into_iter().collect(), p);
            }
        }
        (ids, Placement::default())
    }
}
