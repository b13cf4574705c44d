//! The closed loop of one control tick (DESIGN.md §2), deterministic for a scenario and
//! a seed:
//!
//! ```text
//! sense (encoders, F/T) → operator IMUs → arm estimator → supervisor → perception →
//! HQP controller → actuate → physics (10 steps) → record
//! ```
//!
//! The on-board side (supervisor, controller, IMU estimator, F/T compensation) sees only
//! what the robot would: encoders, the F/T reading, IMU samples and the button, and
//! perception answers. Everything else — where the bunches really are, whether the jaws
//! closed on a peduncle — is the world's.

use nalgebra::{DVector, Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use vinebench_controller::ft::external_wrench_at_tcp;
use vinebench_controller::imu_arm::{AhrsGains, ArmEstimator, ArmGeometry};
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::RobotModel;
use vinebench_controller::spatial::{Twist, Wrench};
use vinebench_controller::supervisor::{
    Command, Detection, Event, Mode, Observation, PerceptionAnswer, PerceptionRequest, Phase,
    Supervisor, SupervisorConfig, ToolCommand, ToolFeedback,
};
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand};

use crate::error::SimError;
use crate::operator::arm::HumanArm;
use crate::operator::hand::Hand;
use crate::operator::{HandKeyframe, HandScript, Operator};
use crate::perception::{Perception, PerceptionSpec, WristEstimate};
use crate::scene::Scene;
use crate::sensors::camera::PinholeCamera;
use crate::world::{CutOutcome, GraspOutcome, VineyardWorld};

/// One move of the operator in teleoperation: after `wait_s`, move the hand by `move_m`
/// (earth frame: x east, y north = toward the robot's front, z up) over `over_s`, then
/// press the button if `press`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeleopMove {
    /// Pause before moving, s.
    #[serde(default)]
    pub wait_s: f64,
    /// Hand displacement, m.
    pub move_m: [f64; 3],
    /// Duration of the move, s.
    pub over_s: f64,
    /// Press the button at the end.
    #[serde(default = "yes")]
    pub press: bool,
}

fn yes() -> bool {
    true
}

/// How the synthetic operator reacts to the robot's requests.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorScript {
    /// Moves done one after the other while the robot asks for teleoperation; the rest
    /// of the list waits for its next request.
    pub teleop: Vec<TeleopMove>,
    /// In hand-guiding: take the tool to the true cut point, hold it there for
    /// `guide_hold_s`, let go. `None`: the operator never comes.
    pub guide_hold_s: Option<f64>,
}

/// Everything one run needs.
#[derive(Debug, Clone)]
pub struct LoopConfig {
    /// The vineyard.
    pub scene: Scene,
    /// On-board controller parameters.
    pub controller: ControllerConfig,
    /// Supervisor parameters.
    pub supervisor: SupervisorConfig,
    /// Perception model.
    pub perception: PerceptionSpec,
    /// The operator's behaviour.
    pub operator: OperatorScript,
    /// Longest run, s.
    pub duration_s: f64,
    /// Seed of every noise stream.
    pub seed: u64,
}

/// What happened in one tick (the recorder's input).
#[derive(Debug, Clone, PartialEq)]
pub struct TickRecord {
    /// Time at the start of the tick, s.
    pub time_s: f64,
    /// Mode and phase after the supervisor.
    pub mode: Mode,
    /// See `mode`.
    pub phase: Phase,
    /// Encoder positions.
    pub q: DVector<f64>,
    /// Commanded joint velocities.
    pub qdot: DVector<f64>,
    /// TCP pose in W (world truth).
    pub tcp_w: Isometry3<f64>,
    /// Commanded TCP twist J q̇ (B).
    pub tcp_twist: Twist,
    /// Compensated external wrench at E (B).
    pub wrench: Wrench,
    /// Operator hand offset estimated on board (B), if calibrated.
    pub operator_offset: Option<Vector3<f64>>,
    /// Supervisor events of this tick.
    pub events: Vec<Event>,
    /// Whether every HQP level solved.
    pub hqp_ok: bool,
    /// The bunch the supervisor works on.
    pub target: Option<usize>,
    /// The autonomous reference pose x^d in W, when tracking one.
    pub reference_w: Option<Isometry3<f64>>,
}

