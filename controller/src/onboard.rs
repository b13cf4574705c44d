//! The on-board side of one control tick, behind one type boundary.
//!
//! [`OnBoard::step`] takes the tick's [`Sensors`] — what the robot's own sensors
//! report — and nothing else, and returns an [`OnBoardOutput`]: the
//! [`OnBoardCommand`] the robot acts on (joint velocities of the arm and the head, a
//! tool command, a perception request, the gaze point) and the [`OnBoardTelemetry`]
//! that tells about the tick (mode, phase, events, level 2's references, estimates).
//! Inside, in the paper's order:
//!
//! ```text
//! Sensors ─► FK at the encoders ─► F/T compensation (h at E, in B)
//!         ─► IMU arm estimator (eq. 13, operator offset)
//!         ─► supervisor (Fig. 2: mode, phase, references, requests)
//!         ─► ArmController (CBF box, level-2 task of the mode, HQP) ─► q̇
//! ```
//!
//! This crate does not depend on the plant, so the compiler keeps the boundary: ground
//! truth cannot reach the robot except through a [`Sensors`] field.

use std::time::Instant;

use nalgebra::{DVector, Isometry3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::ft::external_wrench_at_tcp;
use crate::head::{HeadConfig, HeadController, HeadOutput};
use crate::imu_arm::{AhrsGains, ArmEstimator, ArmGeometry};
use crate::kinematics::{Kinematics, Reach};
use crate::messages::{Mode, ReachShortfall, ToolFeedback};
pub use crate::messages::{OnBoardCommand, OnBoardOutput, OnBoardTelemetry, Sensors};
use crate::model::{FrameId, RobotModel};
use crate::operator_pose::OperatorPose;
use crate::params::{Checker, ParamError};
use crate::payload::{PayloadId, PayloadIdConfig};
use crate::spatial::{Twist, Wrench};
use crate::supervisor::{Command, Decision, Observation, Supervisor, SupervisorConfig, Workspace};
use crate::teleop_pose::{PoseCommand, PoseInputs, TeleopPose};
use crate::tick::{ArmController, ControllerConfig, ModeCommand, TickOutput};

/// The on-board IMU arm estimator's parameters (the scenario file's `[estimator]`):
/// what the robot assumes about the operator's arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// The operator's arm as the estimator models it (eq. 13) and the operator's heading
    /// relative to the robot base.
    pub arm: ArmGeometry,
    /// Gains of the attitude filters.
    pub ahrs: AhrsGains,
    /// Time after the start at which the arm is taken to hang straight down and t0 of
    /// eq. 13 is set, s (default 0.5: the filters have converged by then).
    pub calibration_s: f64,
    /// Identification of a held bunch's mass and centre of mass from the F/T reading.
    pub payload: PayloadIdConfig,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            // The operator faces the robot's working direction: earth north = B's +x.
            arm: ArmGeometry {
                heading_rad: std::f64::consts::FRAC_PI_2,
                ..ArmGeometry::default()
            },
            ahrs: AhrsGains::default(),
            calibration_s: 0.5,
            payload: PayloadIdConfig::default(),
        }
    }
}

impl EstimatorConfig {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> std::result::Result<(), ParamError> {
        let mut c = Checker::new();
        c.positive("arm.upper_arm_m", self.arm.upper_arm_m);
        c.positive("arm.forearm_m", self.arm.forearm_m);
        c.finite("arm.heading_rad", &[self.arm.heading_rad]);
        c.nested("ahrs", self.ahrs.validate());
        c.non_negative("calibration_s", self.calibration_s);
        c.positive("payload.window_s", self.payload.window_s);
        c.finish()
    }
}

/// How the robot is built and stands: what the on-board side knows without sensing.
#[derive(Debug, Clone, PartialEq)]
pub struct Mounting {
    /// The F/T sensor frame (a frame of the chain's URDF).
    pub ft_sensor_frame: String,
    /// Gravity in the robot base B, m/s² (from the base's attitude).
    pub gravity_b: Vector3<f64>,
}

/// The arm's workspace as the on-board model knows it: a pose is reachable when
/// inverse kinematics from the current joints or from the middle of the joint box,
/// inside the joint limits, reaches it within `tolerance` (position error in m plus
/// orientation error in rad); when it is not, the answer is the closer of the two
/// attempts and the joints at a limit there.
pub struct ArmWorkspace<'a> {
    model: &'a RobotModel,
    q: &'a DVector<f64>,
    tolerance: f64,
}

