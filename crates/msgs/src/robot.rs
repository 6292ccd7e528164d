//! The robot side's messages: state, navigation goals and status, the onboard UI, teleop.

use serde::{Deserialize, Serialize};

use crate::{finite, Pose, SimTime, Twist, Validate};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotStatus {
    Idle,
    Executing,
    Charging,
    Offline,
}

/// `umr/robot/{id}/state`: published by the robot manager a few times a second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    pub robot: String,
    pub stamp: SimTime,
    pub floor: i32,
    /// The robot's own (localized) pose estimate.
    pub pose: Pose,
    /// Battery charge, 0..=1.
    pub battery: f64,
    pub status: RobotStatus,
    pub booking_id: Option<u64>,
    /// The current step of the plan, e.g. "navigate to 7705".
    pub step: Option<String>,
    /// Descriptive progress for the web: "Going to 7705 to pick up a bottle of water…".
    pub progress: Option<String>,
    /// The path navigation is following, map frame, current floor.
    #[serde(default)]
    pub path: Vec<[f64; 2]>,
}

impl Validate for RobotState {
    fn validate(&self) -> Result<(), String> {
        self.pose.validate()?;
        finite("battery", self.battery)?;
        if !(0.0..=1.0).contains(&self.battery) {
            return Err(format!(
                "battery must be within 0..=1, got {}",
                self.battery
            ));
        }
        Ok(())
    }
}

/// Where navigation should go: a named location of the map, or a pose on a floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "target", rename_all = "snake_case")]
pub enum NavTarget {
    Location { name: String },
    Pose { floor: i32, pose: Pose },
}

/// `umr/robot/{id}/nav/goal`: behaviour planner → navigation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum NavCommand {
    Go {
        goal_id: u64,
        target: NavTarget,
        /// Speed cap for this leg (escorting a visitor walks slower), m/s.
        #[serde(default)]
        max_speed: Option<f64>,
        /// A person has cleared the way around the robot (and said so on its screen) after
        /// a goal ended [`NavState::Blocked`] with `too_near`: navigation forgets what it
        /// remembers too near to measure, and the temporary obstacles around it, before
        /// planning.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        cleared: bool,
    },
    Cancel {
        goal_id: u64,
    },
}

impl Validate for NavCommand {
    fn validate(&self) -> Result<(), String> {
        match self {
            NavCommand::Go {
                target, max_speed, ..
            } => {
                if let NavTarget::Pose { pose, .. } = target {
                    pose.validate()?;
                }
                if let Some(v) = max_speed {
                    finite("max_speed", *v)?;
                    if *v <= 0.0 {
                        return Err(format!("max_speed must be positive, got {v}"));
                    }
                }
                Ok(())
            }
            NavCommand::Cancel { .. } => Ok(()),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum NavState {
    /// Under way: distance left along the path, estimated time to arrive.
    Progress {
        distance_left_m: f64,
        eta_s: f64,
    },
    Arrived,
    /// No way through; where the robot is stuck.
    Blocked {
        floor: i32,
        x: f64,
        y: f64,
        detail: String,
        /// Part of what blocks the way is too near for the robot's sensors to measure, so
        /// it cannot tell whether it is still there (a person who stood close and walked on
        /// is not seen gone). A person can look and clear it: the behaviour planner asks,
        /// and sends the goal again with `cleared`.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        too_near: bool,
    },
    Cancelled,
    /// The goal was not accepted (unknown location, unreachable pose).
    Refused {
        reason: String,
    },
}

/// `umr/robot/{id}/nav/status`: navigation → behaviour planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NavStatus {
    pub goal_id: u64,
    pub stamp: SimTime,
    #[serde(flatten)]
    pub state: NavState,
}

impl Validate for NavStatus {}

/// `umr/robot/{id}/nav/excuse`: navigation → onboard UI (which says it) and the people around
/// the robot (the sim's): something the map does not know, perhaps people, stands in the
/// robot's way and it asks to be let by. `path` is the way it means to take from where it is,
/// map frame, on `floor`: who stands on it may step off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExcuseMe {
    pub stamp: SimTime,
    pub floor: i32,
    pub text: String,
    pub path: Vec<[f64; 2]>,
}

/// The most points an [`ExcuseMe`] path may have.
pub const MAX_EXCUSE_POINTS: usize = 64;

impl Validate for ExcuseMe {
    fn validate(&self) -> Result<(), String> {
        if self.text.trim().is_empty() || self.text.chars().count() > crate::MAX_TEXT_CHARS {
            return Err(format!(
                "text must be 1 to {} characters",
                crate::MAX_TEXT_CHARS
            ));
        }
        if self.path.len() > MAX_EXCUSE_POINTS {
            return Err(format!(
                "path has {} points, at most {MAX_EXCUSE_POINTS} allowed",
                self.path.len()
            ));
        }
        if self.path.iter().flatten().any(|v| !v.is_finite()) {
            return Err("path points must be finite".into());
        }
        Ok(())
    }
}

/// `umr/robot/{id}/ui/show`: a message on the touch screen, spoken aloud, with its buttons.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct UiShow {
    /// Identifies this prompt, so that a press answers the right one.
    pub prompt_id: u64,
    pub text: String,
    /// Speak it as well as showing it.
    pub speak: bool,
    /// Buttons to offer ("Done", "Yes", …); empty for an announcement.
    pub buttons: Vec<String>,
}

