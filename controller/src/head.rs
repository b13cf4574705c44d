//! The head: a second commanded chain that points the head camera at what the
//! supervisor wants to see (a candidate bunch, or a direction while it searches).
//!
//! The head's chain hangs on a link of the arm chain (the torso): its model runs from
//! that mount link to the head camera's optical frame, and the mount's pose in B comes
//! from the arm's kinematics each tick. Its own small HQP keeps the arm's structure:
//! level 1 is the head joints' limit CBFs ∩ their velocity box (capped at
//! `max_speed_rad_s`), level 2 the image-centring of the gaze point (the same
//! interaction-matrix rows as the wrist camera's centring task).

use nalgebra::{DVector, Isometry3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::hqp::solver::{HqpSettings, HqpSolver};
use crate::hqp::{Level, Stack};
use crate::kinematics::Kinematics;
use crate::model::{FrameId, RobotModel};
use crate::params::{Checker, ParamError};
use crate::tasks::camera_centering::CameraCenteringTask;
use crate::tasks::joint_limits::{JointLimitBox, JointPositionBarrier};

/// Parameters of the head's pointing controller (the scenario file's
/// `[controller.head]`). The CBF gain and margin are the arm's (`cbf_gamma`,
/// `limit_margin`); its two-level HQP runs with the default solver settings (its one
/// task level is 2 rows on 2 joints).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct HeadConfig {
    /// Image-centring gain of the gaze point, 1/s (default 3).
    pub gain_per_s: f64,
    /// Speed cap of every head joint, rad/s (default 1.0; the URDF's limit applies
    /// when it is lower).
    pub max_speed_rad_s: f64,
    /// The gaze is on target when the optical axis is this close to the gaze point's
    /// direction, rad (default 0.03).
    pub on_target_rad: f64,
    /// The head has also settled when a joint limit stops it short of the target: no
    /// joint is commanded faster than this, and one sits on its joint-limit bound,
    /// which allows it no faster either, rad/s (default 0.02).
    pub settled_speed_rad_s: f64,
}

impl Default for HeadConfig {
    fn default() -> Self {
        Self {
            gain_per_s: 3.0,
            max_speed_rad_s: 1.0,
            on_target_rad: 0.03,
            settled_speed_rad_s: 0.02,
        }
    }
}

impl HeadConfig {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> std::result::Result<(), ParamError> {
        let mut c = Checker::new();
        c.positive("gain_per_s", self.gain_per_s);
        c.positive("max_speed_rad_s", self.max_speed_rad_s);
        c.positive("on_target_rad", self.on_target_rad);
        c.positive("settled_speed_rad_s", self.settled_speed_rad_s);
        c.finish()
    }
}

/// Where the head camera is and whether it has settled on its gaze: what the
/// supervisor knows of the head.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadView {
    /// The head camera's optical frame in B (from the encoders).
    pub camera_b: Isometry3<f64>,
    /// The head reached its last gaze, or cannot get closer to it (or has none).
    pub settled: bool,
}

/// One tick of the head.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadOutput {
    /// Joint-velocity command of the head chain, inside its joint box.
    pub qdot: DVector<f64>,
    /// The camera's pose and whether the head has settled on this tick's gaze.
    pub view: HeadView,
    /// Angle between the optical axis and the gaze point's direction, rad (no gaze:
    /// none).
    pub gaze_error_rad: Option<f64>,
    /// Whether the head's HQP solved.
    pub hqp_ok: bool,
}

/// The head's pointing controller.
pub struct HeadController {
    model: RobotModel,
    /// The mount link, as a frame of the arm model.
    mount: FrameId,
    limits: JointLimitBox,
    pointing: CameraCenteringTask,
    hqp: HqpSolver,
    config: HeadConfig,
    /// Whether the last tick settled on its gaze (true before the first).
    settled: bool,
}

/// The head's kinematics at one tick: computed once, used for the supervisor's view
/// and for the head's own tick.
#[derive(Debug, Clone)]
pub struct HeadPose {
    /// The mount link in B (from the arm's kinematics).
    x_bm: Isometry3<f64>,
    /// The head chain's kinematics in the mount frame.
    kinematics: Kinematics,
    /// The head camera's optical frame in B.
    camera_b: Isometry3<f64>,
}

impl HeadController {
    /// The head of `arm`: `model` is the head chain from its mount link (a link of the
    /// arm chain, or fixed to one) to the head camera's optical frame (its tip). `gamma`
    /// and `margin` are the joint-limit barrier's, `ts_s` the control period.
    pub fn new(
        arm: &RobotModel,
        model: RobotModel,
        config: &HeadConfig,
        gamma: f64,
        ts_s: f64,
        margin: f64,
    ) -> Result<Self> {
        config
            .validate()
            .map_err(|e| crate::ControllerError::InvalidParameter {
                name: format!("head.{}", e.key),
                problem: e.problem,
            })?;
        let mount = arm.frame(&model.chain().base_link)?;
        let barrier = JointPositionBarrier::new(&model, gamma, ts_s, margin)?;
        let velocity_max = DVector::from_iterator(
            model.dof(),
            model
                .limits()
                .iter()
                .map(|l| l.velocity_max.min(config.max_speed_rad_s)),
        );
        let tip = model.chain().tip_link.clone();
        Ok(Self {
            pointing: CameraCenteringTask::new(&model, &tip, config.gain_per_s, 1.0)?,
            limits: JointLimitBox::with_barrier(barrier, velocity_max),
            hqp: HqpSolver::new(HqpSettings::default()),
            mount,
            model,
            config: *config,
            settled: true,
        })
    }