impl<'a> ArmWorkspace<'a> {
    /// The workspace of `model` seen from the joints `q`, with the supervisor's
    /// `reach_tolerance` (m + rad).
    pub fn new(model: &'a RobotModel, q: &'a DVector<f64>, tolerance: f64) -> Self {
        Self {
            model,
            q,
            tolerance,
        }
    }
}

impl Workspace for ArmWorkspace<'_> {
    fn check(&self, pose: &Isometry3<f64>) -> std::result::Result<(), ReachShortfall> {
        // From the joints now and from the middle of the joint box (0 for a joint
        // without limits): damped Newton steps clamped at the limits can stall from one
        // start. The second start only when the first falls short; if both do, the
        // closer one tells how far the arm got.
        let mut closest: Option<Reach> = None;
        for start in [self.q.clone(), self.model.mid_range()] {
            // Joints the encoders cannot give (not finite, wrong length) reach nothing.
            let Ok(reach) = crate::kinematics::reach(self.model, pose, &start, self.tolerance)
            else {
                continue;
            };
            if reach.residual() <= self.tolerance {
                return Ok(());
            }
            if closest
                .as_ref()
                .is_none_or(|c| reach.residual() < c.residual())
            {
                closest = Some(reach);
            }
        }
        Err(closest.map_or(
            ReachShortfall {
                position_error_m: f64::INFINITY,
                angle_error_rad: f64::INFINITY,
                at_limits: Vec::new(),
            },
            |c| c.shortfall(self.model),
        ))
    }
}

/// What a tick estimated besides the supervisor's decision (for its telemetry).
struct Estimates {
    x_be: Isometry3<f64>,
    wrench: Wrench,
    operator_offset: Option<Vector3<f64>>,
    pose_command: PoseCommand,
    robot_swivel_rad: Option<f64>,
}

/// The robot's on-board stack for one arm.
pub struct OnBoard {
    model: RobotModel,
    controller: ArmController,
    supervisor: Supervisor,
    estimator: ArmEstimator,
    arm_geometry: ArmGeometry,
    /// The hand IMU's filter and the operator's swivel.
    operator_pose: OperatorPose,
    /// The episode's orientation and swivel anchors.
    teleop_pose: TeleopPose,
    ft_frame: FrameId,
    gravity_b: Vector3<f64>,
    ts_s: f64,
    calibration_tick: u64,
    ticks: u64,
    reach_tolerance: f64,
    payload_id: PayloadId,
    payload_window_ticks: usize,
    /// Whether t0 was set for the current teleoperation episode.
    episode_anchored: bool,
    /// The head chain.
    head: Option<HeadController>,
    times: StageTimes,
}

/// Wall time of the last [`OnBoard::step`]'s stages, s: a profile of the stack, not
/// something the robot acts on.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Kinematics, F/T compensation, payload identification, the IMU arm estimator.
    pub estimation_s: f64,
    /// The supervisor (its workspace checks included).
    pub supervisor_s: f64,
    /// The arm controller: task assembly and the HQP.
    pub controller_s: f64,
}

impl OnBoard {
    /// Builds the stack; the controller's control period `controller.gains.ts_s` is the
    /// tick. Every parameter is checked here.
    pub fn new(
        model: RobotModel,
        controller: &ControllerConfig,
        supervisor: SupervisorConfig,
        estimator: &EstimatorConfig,
        mounting: &Mounting,
    ) -> Result<Self> {
        let ts_s = controller.gains.ts_s;
        let reach_tolerance = supervisor.reach_tolerance;
        let ft_frame = model.frame(&mounting.ft_sensor_frame)?;
        Ok(Self {
            controller: ArmController::new(model.clone(), controller)?,
            supervisor: Supervisor::new(supervisor),
            estimator: ArmEstimator::new(estimator.arm, estimator.ahrs)?,
            arm_geometry: estimator.arm,
            operator_pose: OperatorPose::new(estimator.ahrs),
            teleop_pose: TeleopPose::new(controller.teleop_pose.clone()),
            ft_frame,
            gravity_b: mounting.gravity_b,
            ts_s,
            calibration_tick: (estimator.calibration_s / ts_s).round() as u64,
            ticks: 0,
            reach_tolerance,
            payload_id: PayloadId::default(),
            episode_anchored: false,
            payload_window_ticks: (estimator.payload.window_s / ts_s).round().max(1.0) as usize,
            model,
            head: None,
            times: StageTimes::default(),
        })
    }

