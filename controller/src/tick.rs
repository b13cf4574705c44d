//! The paper's control tick: kinematics → level 1 (joint-limit CBFs) → level 2 (one
//! mode's task) → optional posture level → HQP solve → q̇ command.

use nalgebra::{DVector, Vector3};

use crate::error::Result;
use crate::hqp::solver::{HqpSettings, HqpSolution, HqpSolver};
use crate::hqp::{Level, Stack};
use crate::kinematics::Kinematics;
use crate::model::RobotModel;
use crate::spatial::{Twist, Wrench};
use crate::tasks::admittance::{
    AdmittanceGains, AdmittanceInput, AdmittanceTask, HandGuidingInput, HandGuidingTask, Reference,
};
use crate::tasks::camera_centering::CameraCenteringTask;
use crate::tasks::joint_limits::JointLimitBox;
use crate::tasks::posture::PostureTask;
use crate::tasks::teleoperation::{TeleopInput, TeleopPositionTask};
use crate::tasks::Task;

/// Parameters of [`ArmController`]. Defaults are the paper's values where it gives them.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// Admittance gains and Ts (paper sec. V).
    pub gains: AdmittanceGains,
    /// CBF class-K gain γ, 1/s (γ·Ts ≤ 1).
    pub cbf_gamma: f64,
    /// Margin inside each position limit, rad or m.
    pub limit_margin: f64,
    /// Teleoperation: position gain (1/s) and TCP speed cap (m/s).
    pub teleop_gain: f64,
    /// See `teleop_gain`.
    pub teleop_max_speed: f64,
    /// Wrist camera frame for image centring during teleoperation (None: not used).
    pub camera_frame: Option<String>,
    /// Camera centring gain, 1/s.
    pub centering_gain: f64,
    /// Posture level under everything else (None: no posture level).
    pub posture: Option<(DVector<f64>, f64)>,
    /// HQP settings.
    pub hqp: HqpSettings,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            gains: AdmittanceGains::PAPER,
            cbf_gamma: 20.0,
            limit_margin: 1e-3,
            teleop_gain: 4.0,
            teleop_max_speed: 0.25,
            camera_frame: None,
            centering_gain: 2.0,
            posture: None,
            hqp: HqpSettings::default(),
        }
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
    Teleoperation {
        /// Position reference.
        input: TeleopInput,
        /// Point to keep centred, in B.
        look_at: Option<Vector3<f64>>,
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
            Some((nominal, gain)) => Some(PostureTask::new(nominal.clone(), *gain, 1.0)?),
            None => None,
        };
        Ok(Self {
            admittance: AdmittanceTask::new(config.gains)?,
            hand_guiding: HandGuidingTask::new(config.gains)?,
            teleop: TeleopPositionTask::new(config.teleop_gain, config.teleop_max_speed, 1.0)?,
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

    /// Forgets the previous end-effector velocity (after a reset or a mode change that
    /// should not inherit momentum).
    pub fn reset_velocity(&mut self, v: Twist) {
        self.v_prev = v;
    }

    /// One control tick at measured joint positions `q`.
    pub fn tick(&mut self, q: &DVector<f64>, command: ModeCommand<'_>) -> Result<TickOutput> {
        let kinematics = Kinematics::new(&self.model, q)?;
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
            ModeCommand::Teleoperation { input, look_at } => {
                levels.push(Level::new(
                    "teleoperation",
                    self.teleop.update(&kinematics, input),
                ));
                if let (Some(centering), Some(target)) = (&self.centering, look_at) {
                    levels.push(Level::new(
                        "camera centering",
                        centering.rows(&self.model, &kinematics, &target),
                    ));
                }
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
        self.v_prev = kinematics.j_be() * &solution.qdot;
        Ok(TickOutput {
            kinematics,
            solution,
        })
    }
}