/// The closed loop.
pub struct ClosedLoop {
    config: LoopConfig,
    world: VineyardWorld,
    model: RobotModel,
    controller: ArmController,
    supervisor: Supervisor,
    perception: Perception,
    head: PinholeCamera,
    wrist: PinholeCamera,
    operator: Operator,
    estimator: ArmEstimator,
    x_wb: Isometry3<f64>,
    answer: Option<PerceptionAnswer>,
    feedback: Option<ToolFeedback>,
    last_mode: Mode,
    teleop_next: usize,
    teleop_busy_until: f64,
    guide_reached_s: Option<f64>,
    ticks: u64,
}

impl ClosedLoop {
    /// Builds the world and the on-board stack.
    pub fn new(config: LoopConfig) -> Result<Self, SimError> {
        let world = VineyardWorld::new(&config.scene, config.seed)?;
        let model =
            RobotModel::from_urdf_file(&config.scene.robot.urdf, &config.scene.robot.chain)?;
        let controller = ArmController::new(model.clone(), &config.controller)?;
        let mut supervisor_config = config.supervisor.clone();
        let x_wb = config.scene.robot_pose.isometry();
        // Drop the bunch 55 cm above the container's floor (B), tool as for harvesting.
        let k = &config.scene.container;
        let drop_w = Vector3::from(k.floor_center_m) + Vector3::new(0.0, 0.0, 0.55);
        let drop_b = x_wb.inverse_transform_point(&Point3::from(drop_w)).coords;
        supervisor_config.drop_pose =
            Isometry3::from_parts(drop_b.into(), supervisor_config.harvest_orientation);
        let arm = HumanArm {
            upper_arm_m: 0.28,
            forearm_m: 0.23,
        };
        let operator = Operator::new(
            arm,
            config.scene.sensors.imu,
            HandScript::default(),
            config.seed,
        );
        // The operator faces the robot's working direction: earth north = B's +x.
        let geometry = ArmGeometry {
            heading_rad: std::f64::consts::FRAC_PI_2,
            ..ArmGeometry::default()
        };
        let estimator = ArmEstimator::new(geometry, AhrsGains::default())?;
        Ok(Self {
            head: PinholeCamera::new(&config.scene.cameras.head),
            wrist: PinholeCamera::new(&config.scene.cameras.wrist),
            perception: Perception::new(config.perception.clone(), config.seed),
            supervisor: Supervisor::new(supervisor_config),
            world,
            model,
            controller,
            operator,
            estimator,
            x_wb,
            answer: None,
            feedback: None,
            last_mode: Mode::Autonomous,
            teleop_next: 0,
            teleop_busy_until: 0.0,
            guide_reached_s: None,
            ticks: 0,
            config,
        })
    }

    /// The world (for the recorder and for checks).
    pub fn world(&self) -> &VineyardWorld {
        &self.world
    }

    /// The robot model the controller uses.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Runs to the end, calling `on_tick` after every tick (progress).
    pub fn run(
        &mut self,
        mut on_tick: impl FnMut(&TickRecord),
    ) -> Result<crate::summary::Summary, SimError> {
        self.run_with(|_, r| on_tick(r))
    }