    /// The stack with a head: `head_model` is the head chain from its mount (a link of
    /// the arm chain or fixed to one) to the head camera's optical frame. It keeps its
    /// own joint-limit CBFs with the arm's `cbf_gamma` and `limit_margin`.
    pub fn with_head(
        mut self,
        head_model: RobotModel,
        config: &HeadConfig,
        controller: &ControllerConfig,
    ) -> Result<Self> {
        self.head = Some(HeadController::new(
            &self.model,
            head_model,
            config,
            controller.cbf_gamma,
            self.ts_s,
            controller.limit_margin,
        )?);
        Ok(self)
    }

    /// The head's controller, when the robot has a head chain.
    pub fn head(&self) -> Option<&HeadController> {
        self.head.as_ref()
    }

    /// Wall time of the last step's stages.
    pub fn stage_times(&self) -> StageTimes {
        self.times
    }

    /// The chain model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The supervisor (read-only: mode, phase, target).
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// One tick: sensors in, command out.
    pub fn step(&mut self, sensors: &Sensors) -> Result<OnBoardOutput> {
        let started = Instant::now();
        let kinematics = Kinematics::new(&self.model, &sensors.q)?;
        let x_be = *kinematics.x_be();
        let wrench = self.identify_and_compensate(&kinematics, sensors);
        let (operator_offset, operator_reanchored) = self.estimate_operator(sensors)?;
        let head_pose = match &self.head {
            Some(h) => Some(h.pose(&self.model, &kinematics, &sensors.head_q)?),
            None => None,
        };
        let head = self
            .head
            .as_ref()
            .zip(head_pose.as_ref())
            .map(|(h, p)| h.view(p));
        let observation = Observation {
            time_s: sensors.time_s,
            x_be,
            wrench,
            button: sensors.button,
            operator_offset: operator_offset.filter(|_| self.estimator.is_calibrated()),
            operator_reanchored,
            perception: sensors.perception.clone(),
            tool: sensors.tool,
            head,
        };
        let workspace = ArmWorkspace {
            model: &self.model,
            q: &sensors.q,
            tolerance: self.reach_tolerance,
        };
        let estimated = Instant::now();
        let decision = self.supervisor.step_in(&observation, &workspace);
        if decision.tool == Some(crate::messages::ToolCommand::OpenGripper) {
            self.payload_id.release();
        }
        let decided = Instant::now();
        let robot_swivel_rad = self
            .controller
            .teleop_tasks()
            .swivel()
            .and_then(|task| task.angle(&self.model, &kinematics));
        let pose_command = self.pose_command(
            decision.mode(),
            operator_reanchored,
            &x_be,
            robot_swivel_rad,
        );
        let head = match (self.head.as_mut(), &head_pose) {
            (Some(h), Some(pose)) => Some(h.tick_at(pose, decision.gaze.as_ref())?),
            _ => None,
        };
        let out = self.control(
            &sensors.q,
            kinematics,
            &decision.command,
            &wrench,
            pose_command,
        )?;
        self.ticks += 1;
        self.times = StageTimes {
            estimation_s: (estimated - started).as_secs_f64(),
            supervisor_s: (decided - estimated).as_secs_f64(),
            controller_s: decided.elapsed().as_secs_f64(),
        };
        let estimates = Estimates {
            x_be,
            wrench,
            operator_offset,
            pose_command,
            robot_swivel_rad,
        };
        Ok(self.output(decision, estimates, out, head))
    }

    /// The tick's output: what the robot acts on (the HQPs' joint velocities and the
    /// decision's requests) and what it tells (the decision's details, the estimates,
    /// whether every HQP solved).
    fn output(
        &self,
        decision: Decision,
        estimates: Estimates,
        arm: TickOutput,
        head: Option<HeadOutput>,
    ) -> OnBoardOutput {
        let (head_qdot, gaze_error_rad, head_ok) = match head {
            Some(h) => (h.qdot, h.gaze_error_rad, h.hqp_ok),
            None => (DVector::zeros(0), None, true),
        };
        let (reference_b, teleop_position_b) = match &decision.command {
            Command::Track(reference) => (Some(reference.pose), None),
            Command::Teleop { input, .. } => (None, Some(input.position)),
            Command::HandGuide => (None, None),
        };
        let telemetry = OnBoardTelemetry {
            phase: decision.phase,
            target: self.supervisor.target_bunch(),
            events: decision.events,
            reference_b,
            teleop_position_b,
            orientation_reference_b: estimates.pose_command.orientation,
            swivel_reference_rad: estimates.pose_command.swivel_rad,
            robot_swivel_rad: estimates.robot_swivel_rad,
            x_be: estimates.x_be,
            tcp_twist: Twist::from(arm.kinematics.j_be() * &arm.solution.qdot),
            wrench: estimates.wrench,
            operator_offset: estimates.operator_offset,
            held_payload: self.payload_id.payload(),
            gaze_error_rad,
            hqp_ok: arm.solution.ok() && head_ok,
        };
        let command = OnBoardCommand {
            qdot: arm.solution.qdot,
            head_qdot,
            tool: decision.tool,
            perception: decision.perception,
            gaze_b: decision.gaze,
        };
        OnBoardOutput { command, telemetry }
    }