impl Validate for UiShow {}

/// `umr/robot/{id}/ui/press`: a button was pressed (on the screen, or by a scripted person).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct UiPress {
    pub prompt_id: u64,
    pub button: String,
}

impl Validate for UiPress {}

/// `umr/robot/{id}/teleop`: interface → robot side, during a telepresence slot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum Teleop {
    /// Drive at this velocity (robot frame) for a short time; passes the safety layer.
    Drive { twist: Twist },
    /// Point the camera.
    Camera { pan: f64, tilt: f64 },
    /// Go to a point on the map (a click on the map).
    GoTo { floor: i32, x: f64, y: f64 },
    /// Speak this text through the robot.
    Say { text: String },
    /// Give control back; the robot goes home.
    Release,
}

impl Validate for Teleop {
    fn validate(&self) -> Result<(), String> {
        match self {
            Teleop::Drive { twist } => twist.validate(),
            Teleop::Camera { pan, tilt } => {
                finite("pan", *pan)?;
                finite("tilt", *tilt)
            }
            Teleop::GoTo { x, y, .. } => {
                finite("x", *x)?;
                finite("y", *y)
            }
            Teleop::Say { text } => {
                if text.trim().is_empty() || text.chars().count() > crate::MAX_TEXT_CHARS {
                    return Err(format!(
                        "say text must be 1 to {} characters",
                        crate::MAX_TEXT_CHARS
                    ));
                }
                Ok(())
            }
            Teleop::Release => Ok(()),
        }
    }
}

/// `umr/robot/{id}/localization`: navigation → robot manager, monitor, tests: where the robot
/// believes it is (from the map and its sensors, never from the sim's ground truth), how sure
/// it is, and the path it is following.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Localization {
    pub stamp: SimTime,
    pub floor: i32,
    pub pose: Pose,
    /// Spread of the estimate: position (root of the summed variances), metres; heading, rad.
    pub std_xy_m: f64,
    pub std_theta_rad: f64,
    /// The rest of the path being followed, map frame, this floor (empty when idle).
    #[serde(default)]
    pub path: Vec<[f64; 2]>,
}

impl Validate for Localization {
    fn validate(&self) -> Result<(), String> {
        self.pose.validate()?;
        finite("std_xy_m", self.std_xy_m)?;
        finite("std_theta_rad", self.std_theta_rad)?;
        if self.path.iter().flatten().any(|v| !v.is_finite()) {
            return Err("path points must be finite".into());
        }
        Ok(())
    }
}
