//! Tasks: what a user books, what the executing manager sends a robot, and what the robot
//! reports back while it carries it out.

use serde::{Deserialize, Serialize};

use crate::{SimTime, Validate};

/// What the robot is asked to do. Places are location names of the map (an office number such
/// as "7705", or "kitchen"). The `kind` tags are the ones the web API uses.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TaskSpec {
    /// GoToRoom(room).
    #[serde(rename = "goto")]
    GoToRoom { room: String },
    /// Transport(from, to, object).
    Transport {
        from: String,
        to: String,
        object: String,
    },
    /// DeliverMessage(room, text).
    #[serde(rename = "message")]
    DeliverMessage { room: String, message: String },
    /// Escort(from, to): guide a visitor.
    Escort { from: String, to: String },
    /// Telepresence(room, until): drive there, then the booking user drives it.
    Telepresence {
        room: String,
        /// How long the user holds the robot once it is there, seconds.
        duration_s: u32,
    },
}

impl TaskSpec {
    /// The location where the task starts (where the robot must be at its start time).
    pub fn start_location(&self) -> &str {
        match self {
            TaskSpec::GoToRoom { room }
            | TaskSpec::DeliverMessage { room, .. }
            | TaskSpec::Telepresence { room, .. } => room,
            TaskSpec::Transport { from, .. } | TaskSpec::Escort { from, .. } => from,
        }
    }
    /// The location where the task ends.
    pub fn end_location(&self) -> &str {
        match self {
            TaskSpec::GoToRoom { room }
            | TaskSpec::DeliverMessage { room, .. }
            | TaskSpec::Telepresence { room, .. } => room,
            TaskSpec::Transport { to, .. } | TaskSpec::Escort { to, .. } => to,
        }
    }
    /// The web API's name of the kind.
    pub fn kind_name(&self) -> &'static str {
        match self {
            TaskSpec::GoToRoom { .. } => "goto",
            TaskSpec::Transport { .. } => "transport",
            TaskSpec::DeliverMessage { .. } => "message",
            TaskSpec::Escort { .. } => "escort",
            TaskSpec::Telepresence { .. } => "telepresence",
        }
    }
}

/// Longest free text (object, message) a task may carry, in characters.
pub const MAX_TEXT_CHARS: usize = 500;

fn place(what: &str, name: &str) -> Result<(), String> {
    if name.trim().is_empty() {
        return Err(format!("{what} must name a location"));
    }
    if name.chars().count() > 100 || name.chars().any(char::is_control) {
        return Err(format!("{what} is not a plausible location name: {name:?}"));
    }
    Ok(())
}

fn text(what: &str, t: &str) -> Result<(), String> {
    if t.trim().is_empty() {
        return Err(format!("{what} must not be empty"));
    }
    if t.chars().count() > MAX_TEXT_CHARS {
        return Err(format!("{what} is longer than {MAX_TEXT_CHARS} characters"));
    }
    if t.chars().any(|c| c.is_control() && c != '\n') {
        return Err(format!("{what} contains control characters"));
    }
    Ok(())
}

impl Validate for TaskSpec {
    fn validate(&self) -> Result<(), String> {
        match self {
            TaskSpec::GoToRoom { room } => place("room", room),
            TaskSpec::Transport { from, to, object } => {
                place("from", from)?;
                place("to", to)?;
                text("object", object)
            }
            TaskSpec::DeliverMessage { room, message } => {
                place("room", room)?;
                text("message", message)
            }
            TaskSpec::Escort { from, to } => {
                place("from", from)?;
                place("to", to)
            }
            TaskSpec::Telepresence { room, duration_s } => {
                place("room", room)?;
                if !(60..=4 * 3600).contains(duration_s) {
                    return Err(format!(
                        "telepresence duration must be 1 minute to 4 hours, got {duration_s} s"
                    ));
                }
                Ok(())
            }
        }
    }
}

/// `umr/robot/{id}/task`: executing manager → robot manager.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum TaskCommand {
    /// Carry out this task now.
    Start {
        booking_id: u64,
        spec: TaskSpec,
        /// The user who booked it (telepresence control is theirs).
        user: String,
        planned_start: SimTime,
        planned_end: SimTime,
    },
    /// Stop the task at once, say why, and go home.
    Abort { booking_id: u64, reason: String },
    /// Not busy with a task: go to the dock and charge (a charge stop of the schedule). The
    /// robot charges until its planner's `charged` level, or until its next task starts.
    Charge { reason: String },
}

impl Validate for TaskCommand {
    fn validate(&self) -> Result<(), String> {
        match self {
            TaskCommand::Start { spec, .. } => spec.validate(),
            TaskCommand::Abort { .. } => Ok(()),
            TaskCommand::Charge { reason } => {
                if reason.chars().count() > MAX_TEXT_CHARS {
                    return Err(format!(
                        "charge reason is longer than {MAX_TEXT_CHARS} characters"
                    ));
                }
                Ok(())
            }
        }
    }
}

/// Why a task did not complete.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureReason {
    /// Navigation found no way through.
    BlockedPath,
    /// The battery fell below its reserve; the robot went to charge.
    LowBattery,
    /// An ask timed out with nobody answering.
    NoResponse,
    /// The booking user cancelled it.
    CancelledByUser,
    /// The server aborted it (rescheduling, admin).
    Aborted,
    /// The robot went silent (process or link died).
    RobotOffline,
    /// The robot could not start it (unknown place, busy, …).
    Refused,
}

/// `umr/robot/{id}/task/event`: robot side → server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum TaskEvent {
    Accepted {
        booking_id: u64,
        stamp: SimTime,
    },
    /// A step of the plan began: "navigate to 7705", "ask: Please place …".
    Step {
        booking_id: u64,
        stamp: SimTime,
        index: u32,
        total: u32,
        description: String,
    },
    /// One navigation leg finished (for travel-time calibration).
    Leg {
        booking_id: u64,
        stamp: SimTime,
        distance_m: f64,
        duration_s: f64,
        arrived: bool,
    },
    Done {
        booking_id: u64,
        stamp: SimTime,
        distance_m: f64,
    },
    Failed {
        booking_id: u64,
        stamp: SimTime,
        reason: FailureReason,
        detail: String,
        distance_m: f64,
    },
}

impl TaskEvent {
    pub fn booking_id(&self) -> u64 {
        match self {
            TaskEvent::Accepted { booking_id, .. }
            | TaskEvent::Step { booking_id, .. }
            | TaskEvent::Leg { booking_id, .. }
            | TaskEvent::Done { booking_id, .. }
            | TaskEvent::Failed { booking_id, .. } => *booking_id,
        }
    }
}

impl Validate for TaskEvent {}