    /// Runs to the end, calling `on_tick` with the loop after every tick (recording).
    pub fn run_with(
        &mut self,
        mut on_tick: impl FnMut(&ClosedLoop, &TickRecord),
    ) -> Result<crate::summary::Summary, SimError> {
        let start = std::time::Instant::now();
        let mut summary = crate::summary::Summary::new("", self.world.bunches.len());
        let limits = self.model.limits().to_vec();
        let tick_s = self.config.scene.tick_s();
        while !self.finished() {
            let record = self.step()?;
            summary.add(&record, &limits, tick_s);
            on_tick(self, &record);
        }
        summary.in_container = (0..self.world.bunches.len())
            .filter(|&i| self.world.in_container(i))
            .count();
        summary.wall_time_s = start.elapsed().as_secs_f64();
        Ok(summary)
    }

    /// Whether the run is over (supervisor done or time up).
    pub fn finished(&self) -> bool {
        self.supervisor.phase() == Phase::Done || self.world.time_s() >= self.config.duration_s
    }

    fn to_b(&self, p_w: &Vector3<f64>) -> Vector3<f64> {
        self.x_wb
            .inverse_transform_point(&Point3::from(*p_w))
            .coords
    }

    /// One control tick.
    pub fn step(&mut self) -> Result<TickRecord, SimError> {
        let ts = self.config.scene.tick_s();
        let t = self.world.time_s();
        // Sense.
        let (q, _) = self.world.joint_state();
        let kin = Kinematics::new(&self.model, &q)?;
        let x_be = *kin.x_be();
        let x_bs = kin.frame_pose(
            &self.model,
            self.model.frame(&self.config.scene.robot.ft_sensor_frame)?,
        );
        let gravity_b = self.x_wb.rotation.inverse() * Vector3::new(0.0, 0.0, -9.81);
        let wrench = external_wrench_at_tcp(
            &self.world.ft_reading(),
            &x_bs,
            &x_be,
            &self.world.payload(),
            &gravity_b,
        );
        // Operator.
        let sample = self.operator.sample(t, ts);
        self.estimator.update(&sample.upper, &sample.fore, ts)?;
        if self.ticks == 50 {
            self.estimator.calibrate();
        }
        let operator_offset = self.estimator.offset_base();
        // Supervisor.
        let obs = Observation {
            time_s: t,
            x_be,
            wrench,
            button: sample.button,
            operator_offset: operator_offset.filter(|_| self.estimator.is_calibrated()),
            perception: self.answer.take(),
            tool: self.feedback.take(),
        };
        let decision = self.supervisor.step(&obs);
        if decision.mode != self.last_mode {
            self.on_mode_change(decision.mode);
            self.last_mode = decision.mode;
        }
        self.drive_operator(decision.mode, t);
        self.drive_hand(decision.mode, t);
        // Perception and tool, answered next tick.
        self.answer = decision.perception.map(|request| self.perceive(request));
        if let Some(cmd) = decision.tool {
            self.feedback = match cmd {
                ToolCommand::CloseGripper => Some(ToolFeedback::Gripper(matches!(
                    self.world.close_gripper(),
                    GraspOutcome::Grasped(_)
                ))),
                ToolCommand::CloseScissors => Some(ToolFeedback::Scissors(matches!(
                    self.world.close_scissors(),
                    CutOutcome::Cut(_)
                ))),
                ToolCommand::OpenGripper => {
                    self.world.open_gripper();
                    None
                }
            };
        }
        // Control.
        let out = match &decision.command {
            Command::Track(reference) => self.controller.tick(
                &q,
                ModeCommand::Autonomous {
                    reference,
                    wrench: &wrench,
                },
            ),
            Command::Teleop { input, look_at } => self.controller.tick(
                &q,
                ModeCommand::Teleoperation {
                    input: *input,
                    look_at: *look_at,
                },
            ),
            Command::HandGuide => self
                .controller
                .tick(&q, ModeCommand::HandGuiding { wrench: &wrench }),
        }?;
        self.world.set_command(&out.solution.qdot);
        let tcp_twist = out.kinematics.j_be() * &out.solution.qdot;
        self.world.step_tick();
        self.ticks += 1;
        Ok(TickRecord {
            time_s: t,
            mode: decision.mode,
            phase: decision.phase,
            q,
            hqp_ok: out.solution.ok(),
            qdot: out.solution.qdot,
            tcp_w: self.x_wb * x_be,
            tcp_twist,
            wrench,
            operator_offset,
            events: decision.events,
            target: self.supervisor.target_bunch(),
            reference_w: match &decision.command {
                Command::Track(reference) => Some(self.x_wb * reference.pose),
                _ => None,
            },
        })
    }

