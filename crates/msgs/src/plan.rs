//! Robot-side messages between the behaviour planner, the robot manager, navigation's safety
//! layer and the sim: the planner's status, the battery, elevator rides and teleop.

use serde::{Deserialize, Serialize};

use crate::{finite, SimTime, TaskCommand, Teleop, Twist, Validate};

/// `umr/robot/{id}/plan/command`: robot manager → behaviour planner. The manager forwards the
/// executing manager's [`TaskCommand`]s here once it has checked them (not busy, valid).
pub type PlanCommand = TaskCommand;

/// What the behaviour planner is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanMode {
    /// Nothing to do (at home, or stranded where a trip home failed).
    Idle,
    /// Carrying out a booked task.
    Executing,
    /// A telepresence user holds the robot (part of a task).
    Teleop,
    /// The task is over; driving back home. A new task may start at once.
    Homing,
    /// Going to the dock to charge, or charging there.
    Charging,
}

/// `umr/robot/{id}/plan/status`: behaviour planner → robot manager (on every change and
/// once a second).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanStatus {
    pub stamp: SimTime,
    pub mode: PlanMode,
    /// The booking being executed (`Executing` and `Teleop` only).
    pub booking_id: Option<u64>,
    /// The current step, e.g. "navigate to 7705".
    pub step: Option<String>,
    /// Descriptive progress for the web.
    pub progress: Option<String>,
}

impl Validate for PlanStatus {}

/// `umr/robot/{id}/battery`: sim (or the battery driver) → robot side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatteryState {
    pub stamp: SimTime,
    /// State of charge, 0..=1.
    pub charge: f64,
    /// Whether the robot sits on a powered dock.
    pub charging: bool,
}

impl Validate for BatteryState {
    fn validate(&self) -> Result<(), String> {
        finite("charge", self.charge)?;
        if !(0.0..=1.0).contains(&self.charge) {
            return Err(format!("charge must be within 0..=1, got {}", self.charge));
        }
        Ok(())
    }
}

/// `umr/robot/{id}/elevator`: the ride between floors. The planner publishes `Request` when a
/// person has pressed the floor button for the robot (and confirmed it on the screen); the sim
/// moves the robot, standing in the car, to `to_floor` and answers `Arrived`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum ElevatorRide {
    Request {
        elevator: String,
        from_floor: i32,
        to_floor: i32,
    },
    Arrived {
        elevator: String,
        floor: i32,
    },
}

impl Validate for ElevatorRide {}

/// What travels on `umr/robot/{id}/teleop`: a [`Teleop`] command and the user who sent it
/// (the interface fills `user` from the logged-in session; the planner passes on the commands
/// of the user who booked the running telepresence slot only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TeleopRequest {
    pub user: String,
    #[serde(flatten)]
    pub command: Teleop,
}

impl Validate for TeleopRequest {
    fn validate(&self) -> Result<(), String> {
        if self.user.trim().is_empty() {
            return Err("teleop user must not be empty".into());
        }
        self.command.validate()
    }
}

/// `umr/robot/{id}/nav/teleop`: behaviour planner → navigation's safety layer: drive at this
/// velocity (robot frame) until `stamp + hold_s`, still avoiding obstacles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TeleopDrive {
    pub stamp: SimTime,
    pub twist: Twist,
    /// How long the command holds before the robot stops by itself, seconds.
    pub hold_s: f64,
}

impl Validate for TeleopDrive {
    fn validate(&self) -> Result<(), String> {
        self.twist.validate()?;
        finite("hold_s", self.hold_s)?;
        if !(0.0..=5.0).contains(&self.hold_s) {
            return Err(format!("hold_s must be within 0..=5, got {}", self.hold_s));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode;

    #[test]
    fn teleop_request_is_flat_json() {
        let msg = TeleopRequest {
            user: "alice".into(),
            command: Teleop::Say { text: "hi".into() },
        };
        let json = serde_json::to_string(&msg).unwrap();
        assert_eq!(json, r#"{"user":"alice","command":"say","text":"hi"}"#);
        let back: TeleopRequest = decode("k", json.as_bytes()).unwrap();
        assert_eq!(back, msg);
        assert!(decode::<TeleopRequest>("k", br#"{"user":" ","command":"release"}"#).is_err());
    }

    #[test]
    fn battery_out_of_range_is_refused() {
        let err = decode::<BatteryState>("k", br#"{"stamp":0,"charge":1.5,"charging":false}"#);
        assert!(err.is_err());
    }

    #[test]
    fn elevator_ride_tags() {
        let json = br#"{"event":"arrived","elevator":"A","floor":7}"#;
        let ride: ElevatorRide = decode("k", json).unwrap();
        assert_eq!(
            ride,
            ElevatorRide::Arrived {
                elevator: "A".into(),
                floor: 7
            }
        );
    }
}
