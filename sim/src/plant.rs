//! The plant of one control tick: everything that is not the robot's on-board stack.
//!
//! [`Plant::sense`] hands the on-board side one [`Sensors`] value — encoders, the F/T
//! reading and its payload, the operator's IMU samples and button, the answer to the
//! last perception request, tool feedback — and [`Plant::act`] takes what the robot
//! does back: the operator reacts to the mode the robot announces, the perception model
//! answers the request (delivered with the next `sense`), gripper and scissors act on
//! the true peduncle, the joints move, and physics runs one tick.

use std::time::Instant;

use nalgebra::{DVector, Isometry3, Point3, UnitQuaternion, Vector3};
use vinebench_controller::messages::{
    BunchId, Detection, Mode, PerceptionAnswer, PerceptionRequest, Sensors, ToolCommand,
    ToolFeedback, WristRequest,
};

use crate::error::SimError;
use crate::operator::behaviour::{Announcement, Behaviour, OperatorConfig};
use crate::operator::goal::Look;
use crate::operator::{HandScript, Operator};
use crate::perception::{Perception, PerceptionSpec, WristEstimate};
use crate::sensors::camera::PinholeCamera;
use crate::spec::Scene;
use crate::world::{CutOutcome, GraspOutcome, Truth, VineyardWorld};

/// What the robot does to the world in one tick.
#[derive(Debug, Clone)]
pub struct Actuation<'a> {
    /// Joint-velocity command of the chain, held for the tick.
    pub qdot: &'a DVector<f64>,
    /// Joint-velocity command of the head chain (empty without one), held likewise.
    pub head_qdot: &'a DVector<f64>,
    /// Gripper or scissors command.
    pub tool: Option<ToolCommand>,
    /// A perception request, answered in the next [`Sensors`].
    pub perception: Option<PerceptionRequest>,
    /// The mode the robot announces (its text-to-speech, its lights): the operator
    /// reacts to it.
    pub mode: Mode,
    /// The bunch the robot works on (it names it when it asks for help).
    pub target: Option<BunchId>,
}

/// The simulated vineyard, the operator and the perception model.
pub struct Plant {
    world: VineyardWorld,
    person: Operator,
    behaviour: Behaviour,
    /// The person's true heading toward the robot (earth → B is Rz(−heading)).
    person_heading_rad: f64,
    /// The hand's true displacement at the last `sense`, earth frame.
    hand_offset_true: Vector3<f64>,
    perception: Perception,
    head: PinholeCamera,
    wrist: PinholeCamera,
    x_wb: Isometry3<f64>,
    answer: Option<PerceptionAnswer>,
    feedback: Option<ToolFeedback>,
    times: StageTimes,
}

/// Wall time of the plant's stages in the last tick, s: a profile of the simulator.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// [`Plant::sense`]: encoders, the operator's IMU samples.
    pub sensors_s: f64,
    /// The operator's reaction (their policy, hand and body).
    pub operator_s: f64,
    /// Answering a perception request (rendering and detection), when there is one.
    pub perception_s: f64,
    /// Gripper and scissors, actuation and the physics steps with F/T sampling.
    pub physics_s: f64,
    /// Physics steps the tick took (more while the robot is near something it can touch).
    pub physics_steps: usize,
}

impl Plant {
    /// Builds the world (validated), the operator and the perception model; every noise
    /// stream is seeded by `seed`.
    pub fn new(
        scene: &Scene,
        perception: &PerceptionSpec,
        operator: &OperatorConfig,
        seed: u64,
    ) -> Result<Self, SimError> {
        perception.validate()?;
        operator.validate()?;
        let world = VineyardWorld::new(scene, seed)?;
        let skill = &operator.skill;
        let person = Operator::new(operator.arm, scene.sensors.imu, HandScript::default(), seed)
            .with_body(operator.body, skill.tremor_rad, skill.tremor_hz, seed);
        Ok(Self {
            head: PinholeCamera::new(&scene.robot.cameras.head),
            wrist: PinholeCamera::new(&scene.robot.cameras.wrist),
            perception: Perception::new(perception.clone(), seed),
            behaviour: Behaviour::new(operator.clone(), seed),
            person_heading_rad: operator.true_heading_rad(),
            hand_offset_true: Vector3::zeros(),
            x_wb: scene.robot_pose.isometry(),
            answer: None,
            feedback: None,
            times: StageTimes::default(),
            person,
            world,
        })
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.world.time_s()
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        self.world.scene()
    }

    /// Pose of the robot base B in W.
    pub fn x_wb(&self) -> &Isometry3<f64> {
        &self.x_wb
    }

