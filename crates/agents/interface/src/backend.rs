//! What the web layer needs from the rest of the system, as one trait.
//!
//! The web server never touches the bus itself: it asks a [`Backend`]. The product's backend
//! ([`crate::bus_backend`]) answers over the bus (scheduling and kbase queryables, robot state
//! subscriptions); [`crate::memory::MemoryBackend`] answers from memory, for tests of the web
//! layer. It answers with the web's view of the system ([`crate::view`]).

use std::future::Future;

use tokio::sync::broadcast;
use umr_msgs::{
    BookingRequest, CameraImage, CameraRequest, CancelRequest, QuoteReply, SimTime, Teleop,
};

use crate::view::Obstacles;
pub use crate::view::{BookingRecord, FloorMap, LiveEvent, LocationInfo, RobotView, User};

/// Why the backend could not answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BackendError {
    /// The agent that should answer did not (down, timed out).
    #[error("{0}")]
    Unavailable(String),
    /// The agent answered no (cancel of a finished booking, a command the robot refused).
    #[error("{0}")]
    Refused(String),
    /// No such thing (robot, booking).
    #[error("{0}")]
    NotFound(String),
    /// The agent's answer made no sense.
    #[error("{0}")]
    Internal(String),
}

pub type BackendResult<T> = Result<T, BackendError>;

/// The rest of the system, as the web layer sees it.
pub trait Backend: Send + Sync + 'static {
    /// The sim clock's time now.
    fn now(&self) -> SimTime;
    /// Checks a user name and password; `None` when they do not match.
    fn authenticate(
        &self,
        username: &str,
        password: &str,
    ) -> impl Future<Output = BackendResult<Option<User>>> + Send;
    /// Would this booking fit? (Nothing is stored.)
    fn quote(&self, req: BookingRequest) -> impl Future<Output = BackendResult<QuoteReply>> + Send;
    /// Book it if it fits.
    fn book(&self, req: BookingRequest) -> impl Future<Output = BackendResult<QuoteReply>> + Send;
    /// Cancel a booking (an executing one is aborted). The web layer has already checked
    /// that the caller may.
    fn cancel(&self, req: CancelRequest) -> impl Future<Output = BackendResult<()>> + Send;
    /// Bookings of one user, or of everyone (`None`), newest first.
    fn bookings(
        &self,
        user: Option<&str>,
    ) -> impl Future<Output = BackendResult<Vec<BookingRecord>>> + Send;
    fn booking(&self, id: u64)
        -> impl Future<Output = BackendResult<Option<BookingRecord>>> + Send;
    /// Every robot heard from, by id.
    fn robots(&self) -> Vec<RobotView>;
    /// What a robot's depth camera sees now (for the telepresence map), if it has reported.
    fn obstacles(&self, robot: &str) -> Option<Obstacles>;
    /// Robot and booking changes from now on.
    fn events(&self) -> broadcast::Receiver<LiveEvent>;
    /// The places of the building.
    fn locations(&self) -> Vec<LocationInfo>;
    /// The floors' maps, lowest first.
    fn floors(&self) -> Vec<FloorMap>;
    /// One image from a robot's camera.
    fn camera(
        &self,
        robot: &str,
        req: CameraRequest,
    ) -> impl Future<Output = BackendResult<CameraImage>> + Send;
    /// Sends a telepresence command from `user` (the web layer has checked they drive).
    fn teleop(
        &self,
        robot: &str,
        user: &str,
        cmd: Teleop,
    ) -> impl Future<Output = BackendResult<()>> + Send;
}
