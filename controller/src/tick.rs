//! The paper's control tick: kinematics → level 1 (joint-limit CBFs) → level 2 (one
//! mode's task) → optional posture level → HQP solve → q̇ command.

use nalgebra::{DVector, Vector3};

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::hqp::solver::{HqpSettings, HqpSolution, HqpSolver};
use crate::hqp::{Level, Stack};
use crate::kinematics::Kinematics;
use crate::model::RobotModel;
use crate::params::{Checker, ParamError};
use crate::spatial::{Twist, Wrench};
use crate::tasks::admittance::{
    AdmittanceGains, AdmittanceInput, AdmittanceTask, HandGuidingInput, HandGuidingTask, Reference,
};
use crate::tasks::camera_centering::CameraCenteringTask;
use crate::tasks::joint_limits::JointLimitBox;
use crate::tasks::posture::PostureTask;
use crate::tasks::teleoperation::{TeleopInput, TeleopPositionTask};
use crate::tasks::Task;
use crate::teleop_pose::{PoseCommand, TeleopPoseConfig, TeleopTasks};

/// Parameters of [`ArmController`] (the scenario file's `[controller]`). Defaults are
/// the paper's values where it gives them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Admittance gains K_M, K_D, K_P (paper sec. V); Ts is the plant's control period.
    pub gains: AdmittanceGains,
    /// CBF class-K gain γ of the joint-limit barriers, 1/s (γ·Ts ≤ 1; default 20).
    pub cbf_gamma: f64,
    /// Margin kept inside each position limit, rad or m (default 0.001).
    pub limit_margin: f64,
    /// Teleoperation: TCP position gain, 1/s (default 4).
    pub teleop_gain: f64,
    /// Teleoperation: TCP speed cap, m/s (default 0.25).
    pub teleop_max_speed_m_s: f64,
    /// Wrist camera frame for image centring during teleoperation (None: not used).
    /// Set by the bench from the scene's wrist camera, not read from the file.
    #[serde(skip)]
    pub camera_frame: Option<String>,
    /// Teleoperation: wrist-camera centring gain, 1/s (default 2).
    pub centering_gain: f64,
    /// Teleoperation of the TCP orientation and the arm's swivel (default: off, the
    /// paper's position-only teleoperation).
    pub teleop_pose: TeleopPoseConfig,
    /// A posture level under everything else (default: none).
    pub posture: Option<PostureConfig>,
    /// The head's pointing controller (a robot with a head chain).
    pub head: crate::head::HeadConfig,
    /// HQP solver settings.
    pub hqp: HqpSettings,
}

/// A posture level: pull the joints toward a nominal configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct PostureConfig {
    /// Nominal joint positions, in the chain's joint order, rad or m.
    pub q_nominal: Vec<f64>,
    /// Gain toward them, 1/s.
    pub gain: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            gains: AdmittanceGains::PAPER,
            cbf_gamma: 20.0,
            limit_margin: 1e-3,
            teleop_gain: 4.0,
            teleop_max_speed_m_s: 0.25,
            camera_frame: None,
            centering_gain: 2.0,
            teleop_pose: TeleopPoseConfig::default(),
            posture: None,
            head: crate::head::HeadConfig::default(),
            hqp: HqpSettings::default(),
        }
    }
}

impl ControllerConfig {
    /// Range checks of every field; the error names the key (`gains.k_d[1]`).
    /// [`ArmController::new`] checks the model-dependent rest (γ·Ts, frames).
    pub fn validate(&self) -> std::result::Result<(), ParamError> {
        let mut c = Checker::new();
        c.nested(
            "gains",
            self.gains.validate().map_err(ParamError::from_controller),
        );
        c.positive("cbf_gamma", self.cbf_gamma);
        if self.cbf_gamma * self.gains.ts_s > 1.0 {
            c.fail(
                "cbf_gamma",
                format!(
                    "γ·Ts = {} > 1 would let the barrier overshoot a joint limit",
                    self.cbf_gamma * self.gains.ts_s
                ),
            );
        }
        c.non_negative("limit_margin", self.limit_margin);
        c.positive("teleop_gain", self.teleop_gain);
        c.positive("teleop_max_speed_m_s", self.teleop_max_speed_m_s);
        c.non_negative("centering_gain", self.centering_gain);
        c.nested("teleop_pose", self.teleop_pose.validate());
        if let Some(p) = &self.posture {
            c.finite("posture.q_nominal", &p.q_nominal);
            c.positive("posture.gain", p.gain);
        }
        c.nested("head", self.head.validate());
        c.nested("hqp", self.hqp.validate());
        c.finish()
    }
}

