//! Orientation and swivel teleoperation (paper sec. VI): the scenario file's
//! `[controller.teleop_pose]`, the references it derives each tick in T, and the
//! levels they add to the stack.
//!
//! References, from t0 of the episode (its first tick in T, as the position offset):
//!
//! ```text
//! R_E^d   = dead(s · turn_B) · R_E(t0)         turn_B: the hand's rotation since t0 in B
//! φ^d     = φ_robot(t1) + s_φ · wrap(φ_op − φ_op(t1))
//! ```
//!
//! dead(·) shortens the hand's rotation angle by the deadband (tremor and drift do not
//! move the tool); t1 is the first tick of the episode at which both swivels are
//! defined (at t0 the operator's arm hangs straight and has none). Levels in T:
//!
//! | orientation commanded | levels after the joint box |
//! |---|---|
//! | no (the paper)  | position · camera centring · swivel |
//! | yes, `centering = "off"`  | position + orientation · swivel |
//! | yes, `centering = "below"` | position + orientation · swivel · camera centring |

use nalgebra::UnitQuaternion;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::hqp::{Level, Rows};
use crate::kinematics::Kinematics;
use crate::model::RobotModel;
use crate::params::{Checker, ParamError};
use crate::tasks::orientation::OrientationTask;
use crate::tasks::swivel::{wrap_angle, SwivelFrames, SwivelTask};
use crate::tasks::Task;

/// How the wrist-camera centring yields to the operator's orientation command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "lowercase")]
pub enum CenteringYield {
    /// No centring while the operator commands the orientation: they are looking
    /// around, the robot must not pull the view back to the bunch (default).
    #[default]
    Off,
    /// Centring stays, below the orientation and the swivel: it acts only in the
    /// redundancy they leave.
    Below,
}

/// Orientation and swivel teleoperation (the scenario file's
/// `[controller.teleop_pose]`). Both are off by default: the paper's teleoperation
/// commands the TCP position only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct TeleopPoseConfig {
    /// The operator's hand IMU commands the TCP orientation in T (default false).
    pub orientation: bool,
    /// TCP rotation per hand rotation (default 1).
    pub orientation_scale: f64,
    /// Hand rotations smaller than this do not turn the tool; larger ones are
    /// shortened by it, rad (default 0.03).
    pub orientation_deadband_rad: f64,
    /// Closed-loop gain of the TCP orientation, 1/s (default 3).
    pub orientation_gain: f64,
    /// TCP angular speed cap of the orientation task, rad/s (default 0.6).
    pub orientation_max_rate_rad_s: f64,
    /// How the camera centring yields to the orientation command: "off" (default) or
    /// "below".
    pub centering: CenteringYield,
    /// The operator's elbow swivel commands the robot arm's swivel in T, a level
    /// below the TCP task (default false).
    pub swivel: bool,
    /// Robot swivel per operator swivel (default 1).
    pub swivel_scale: f64,
    /// Closed-loop gain of the swivel, 1/s (default 2).
    pub swivel_gain: f64,
    /// Swivel rate cap, rad/s (default 0.5).
    pub swivel_max_rate_rad_s: f64,
    /// An arm bent less than this at the elbow (or whose shoulder–wrist axis is this
    /// near the vertical) has no swivel, rad (default 0.35, 20°).
    pub swivel_min_bend_rad: f64,
    /// The robot's shoulder, elbow and wrist frames.
    pub swivel_frames: SwivelFrames,
}

impl Default for TeleopPoseConfig {
    fn default() -> Self {
        Self {
            orientation: false,
            orientation_scale: 1.0,
            orientation_deadband_rad: 0.03,
            orientation_gain: 3.0,
            orientation_max_rate_rad_s: 0.6,
            centering: CenteringYield::Off,
            swivel: false,
            swivel_scale: 1.0,
            swivel_gain: 2.0,
            swivel_max_rate_rad_s: 0.5,
            swivel_min_bend_rad: 0.35,
            swivel_frames: SwivelFrames::default(),
        }
    }
}

impl TeleopPoseConfig {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> std::result::Result<(), ParamError> {
        let mut c = Checker::new();
        c.positive("orientation_scale", self.orientation_scale);
        c.within(
            "orientation_deadband_rad",
            self.orientation_deadband_rad,
            0.0,
            0.5,
        );
        c.positive("orientation_gain", self.orientation_gain);
        c.positive(
            "orientation_max_rate_rad_s",
            self.orientation_max_rate_rad_s,
        );
        c.positive("swivel_scale", self.swivel_scale);
        c.positive("swivel_gain", self.swivel_gain);
        c.positive("swivel_max_rate_rad_s", self.swivel_max_rate_rad_s);
        c.within("swivel_min_bend_rad", self.swivel_min_bend_rad, 0.01, 1.5);
        c.nested("swivel_frames", self.swivel_frames.validate());
        c.finish()
    }
}

/// This tick's orientation and swivel references in T (both `None`: position only).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoseCommand {
    /// Desired TCP orientation, B.
    pub orientation: Option<UnitQuaternion<f64>>,
    /// Desired swivel of the robot arm, rad.
    pub swivel_rad: Option<f64>,
}

