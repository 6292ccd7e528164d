//! The single-pair search on the roadmap, made fast without changing its answers much.
//!
//! Three things keep a query small on a large building:
//!
//! - **A lower bound across floors.** On the goal's floor the heuristic is the straight-line
//!   time to the goal; on any other floor it is the least, over that floor's elevator lobbies,
//!   of the straight-line time to the lobby plus a lower bound of the lobby's time to the goal
//!   (straight lines between lobbies of a floor, the elevators' ride times, straight line to
//!   the goal). It is consistent (a minimum of consistent functions, equal to that bound at
//!   the lobbies), so A* stays exact; floors that lead nowhere near the goal get an infinite
//!   bound and are never searched.
//! - **Pockets.** A room whose only way out is one door (an office) is a dead end: a quickest
//!   path from outside to outside never goes in. [`find_pockets`] finds these from the grid
//!   itself (two floods from either side of each door, with the door line closed: the side
//!   whose flood stops without meeting the other is a pocket), so a hand-made map needs no
//!   annotations. A query skips the roadmap nodes of every pocket that does not hold its
//!   start or goal (or a room around them). A path that dips into a room and out through the
//!   same door can be a little shorter on the roadmap than the best one outside it; the tests
//!   compare against the full search and the tolerance is in docs/map.md.
//! - **Reused buffers.** The per-node costs live in a per-thread scratch space with a
//!   generation stamp, so a query does not allocate and clear arrays the size of the building.
//!
//! [`Search::Reference`] is the previous whole-building search (heuristic 0 off the goal's
//! floor, no pockets): the tests and `umr map bench` compare the fast search with it.
//!
//! One file per piece: `pockets` (dead-end rooms), `heuristic` (the bound across floors),
//! `landmarks` (ALT bounds) and `scratch` (the reused buffers); [`crate::plan`] runs the
//! search with them.

mod heuristic;
mod landmarks;
mod pockets;
mod scratch;

pub(crate) use heuristic::{Heuristic, LobbyLink};
pub(crate) use landmarks::Landmarks;
pub(crate) use pockets::{find_pockets, link_parents, pocket_at, Pocket, NO_POCKET};
pub(crate) use scratch::{Scratch, SCRATCH};

/// Which search [`crate::NavMap::plan_with`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Search {
    /// Lower bounds through elevator lobbies, dead-end rooms skipped (the default).
    #[default]
    Fast,
    /// The whole building's roadmap, straight-line heuristic on the goal's floor only: the
    /// slow reference the fast search is measured against.
    Reference,
}