/// What level 2 does this tick (one per supervisor mode).
#[derive(Debug, Clone, Copy)]
pub enum ModeCommand<'a> {
    /// Autonomous mode: admittance around a reference trajectory.
    Autonomous {
        /// Desired motion.
        reference: &'a Reference,
        /// External wrench applied to E (at E, in B).
        wrench: &'a Wrench,
    },
    /// Teleoperation: TCP position from the operator; if a camera is configured and a
    /// target is given, orientation keeps the target centred in the image (level 3).
    /// With `pose`, the operator's hand also commands the TCP orientation and the
    /// elbow the swivel ([`crate::teleop_pose`]).
    Teleoperation {
        /// Position reference.
        input: TeleopInput,
        /// Point to keep centred, in B.
        look_at: Option<Vector3<f64>>,
        /// Orientation and swivel references (default: none).
        pose: PoseCommand,
    },
    /// Hand-guiding: pure admittance to the human's wrench.
    HandGuiding {
        /// External wrench applied to E by the human (at E, in B).
        wrench: &'a Wrench,
    },
}

/// Result of one tick.
#[derive(Debug, Clone)]
pub struct TickOutput {
    /// Kinematics at the measured q.
    pub kinematics: Kinematics,
    /// The HQP solution; `solution.qdot` is the command.
    pub solution: HqpSolution,
}

/// The on-board controller of one arm chain.
pub struct ArmController {
    model: RobotModel,
    limits: JointLimitBox,
    admittance: AdmittanceTask,
    hand_guiding: HandGuidingTask,
    teleop: TeleopPositionTask,
    teleop_pose: TeleopTasks,
    centering: Option<CameraCenteringTask>,
    posture: Option<PostureTask>,
    hqp: HqpSolver,
    /// J q̇ of the last command: v(t − Ts) of the admittance law.
    v_prev: Twist,
}

impl ArmController {
    /// Builds the controller; every parameter is validated here.
    pub fn new(model: RobotModel, config: &ControllerConfig) -> Result<Self> {
        let limits = JointLimitBox::new(
            &model,
            config.cbf_gamma,
            config.gains.ts_s,
            config.limit_margin,
        )?;
        let centering = match &config.camera_frame {
            Some(frame) => Some(CameraCenteringTask::new(
                &model,
                frame,
                config.centering_gain,
                1.0,
            )?),
            None => None,
        };
        let posture = match &config.posture {
            Some(p) => Some(PostureTask::new(
                DVector::from_vec(p.q_nominal.clone()),
                p.gain,
                1.0,
            )?),
            None => None,
        };
        Ok(Self {
            admittance: AdmittanceTask::new(config.gains)?,
            hand_guiding: HandGuidingTask::new(config.gains)?,
            teleop: TeleopPositionTask::new(config.teleop_gain, config.teleop_max_speed_m_s, 1.0)?,
            teleop_pose: TeleopTasks::new(&model, &config.teleop_pose)?,
            hqp: HqpSolver::new(config.hqp.clone()),
            limits,
            centering,
            posture,
            model,
            v_prev: Twist::zeros(),
        })
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The orientation and swivel tasks of T.
    pub fn teleop_tasks(&self) -> &TeleopTasks {
        &self.teleop_pose
    }

    /// Forgets the previous end-effector velocity (after a reset or a mode change that
    /// should not inherit momentum).
    pub fn reset_velocity(&mut self, v: Twist) {
        self.v_prev = v;
    }

    /// One control tick at measured joint positions `q`.
    pub fn tick(&mut self, q: &DVector<f64>, command: ModeCommand<'_>) -> Result<TickOutput> {
        let kinematics = Kinematics::new(&self.model, q)?;
        self.tick_at(q, kinematics, command)
    }

    /// One control tick with the kinematics at `q` already computed (by the caller,
    /// for F/T compensation), so the tick does not compute them again.
    pub fn tick_at(
        &mut self,
        q: &DVector<f64>,
        kinematics: Kinematics,
        command: ModeCommand<'_>,
    ) -> Result<TickOutput> {
        let joint_box = self.limits.joint_box(q);
        let mut levels = Vec::with_capacity(3);
        match command {
            ModeCommand::Autonomous { reference, wrench } => {
                let input = AdmittanceInput {
                    reference,
                    wrench,
                    v_prev: &self.v_prev,
                };
                levels.push(Level::new(
                    "admittance",
                    self.admittance.update(&kinematics, input),
                ));
            }
            ModeCommand::Teleoperation {
                input,
                look_at,
                pose,
            } => {
                let centering = match (&self.centering, look_at) {
                    (Some(centering), Some(target)) => {
                        Some(centering.rows(&self.model, &kinematics, &target))
                    }
                    _ => None,
                };
                let position = self.teleop.update(&kinematics, input);
                levels.extend(self.teleop_pose.levels(
                    &self.model,
                    &kinematics,
                    position,
                    centering,
                    &pose,
                ));
            }
            ModeCommand::HandGuiding { wrench } => {
                let input = HandGuidingInput {
                    wrench,
                    v_prev: &self.v_prev,
                };
                levels.push(Level::new(
                    "hand guiding",
                    self.hand_guiding.update(&kinematics, input),
                ));
            }
        }
        if let Some(posture) = &self.posture {
            levels.push(Level::new("posture", posture.update(&kinematics, ())));
        }
        let solution = self.hqp.solve(&Stack { joint_box, levels })?;
        self.v_prev = Twist::from(kinematics.j_be() * &solution.qdot);
        Ok(TickOutput {
            kinematics,
            solution,
        })
    }
}