/// What one tick tells [`TeleopPose::command`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseInputs {
    /// A new t0 this tick (the first tick of the episode).
    pub anchored_now: bool,
    /// The TCP orientation now, B.
    pub tcp_rotation: UnitQuaternion<f64>,
    /// The hand's rotation since t0, B (once calibrated).
    pub hand_turn_b: Option<UnitQuaternion<f64>>,
    /// The operator's swivel now, rad (when defined).
    pub operator_swivel_rad: Option<f64>,
    /// The robot arm's swivel now, rad (when defined).
    pub robot_swivel_rad: Option<f64>,
}

/// The episode's anchors and the references derived from them.
#[derive(Debug, Clone, PartialEq)]
pub struct TeleopPose {
    config: TeleopPoseConfig,
    tcp_at_t0: Option<UnitQuaternion<f64>>,
    /// (operator, robot) swivel at t1.
    swivel_at_t1: Option<(f64, f64)>,
    last_swivel_rad: Option<f64>,
}

impl TeleopPose {
    /// No episode yet.
    pub fn new(config: TeleopPoseConfig) -> Self {
        Self {
            config,
            tcp_at_t0: None,
            swivel_at_t1: None,
            last_swivel_rad: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TeleopPoseConfig {
        &self.config
    }

    /// Leaves the episode (the next T tick that sets t0 starts a new one).
    pub fn end_episode(&mut self) {
        self.tcp_at_t0 = None;
        self.swivel_at_t1 = None;
        self.last_swivel_rad = None;
    }

    /// This T tick's references.
    pub fn command(&mut self, inputs: &PoseInputs) -> PoseCommand {
        if inputs.anchored_now {
            self.end_episode();
            self.tcp_at_t0 = Some(inputs.tcp_rotation);
        }
        PoseCommand {
            orientation: self.orientation(inputs),
            swivel_rad: self.swivel(inputs),
        }
    }

    fn orientation(&self, inputs: &PoseInputs) -> Option<UnitQuaternion<f64>> {
        if !self.config.orientation {
            return None;
        }
        let (t0, turn) = (self.tcp_at_t0?, inputs.hand_turn_b?);
        Some(self.shaped(&turn) * t0)
    }

    /// The hand's turn through the deadband and the scale.
    fn shaped(&self, turn: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
        let v = turn.scaled_axis();
        let angle = v.norm();
        let kept =
            self.config.orientation_scale * (angle - self.config.orientation_deadband_rad).max(0.0);
        if angle <= 0.0 || kept <= 0.0 {
            return UnitQuaternion::identity();
        }
        UnitQuaternion::from_scaled_axis(v * (kept / angle))
    }

    fn swivel(&mut self, inputs: &PoseInputs) -> Option<f64> {
        if !self.config.swivel || self.tcp_at_t0.is_none() {
            return None;
        }
        if self.swivel_at_t1.is_none() {
            if let (Some(op), Some(robot)) = (inputs.operator_swivel_rad, inputs.robot_swivel_rad) {
                self.swivel_at_t1 = Some((op, robot));
            }
        }
        let (op0, robot0) = self.swivel_at_t1?;
        // An operator arm that straightens keeps the last reference (no swivel to copy).
        if let Some(op) = inputs.operator_swivel_rad {
            self.last_swivel_rad = Some(robot0 + self.config.swivel_scale * wrap_angle(op - op0));
        }
        self.last_swivel_rad
    }
}

/// The tasks orientation and swivel teleoperation add to the stack in T.
#[derive(Debug, Clone, PartialEq)]
pub struct TeleopTasks {
    orientation: OrientationTask,
    swivel: Option<SwivelTask>,
    centering: CenteringYield,
}

impl TeleopTasks {
    /// The tasks of `config` on `model` (the swivel frames must be frames of its chain).
    pub fn new(model: &RobotModel, config: &TeleopPoseConfig) -> Result<Self> {
        let swivel = match config.swivel {
            true => Some(SwivelTask::new(
                model,
                &config.swivel_frames,
                config.swivel_gain,
                config.swivel_max_rate_rad_s,
                config.swivel_min_bend_rad,
            )?),
            false => None,
        };
        Ok(Self {
            orientation: OrientationTask::new(
                config.orientation_gain,
                config.orientation_max_rate_rad_s,
                1.0,
            )?,
            swivel,
            centering: config.centering,
        })
    }

    /// The swivel task, when the swivel is commanded.
    pub fn swivel(&self) -> Option<&SwivelTask> {
        self.swivel.as_ref()
    }

    /// The levels of T after the joint box (see the module's table): `position` is the
    /// TCP position task's rows, `centering` the camera centring's (if any).
    pub fn levels(
        &self,
        model: &RobotModel,
        kinematics: &Kinematics,
        position: Rows,
        centering: Option<Rows>,
        pose: &PoseCommand,
    ) -> Vec<Level> {
        let swivel = match (&self.swivel, pose.swivel_rad) {
            (Some(task), Some(desired)) => task
                .rows(model, kinematics, desired)
                .map(|rows| Level::new("swivel", rows)),
            _ => None,
        };
        let centering = centering.map(|rows| Level::new("camera centering", rows));
        let mut levels = Vec::with_capacity(3);
        match pose.orientation {
            None => {
                levels.push(Level::new("teleoperation", position));
                levels.extend(centering);
                levels.extend(swivel);
            }
            Some(desired) => {
                let orientation = self.orientation.update(kinematics, desired);
                levels.push(Level::new("teleoperation", position.stacked(&orientation)));
                levels.extend(swivel);
                if self.centering == CenteringYield::Below {
                    levels.extend(centering);
                }
            }
        }
        levels
    }
}