    /// Ground truth, for the judge and the recorder.
    pub fn truth(&self) -> Truth<'_> {
        self.world.truth()
    }

    /// What the robot's sensors report now.
    pub fn sense(&mut self) -> Sensors {
        let started = Instant::now();
        let t = self.world.time_s();
        let (q, qdot) = self.world.joint_state();
        let imu = self.person.sample(t, self.world.scene().tick_s());
        self.hand_offset_true = imu.hand_offset_true;
        self.times.sensors_s = started.elapsed().as_secs_f64();
        Sensors {
            time_s: t,
            q,
            qdot,
            head_q: self.world.head_state(),
            ft_s: self.world.ft_reading(),
            payload: self.world.tool_payload(),
            imu_upper: imu.upper,
            imu_fore: imu.fore,
            imu_hand: imu.hand,
            button: imu.button,
            perception: self.answer.take(),
            tool: self.feedback.take(),
        }
    }

    /// Ground truth: the operator's hand displacement from rest at the last `sense`, as
    /// the person means it for the robot (turned into B by their true heading), m.
    pub fn hand_offset_true_b(&self) -> Vector3<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -self.person_heading_rad)
            * self.hand_offset_true
    }

    /// Physics steps so far in which the robot's force limit overrode its command.
    pub fn force_limited_steps(&self) -> u64 {
        self.world.force_limited_steps()
    }

    /// Applies what the robot does and runs physics for one tick.
    pub fn act(&mut self, actuation: &Actuation) {
        let started = Instant::now();
        let t = self.world.time_s();
        let said = Announcement {
            mode: actuation.mode,
            target: actuation.target,
            answered: actuation.perception.is_some(),
        };
        let look = match (actuation.mode, actuation.target) {
            (Mode::Teleoperation, Some(bunch)) if self.behaviour.looks() => {
                let truth = self.world.truth();
                truth.sim_bunch(bunch.0).map(|b| Look {
                    camera: &self.wrist,
                    peduncle_w: self.perception.peduncle_points(&truth, bunch.0),
                    peduncle: b.peduncle,
                    x_wb: self.x_wb,
                    hand_offset_earth: self.person.hand_offset(t),
                    reach: self.person.reach(),
                    camera_w: truth.frame_pose(&self.wrist.spec.frame),
                    tcp_w: truth.tcp_pose(),
                })
            }
            _ => None,
        };
        self.behaviour
            .react(&said, t, &mut self.person, &mut self.world, look);
        let reacted = Instant::now();
        self.answer = actuation
            .perception
            .as_ref()
            .map(|request| self.perceive(request));
        let perceived = Instant::now();
        if let Some(command) = actuation.tool {
            self.feedback = self.use_tool(command);
        }
        self.world.set_command(actuation.qdot);
        self.world.set_head_command(actuation.head_qdot);
        self.times.physics_steps = self.world.step_tick();
        self.times.operator_s = (reacted - started).as_secs_f64();
        self.times.perception_s = (perceived - reacted).as_secs_f64();
        self.times.physics_s = perceived.elapsed().as_secs_f64();
    }

    /// Wall time of the last tick's stages.
    pub fn stage_times(&self) -> StageTimes {
        self.times
    }

    fn use_tool(&mut self, command: ToolCommand) -> Option<ToolFeedback> {
        match command {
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
        }
    }

    fn to_b(&self, p_w: &Vector3<f64>) -> Vector3<f64> {
        self.x_wb
            .inverse_transform_point(&Point3::from(*p_w))
            .coords
    }

    /// The perception module's answer, in B, from what the cameras really see.
    fn perceive(&mut self, request: &PerceptionRequest) -> PerceptionAnswer {
        let truth = self.world.truth();
        match request {
            PerceptionRequest::Head => {
                let found = self.perception.head_query(&truth, &self.head);
                PerceptionAnswer::Head(
                    found
                        .iter()
                        .map(|d| Detection {
                            bunch: BunchId(d.bunch),
                            position: self.to_b(&d.position_w),
                        })
                        .collect(),
                )
            }
            PerceptionRequest::Wrist(WristRequest {
                bunch,
                missed_b,
                missed_radius_m,
            }) => {
                let missed_w: Vec<_> = missed_b
                    .iter()
                    .map(|p| (self.x_wb * Point3::from(*p)).coords)
                    .collect();
                let estimate = self.perception.wrist_query_excluding(
                    &truth,
                    &self.wrist,
                    bunch.0,
                    &missed_w,
                    *missed_radius_m,
                );
                match estimate {
                    WristEstimate::Found {
                        cut_point_w,
                        visibility,
                        distance_m,
                        confidence,
                        ..
                    } => PerceptionAnswer::Wrist {
                        bunch: *bunch,
                        cut_point: Some(self.to_b(&cut_point_w)),
                        reason: format!(
                            "peduncle {:.0} % visible at {distance_m:.2} m, confidence {confidence:.2}",
                            visibility * 100.0
                        ),
                    },
                    WristEstimate::Failed { visibility, reason } => PerceptionAnswer::Wrist {
                        bunch: *bunch,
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
