//! Bookings and schedules: what the interface asks the scheduling agent, and what it answers.

use serde::{Deserialize, Serialize};

use crate::{SimTime, TaskSpec, Validate};

/// When the user wants the task; every form becomes a window on the start time.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeRequest {
    /// As soon as possible: the soonest feasible slot.
    Asap,
    /// Exactly at this time.
    At(SimTime),
    /// Anywhere in [start, end].
    Window(SimTime, SimTime),
}

impl Validate for TimeRequest {
    fn validate(&self) -> Result<(), String> {
        if let TimeRequest::Window(s, e) = self {
            if e < s {
                return Err("window end is before its start".into());
            }
        }
        Ok(())
    }
}

/// Body of `umr/scheduling/quote` and `…/book`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BookingRequest {
    pub user: String,
    pub spec: TaskSpec,
    pub when: TimeRequest,
}

impl Validate for BookingRequest {
    fn validate(&self) -> Result<(), String> {
        if !crate::keys::valid_id(&self.user) {
            return Err(format!("user {:?} is not a valid user name", self.user));
        }
        self.spec.validate()?;
        self.when.validate()
    }
}

/// Reply to a quote or a booking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum QuoteReply {
    /// It fits: this robot would start at `start` and end about `end`.
    /// For a booking, `booking_id` is set once it is durably stored.
    Fits {
        booking_id: Option<u64>,
        robot: String,
        start: SimTime,
        end: SimTime,
    },
    /// It does not fit: why, which accepted bookings it collides with, and start times that
    /// would fit, earliest first.
    DoesNotFit {
        reason: String,
        conflicts: Vec<u64>,
        proposals: Vec<SimTime>,
    },
    /// The request itself is wrong (unknown room, window in the past, …).
    Invalid { error: String },
}

impl Validate for QuoteReply {}

/// Body of `umr/scheduling/cancel`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CancelRequest {
    pub booking_id: u64,
    /// Who asks; only the owner or an admin may cancel.
    pub user: String,
    pub admin: bool,
}

impl Validate for CancelRequest {}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BookingStatus {
    Requested,
    Scheduled,
    Executing,
    Completed,
    Failed,
    Cancelled,
    Aborted,
}

impl BookingStatus {
    /// Whether the booking is over (nothing more will happen to it).
    pub fn is_final(self) -> bool {
        matches!(
            self,
            BookingStatus::Completed
                | BookingStatus::Failed
                | BookingStatus::Cancelled
                | BookingStatus::Aborted
        )
    }
}

/// One task of a robot's plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedTask {
    pub booking_id: u64,
    /// Who booked it (telepresence control is theirs).
    pub user: String,
    /// What to do: the executing manager sends this to the robot.
    pub spec: TaskSpec,
    pub start: SimTime,
    pub end: SimTime,
    pub start_location: String,
    pub end_location: String,
}

/// A stop the schedule plans at the robot's dock: it arrives about `start` and charges until
/// `end` (to the scheduler's battery capacity), so that the tasks after it keep the battery above
/// its reserve. The executing manager sends the robot there ([`crate::TaskCommand::Charge`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedCharge {
    pub start: SimTime,
    pub end: SimTime,
    /// The robot's dock (a location of the map).
    pub dock: String,
}

/// `umr/schedule/{robot}`: the robot's plan, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotPlan {
    pub robot: String,
    pub stamp: SimTime,
    pub tasks: Vec<PlannedTask>,
    /// Charge stops between the tasks, in order (absent from the JSON when there are none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub charges: Vec<PlannedCharge>,
}

impl Validate for RobotPlan {}

/// Reply to `umr/scheduling/cancel`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum CancelReply {
    /// Cancelled (and durably recorded); `was_executing` if the robot was told to abort.
    Cancelled {
        booking_id: u64,
        was_executing: bool,
    },
    /// Not cancelled: unknown booking, someone else's, or already over.
    Refused { error: String, kind: CancelRefusal },
}

/// Why a cancel was refused, for the interface's status code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CancelRefusal {
    /// No such booking (404).
    NotFound,
    /// Another user's booking (403).
    Forbidden,
    /// Already completed, failed, cancelled or aborted (409).
    AlreadyOver,
    /// The KBase could not record it (503).
    Unavailable,
}

impl Validate for CancelReply {}

/// `umr/booking/event`: a booking changed (published by the scheduling agent and the executing
/// manager once the change is durably stored). The interface streams these to the browser.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BookingEvent {
    pub booking_id: u64,
    pub user: String,
    pub status: BookingStatus,
    pub robot: Option<String>,
    pub planned_start: Option<SimTime>,
    pub planned_end: Option<SimTime>,
    /// Why, for failed / cancelled / aborted.
    #[serde(default)]
    pub detail: Option<String>,
    pub stamp: SimTime,
}

impl Validate for BookingEvent {}