    fn on_mode_change(&mut self, mode: Mode) {
        if mode == Mode::HandGuiding {
            self.guide_reached_s = None;
        }
    }

    /// In teleoperation the scripted operator does its next move whenever the previous
    /// one is over, as long as the robot still asks; the rest of the list waits for the
    /// next request.
    fn drive_operator(&mut self, mode: Mode, t: f64) {
        if mode != Mode::Teleoperation || t < self.teleop_busy_until {
            return;
        }
        let Some(m) = self.config.operator.teleop.get(self.teleop_next).cloned() else {
            return;
        };
        self.teleop_next += 1;
        let mut at = t + m.wait_s.max(0.0);
        let offset = self.operator.hand_offset(t);
        let script = self.operator.script_mut();
        script.keyframes.push(HandKeyframe {
            t_s: at + 1e-3,
            offset_m: offset.into(),
        });
        at += m.over_s.max(0.01);
        script.keyframes.push(HandKeyframe {
            t_s: at,
            offset_m: (offset + Vector3::from(m.move_m)).into(),
        });
        if m.press {
            at += 0.1;
            script.button_presses_s.push(at);
        }
        // Give the robot a moment to answer before the next move.
        self.teleop_busy_until = at + 0.5;
    }

    /// In hand-guiding the scripted operator takes the tool to the true cut point, holds
    /// it there, then lets go.
    fn drive_hand(&mut self, mode: Mode, t: f64) {
        let Some(hold_s) = self.config.operator.guide_hold_s else {
            return;
        };
        if mode != Mode::HandGuiding {
            self.world.set_hand(None);
            return;
        }
        let target = self
            .world
            .bunches
            .iter()
            .find(|b| b.attached())
            .map(|b| b.cut_point_w(&self.world.physics));
        let (Some(target), Some(tcp)) = (target, self.world.tcp_pose()) else {
            return;
        };
        let there = (tcp.translation.vector - target).norm() < 0.004;
        match self.guide_reached_s {
            Some(since) if t - since >= hold_s => self.world.set_hand(None),
            None if there => self.guide_reached_s = Some(t),
            None if self.world.hand().is_none() => self.world.set_hand(Some(Hand::new(target))),
            _ => {}
        }
    }

    fn perceive(&mut self, request: PerceptionRequest) -> PerceptionAnswer {
        match request {
            PerceptionRequest::Head => {
                let found = self.perception.head_query(&self.world, &self.head);
                PerceptionAnswer::Head(
                    found
                        .iter()
                        .map(|d| Detection {
                            bunch: d.bunch,
                            position: self.to_b(&d.position_w),
                        })
                        .collect(),
                )
            }
            PerceptionRequest::Wrist(bunch) => {
                match self.perception.wrist_query(&self.world, &self.wrist, bunch) {
                    WristEstimate::Found {
                        cut_point_w,
                        visibility,
                        distance_m,
                    } => PerceptionAnswer::Wrist {
                        bunch,
                        cut_point: Some(self.to_b(&cut_point_w)),
                        reason: format!(
                            "peduncle {:.0} % visible at {distance_m:.2} m",
                            visibility * 100.0
                        ),
                    },
                    WristEstimate::Failed { visibility, reason } => PerceptionAnswer::Wrist {
                        bunch,
                        cut_point: None,
                        reason: format!(
                            "peduncle {:.0} % visible ({reason:?})",
                            visibility * 100.0
                        ),
                    },
                }
            }
        }
    }
}
