//! What the sim (or a real robot's drivers) publishes, and what navigation sends back.

use serde::{Deserialize, Serialize};

use crate::{finite, SimTime, Validate};

/// A planar pose on one floor: metres and radians (map frame, x east, y north, θ CCW from x).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Validate for Pose {
    fn validate(&self) -> Result<(), String> {
        finite("x", self.x)?;
        finite("y", self.y)?;
        finite("theta", self.theta)
    }
}

/// A velocity in the robot's own frame (omnidirectional base): m/s and rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    pub vx: f64,
    pub vy: f64,
    pub omega: f64,
}

impl Validate for Twist {
    fn validate(&self) -> Result<(), String> {
        finite("vx", self.vx)?;
        finite("vy", self.vy)?;
        finite("omega", self.omega)
    }
}

/// `umr/robot/{id}/odom` (noisy, drifting) and `…/ground_truth` (exact, tests and monitor only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub stamp: SimTime,
    pub floor: i32,
    pub pose: Pose,
    pub velocity: Twist,
}

impl Validate for Odometry {
    fn validate(&self) -> Result<(), String> {
        self.pose.validate()?;
        self.velocity.validate()
    }
}

/// `umr/robot/{id}/scan` and `…/laser`: ranges along evenly spaced rays in the robot's frame.
/// A ray that sees nothing within `range_max_m` reports `None` (JSON null).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scan {
    pub stamp: SimTime,
    /// Bearing of the first ray, radians, robot frame.
    pub angle_min: f64,
    /// Angle between consecutive rays.
    pub angle_step: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
    pub ranges: Vec<Option<f32>>,
}

impl Validate for Scan {
    fn validate(&self) -> Result<(), String> {
        finite("angle_min", self.angle_min)?;
        finite("angle_step", self.angle_step)?;
        finite("range_max_m", self.range_max_m)?;
        if self.ranges.iter().flatten().any(|r| !r.is_finite()) {
            return Err("ranges must be finite or null".into());
        }
        Ok(())
    }
}

/// `umr/robot/{id}/cmd_vel`: navigation → sim (or motor driver).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CmdVel {
    pub stamp: SimTime,
    pub twist: Twist,
}

impl Validate for CmdVel {
    fn validate(&self) -> Result<(), String> {
        self.twist.validate()
    }
}

/// `umr/robot/{id}/collision`: the robot touched something.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    pub stamp: SimTime,
    pub floor: i32,
    /// Where the contact was, map frame.
    pub x: f64,
    pub y: f64,
    /// What was hit: "wall", "furniture:table-3", "person:p2", "robot:cobot1", …
    pub with: String,
}

impl Validate for Collision {}

/// Body of a `get` on `umr/robot/{id}/camera`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CameraRequest {
    /// Pan relative to the robot's heading, radians; tilt, radians up.
    #[serde(default)]
    pub pan: f64,
    #[serde(default)]
    pub tilt: f64,
    #[serde(default)]
    pub width: Option<u32>,
    #[serde(default)]
    pub height: Option<u32>,
    /// "png" (default) or "jpeg".
    #[serde(default)]
    pub format: Option<String>,
}

impl Validate for CameraRequest {
    fn validate(&self) -> Result<(), String> {
        finite("pan", self.pan)?;
        finite("tilt", self.tilt)?;
        for (what, v) in [("width", self.width), ("height", self.height)] {
            if let Some(v) = v {
                if !(16..=1920).contains(&v) {
                    return Err(format!("{what} must be within 16..=1920, got {v}"));
                }
            }
        }
        match self.format.as_deref() {
            None | Some("png") | Some("jpeg") => Ok(()),
            Some(f) => Err(format!("format must be \"png\" or \"jpeg\", got {f:?}")),
        }
    }
}

/// Reply to a camera `get`: the image, base64-encoded so it stays JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraImage {
    pub stamp: SimTime,
    pub format: String,
    pub width: u32,
    pub height: u32,
    pub data_base64: String,
}

impl Validate for CameraImage {}