    /// The head chain's model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Whether a joint limit holds the head: every joint slower than
    /// `settled_speed_rad_s`, and one pressed against a box bound that small (a slow
    /// head far from its limits is still turning).
    fn stopped_at_a_limit(&self, joint_box: &crate::hqp::JointBox, qdot: &DVector<f64>) -> bool {
        let slow = self.config.settled_speed_rad_s;
        let pressed = (0..qdot.len()).any(|i| {
            let (lo, hi, v) = (joint_box.lower[i], joint_box.upper[i], qdot[i]);
            (hi <= slow && v >= hi - 1e-9) || (lo >= -slow && v <= lo + 1e-9)
        });
        qdot.amax() <= slow && pressed
    }

    /// The head's kinematics at head joints `q` and the arm's kinematics.
    pub fn pose(
        &self,
        arm: &RobotModel,
        arm_kinematics: &Kinematics,
        q: &DVector<f64>,
    ) -> Result<HeadPose> {
        let x_bm = arm_kinematics.frame_pose(arm, self.mount);
        let kinematics = Kinematics::new(&self.model, q)?;
        let camera_b = x_bm * kinematics.x_be();
        Ok(HeadPose {
            x_bm,
            kinematics,
            camera_b,
        })
    }

    /// The head camera's pose in B at the head joints `q` and the arm's kinematics.
    pub fn camera_pose(
        &self,
        arm: &RobotModel,
        arm_kinematics: &Kinematics,
        q: &DVector<f64>,
    ) -> Result<Isometry3<f64>> {
        Ok(self.pose(arm, arm_kinematics, q)?.camera_b)
    }

    /// What the supervisor knows of the head at `pose`: the camera, and whether the
    /// last tick settled on its gaze.
    pub fn view(&self, pose: &HeadPose) -> HeadView {
        HeadView {
            camera_b: pose.camera_b,
            settled: self.settled,
        }
    }

    /// One tick at head joints `q`: turn toward `gaze` (a point in B), or hold still.
    pub fn tick(
        &mut self,
        arm: &RobotModel,
        arm_kinematics: &Kinematics,
        q: &DVector<f64>,
        gaze: Option<&Vector3<f64>>,
    ) -> Result<HeadOutput> {
        let pose = self.pose(arm, arm_kinematics, q)?;
        self.tick_at(&pose, gaze)
    }

    /// One tick with the head's kinematics already computed (by the caller, for the
    /// supervisor's view), so the tick does not compute them again.
    pub fn tick_at(&mut self, pose: &HeadPose, gaze: Option<&Vector3<f64>>) -> Result<HeadOutput> {
        let out = self.point(pose, gaze)?;
        self.settled = out.view.settled;
        Ok(out)
    }

    fn point(&mut self, pose: &HeadPose, gaze: Option<&Vector3<f64>>) -> Result<HeadOutput> {
        let HeadPose {
            x_bm,
            kinematics,
            camera_b,
        } = pose;
        let (x_bm, camera_b) = (*x_bm, *camera_b);
        let q = kinematics.q();
        let Some(gaze) = gaze else {
            return Ok(HeadOutput {
                qdot: DVector::zeros(q.len()),
                view: HeadView {
                    camera_b,
                    settled: true,
                },
                gaze_error_rad: None,
                hqp_ok: true,
            });
        };
        // The gaze point in the mount frame: the head's model is expressed there.
        let target_m = x_bm.inverse_transform_point(&(*gaze).into()).coords;
        let rows = self.pointing.rows(&self.model, kinematics, &target_m);
        let stack = Stack {
            joint_box: self.limits.joint_box(q),
            levels: vec![Level::new("head pointing", rows)],
        };
        let solution = self.hqp.solve(&stack)?;
        let error = gaze_error_rad(&camera_b, gaze);
        let settled = error <= self.config.on_target_rad
            || self.stopped_at_a_limit(&stack.joint_box, &solution.qdot);
        Ok(HeadOutput {
            hqp_ok: solution.ok(),
            qdot: solution.qdot,
            view: HeadView { camera_b, settled },
            gaze_error_rad: Some(error),
        })
    }
}

/// Angle between the optical axis (z) of `camera_b` and the direction to `point_b`, rad.
pub fn gaze_error_rad(camera_b: &Isometry3<f64>, point_b: &Vector3<f64>) -> f64 {
    let d = camera_b.inverse_transform_point(&(*point_b).into()).coords;
    match d.try_normalize(1e-9) {
        Some(d) => d.z.clamp(-1.0, 1.0).acos(),
        None => 0.0,
    }
}
