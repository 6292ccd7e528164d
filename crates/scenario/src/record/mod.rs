//! What happened during a run, from what the bus carried: each robot's true trajectory (the
//! sim's ground truth) and distance, collisions, the lowest battery, and every booking change
//! ([`Recorder`]); what a run watches on the bus and how each sample is taken in ([`Watch`]);
//! and when a run is over ([`Ending`]).

mod ending;
mod recorder;
mod trajectory;
mod watch;

pub use ending::Ending;
pub use recorder::{Recorder, Truth, MOVING_M_S};
pub use trajectory::Trajectory;
pub(crate) use watch::RobotTopic;
pub use watch::{Watch, WATCHED};
