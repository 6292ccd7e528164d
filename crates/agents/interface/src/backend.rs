//! What the web layer needs from the rest of the system, as one trait.
//!
//! The web server never touches the bus itself: it asks a [`Backend`]. The product's backend
//! ([`crate::bus_backend`]) answers over the bus (scheduling and kbase queryables, robot state
//! subscriptions); [`crate::memory::MemoryBackend`] answers from memory, for tests of the web
//! layer. The types here are the web's view of the system: a booking with its scheduled and
//! actual times, a robot with its plan and trail, a floor's map.

use std::future::Future;

use serde::Serialize;
use tokio::sync::broadcast;
use umr_msgs::{
    BookingRequest, BookingStatus, CameraImage, CameraRequest, CancelRequest, QuoteReply,
    RobotPlan, RobotState, SimTime, TaskSpec, Teleop, TimeRequest,
};

/// A signed-in person.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct User {
    pub name: String,
    pub admin: bool,
}

/// One booking as the pages and the API show it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BookingRecord {
    pub id: u64,
    pub user: String,
    pub spec: TaskSpec,
    pub when: TimeRequest,
    pub status: BookingStatus,
    pub robot: Option<String>,
    pub scheduled_start: Option<SimTime>,
    pub scheduled_end: Option<SimTime>,
    pub actual_start: Option<SimTime>,
    pub actual_end: Option<SimTime>,
    /// What stopped it, when it did not succeed ("low battery", "blocked path", …).
    pub outcome: Option<String>,
}

/// A named place a task can name.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LocationInfo {
    pub name: String,
    /// "office", "kitchen", …
    pub kind: String,
    pub floor: i32,
    pub x: f64,
    pub y: f64,
}

/// One floor's map, for the monitor and telepresence pages.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FloorMap {
    pub level: i32,
    pub name: String,
    /// The map frame's extent shown: min x, min y, width, height (metres, y north).
    pub bounds: [f64; 4],
    /// SVG elements (no `<svg>` wrapper) in the *page* frame: x east, y down, i.e. a map
    /// point (x, y) is drawn at (x, flip_y - y) with `flip_y` = 2·min y + height.
    pub svg_body: String,
}

impl FloorMap {
    /// The constant that turns a map y into a page y (`page_y = flip_y - y`).
    pub fn flip_y(&self) -> f64 {
        2.0 * self.bounds[1] + self.bounds[3]
    }
}

/// A robot as the monitor shows it: its last state, its plan and where it has been.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotView {
    pub state: RobotState,
    pub plan: Option<RobotPlan>,
    /// Recent positions on the current floor, oldest first.
    pub trail: Vec<[f64; 2]>,
}

/// Something the live pages should show at once.
#[derive(Debug, Clone, PartialEq)]
pub enum LiveEvent {
    Robot(Box<RobotView>),
    Booking(Box<BookingRecord>),
}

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
    fn obstacles(&self, robot: &str) -> Option<crate::fleet::Obstacles>;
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
