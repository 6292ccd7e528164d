//! People: kinematic bodies walking a queue of points at walking pace, pausing where a point
//! says, waiting while a robot stands close ahead of them. A route person walks a fixed list
//! (once, then stands at its end — in the way, if the scenario wants — or round and round);
//! a wanderer is given a new leg to a random location by the world whenever its queue runs
//! out and its pause is over.
//!
//! A person held up by a robot first tries to get round it, as people do: pass beside it
//! where there is room, else step aside or back and let it by (`way_round` finds such a
//! way, [`Walker::detour`] takes it). Only after a few tries, and only past a robot that
//! stands still, does the person squeeze past it. Asked by a robot to let it by, people
//! beside its way step off it (`make_way`).
//!
//! Modules: `walker` (the pure walking logic), `way_round`, `make_way`; what they need
//! of the world around a person is a `Surroundings`.

use rapier2d::prelude::{ColliderHandle, RigidBodyHandle};
use umr_map::{NavMap, Point};
use umr_msgs::WalkPoint;

pub(crate) mod make_way;
mod walker;
pub(crate) mod way_round;

pub use walker::{Walker, DETOUR_AFTER_S, MAX_TRIES, MAX_WAIT_S, SQUEEZE_S};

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

/// What a person finds around them on their floor: the walls and furniture (the planner's
/// map for people) and the robots standing or driving there.
pub(crate) struct Surroundings<'a> {
    pub nav: &'a NavMap,
    pub level: i32,
    /// Where the robots on the floor (not riding an elevator) are.
    pub robots: Vec<Point>,
    /// A person's radius, metres.
    pub radius_m: f64,
    /// A person's and a robot's radius together: rim to rim is centre to centre less this.
    pub touch_m: f64,
}