    /// The orientation and swivel references in T (none in A and G, or when
    /// `controller.teleop_pose` is off).
    fn pose_command(
        &mut self,
        mode: Mode,
        reanchored: bool,
        x_be: &Isometry3<f64>,
        robot_swivel_rad: Option<f64>,
    ) -> PoseCommand {
        if mode != Mode::Teleoperation {
            self.teleop_pose.end_episode();
            return PoseCommand::default();
        }
        let min_bend_rad = self.teleop_pose.config().swivel_min_bend_rad;
        let inputs = PoseInputs {
            anchored_now: reanchored,
            tcp_rotation: x_be.rotation,
            hand_turn_b: self.operator_pose.hand_turn_base(&self.arm_geometry),
            operator_swivel_rad: self.operator_pose.swivel_rad(
                &self.estimator,
                &self.arm_geometry,
                min_bend_rad,
            ),
            robot_swivel_rad,
        };
        self.teleop_pose.command(&inputs)
    }

    /// The hand IMU's filter and the operator's swivel (read-only).
    pub fn operator_pose(&self) -> &OperatorPose {
        &self.operator_pose
    }

    /// Identifies what the gripper holds once the scissors have cut, then compensates
    /// the F/T reading for the tool and that payload and moves it to the TCP, in B.
    fn identify_and_compensate(&mut self, kinematics: &Kinematics, sensors: &Sensors) -> Wrench {
        let x_bs = kinematics.frame_pose(&self.model, self.ft_frame);
        if sensors.tool == Some(ToolFeedback::Scissors(true)) {
            self.payload_id.start();
        }
        let gravity_s = x_bs.rotation.inverse() * self.gravity_b;
        self.payload_id.add(
            &sensors.ft_s,
            &sensors.payload,
            &gravity_s,
            self.payload_window_ticks,
        );
        let payload = match self.payload_id.payload() {
            Some(held) => sensors.payload.with(&held),
            None => sensors.payload,
        };
        external_wrench_at_tcp(
            &sensors.ft_s,
            &x_bs,
            kinematics.x_be(),
            &payload,
            &self.gravity_b,
        )
    }

    /// Runs the IMU arm estimator and the hand's filter. t0 of eq. 13 is set at the calibration tick and
    /// again at the first tick of each teleoperation episode (the operator starts it
    /// from the reference pose, as in the paper): the attitude filters' drift since the
    /// last t0 does not reach the tool. Returns the offset and whether t0 was set now.
    fn estimate_operator(&mut self, sensors: &Sensors) -> Result<(Option<Vector3<f64>>, bool)> {
        self.estimator
            .update(&sensors.imu_upper, &sensors.imu_fore, self.ts_s)?;
        self.operator_pose.update(&sensors.imu_hand, self.ts_s)?;
        let in_teleoperation = self.supervisor.mode() == Mode::Teleoperation;
        let new_episode = in_teleoperation && !self.episode_anchored;
        self.episode_anchored = in_teleoperation;
        let reanchored =
            (self.ticks == self.calibration_tick || new_episode) && self.estimator.calibrate();
        if reanchored {
            self.operator_pose.calibrate(&self.estimator);
        }
        Ok((self.estimator.offset_base(), reanchored))
    }

    /// Level 2 for the supervisor's command, under the joint-limit box.
    fn control(
        &mut self,
        q: &DVector<f64>,
        kinematics: Kinematics,
        command: &Command,
        wrench: &Wrench,
        pose: PoseCommand,
    ) -> Result<TickOutput> {
        let mode = match command {
            Command::Track(reference) => ModeCommand::Autonomous { reference, wrench },
            Command::Teleop { input, look_at } => ModeCommand::Teleoperation {
                input: *input,
                look_at: *look_at,
                pose,
            },
            Command::HandGuide => ModeCommand::HandGuiding { wrench },
        };
        self.controller.tick_at(q, kinematics, mode)
    }
}
