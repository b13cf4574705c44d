//! The closed loop of one control tick, deterministic for a scenario and a seed:
//!
//! ```text
//! plant.sense() ─► Sensors ─► on-board step ─► Actuation ─► plant.act() (operator,
//!                                                      perception, tool, physics)
//! ```
//!
//! The on-board stack ([`OnBoard`]) is handed one [`Sensors`] value per tick and
//! nothing else. The tick record the judge and the recorder read adds ground truth
//! (the TCP in W) to the on-board telemetry.

use nalgebra::{DVector, Isometry3, Vector3};
use vinebench_controller::model::RobotModel;
use vinebench_controller::onboard::{Mounting, OnBoard};
use vinebench_controller::spatial::{Twist, Wrench};
use vinebench_controller::supervisor::{BunchId, Command, Event, Mode, Phase};
use vinebench_sim::operator::GRAVITY;
use vinebench_sim::plant::{Actuation, Plant};
use vinebench_sim::world::Truth;

use crate::error::BenchError;
use crate::judge::{RunEnd, Summary};
use crate::scenario::Scenario;

#[doc(no_inline)]
pub use vinebench_controller::onboard::Sensors;

/// What happened in one tick (the judge's and the recorder's input).
#[derive(Debug, Clone, PartialEq)]
pub struct TickRecord {
    /// Time at the start of the tick, s.
    pub time_s: f64,
    /// Mode after the supervisor.
    pub mode: Mode,
    /// Phase after the supervisor.
    pub phase: Phase,
    /// Encoder positions.
    pub q: DVector<f64>,
    /// Commanded joint velocities.
    pub qdot: DVector<f64>,
    /// TCP pose in W (the base pose composed with the encoders' FK).
    pub tcp_w: Isometry3<f64>,
    /// Commanded TCP twist J q̇ (B).
    pub tcp_twist: Twist,
    /// Measured TCP linear speed over the previous tick (from the TCP's motion in W),
    /// m/s.
    pub tcp_speed_measured_m_s: f64,
    /// Compensated external wrench at E (B).
    pub wrench: Wrench,
    /// Whether the robot's own force limit (`[robot] force_limit_n`) overrode the
    /// command in this tick, backing the tool off a push.
    pub force_limited: bool,
    /// Operator hand offset estimated on board (B), once calibrated.
    pub operator_offset: Option<Vector3<f64>>,
    /// Ground truth: the operator's hand displacement from rest, as the person means it
    /// for the robot (B).
    pub operator_offset_true: Vector3<f64>,
    /// Encoder positions of the head chain (empty without one).
    pub head_q: DVector<f64>,
    /// Where the head looks, W (none: it holds still).
    pub gaze_w: Option<Vector3<f64>>,
    /// Angle between the head camera's optical axis and the gaze point, rad.
    pub gaze_error_rad: Option<f64>,
    /// Supervisor events of this tick.
    pub events: Vec<Event>,
    /// Whether every HQP level solved.
    pub hqp_ok: bool,
    /// The bunch the supervisor works on.
    pub target: Option<BunchId>,
    /// Mass of what the gripper holds, identified on board from the F/T reading, kg.
    pub held_mass_identified_kg: Option<f64>,
    /// The autonomous reference pose x^d in W, when tracking one.
    pub reference_w: Option<Isometry3<f64>>,
    /// T with orientation teleoperation: angle between the commanded and the achieved
    /// TCP orientation, rad.
    pub orientation_error_rad: Option<f64>,
    /// T with swivel teleoperation: the commanded and the achieved swivel of the arm,
    /// rad.
    pub swivel_rad: Option<(f64, f64)>,
}

/// A scenario's plant and on-board stack, ready to run.
pub struct ClosedLoop {
    path: std::path::PathBuf,
    plant: Plant,
    onboard: OnBoard,
    duration_s: f64,
    judge: crate::judge::JudgeConfig,
    /// The TCP in W at the previous tick (measured speed).
    previous_tcp_w: Option<Vector3<f64>>,
}

impl ClosedLoop {
    /// Builds everything a run needs — URDF and meshes, chain and frames, the world
    /// (a bunch inside the robot…), controller, supervisor, estimator, perception and
    /// operator — so that a scenario this accepts starts. Errors name the file.
    pub fn new(scenario: &Scenario) -> Result<Self, BenchError> {
        let in_file = |e: &dyn std::fmt::Display| BenchError::scenario(&scenario.path, e);
        let scene = &scenario.scene;
        let (model, head_model) = scene.robot.models().map_err(|e| in_file(&e))?;
        let plant = Plant::new(
            scene,
            &scenario.perception,
            &scenario.operator,
            scenario.meta.seed,
        )
        .map_err(|e| in_file(&e))?;
        let gravity_b = plant.x_wb().rotation.inverse() * Vector3::new(0.0, 0.0, -GRAVITY);
        let mounting = Mounting {
            ft_sensor_frame: scene.robot.ft_sensor_frame.clone(),
            gravity_b,
        };
        let mut onboard = OnBoard::new(
            model,
            &scenario.controller,
            scenario.supervisor.clone(),
            &scenario.estimator,
            &mounting,
        )
        .map_err(|e| in_file(&e))?;
        if let Some(head) = head_model {
            let head = head.map_err(|e| in_file(&format!("robot.head: {e}")))?;
            onboard = onboard
                .with_head(head, &scenario.controller.head, &scenario.controller)
                .map_err(|e| in_file(&format!("robot.head: {e}")))?;
        }
        Ok(Self {
            path: scenario.path.clone(),
            plant,
            onboard,
            duration_s: scenario.meta.duration_s,
            judge: scenario.judge.clone(),
            previous_tcp_w: None,
        })
    }

    /// Ground truth (for the recorder and for checks).
    pub fn truth(&self) -> Truth<'_> {
        self.plant.truth()
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Wall time of the on-board stack's stages in the last tick.
    pub fn onboard_stage_times(&self) -> vinebench_controller::onboard::StageTimes {
        self.onboard.stage_times()
    }

    /// The robot model the on-board controller uses.
    pub fn model(&self) -> &RobotModel {
        self.onboard.model()
    }

    /// Whether the run is over (supervisor done or time up).
    pub fn finished(&self) -> bool {
        self.onboard.supervisor().phase() == Phase::Done || self.plant.time_s() >= self.duration_s
    }

    /// One control tick.
    pub fn step(&mut self) -> Result<TickRecord, BenchError> {
        let sensors = self.plant.sense();
        let out = self.onboard.step(&sensors).map_err(|e| BenchError::Run {
            path: self.path.clone(),
            time_s: sensors.time_s,
            message: e.to_string(),
        })?;
        let decision = out.decision;
        let force_limited_before = self.plant.force_limited_steps();
        self.plant.act(&Actuation {
            qdot: &out.qdot,
            head_qdot: &out.head_qdot,
            tool: decision.tool,
            perception: decision.perception,
            mode: decision.mode,
            target: out.target,
        });
        let x_wb = *self.plant.x_wb();
        let tcp_w = x_wb * out.x_be;
        let tick_s = self.plant.scene().tick_s();
        let tcp_speed_measured_m_s = self
            .previous_tcp_w
            .replace(tcp_w.translation.vector)
            .map_or(0.0, |p| (tcp_w.translation.vector - p).norm() / tick_s);
        Ok(TickRecord {
            force_limited: self.plant.force_limited_steps() > force_limited_before,
            time_s: sensors.time_s,
            mode: decision.mode,
            phase: decision.phase,
            q: sensors.q,
            qdot: out.qdot,
            tcp_w,
            tcp_twist: out.tcp_twist,
            tcp_speed_measured_m_s,
            wrench: out.wrench,
            operator_offset: out.operator_offset,
            operator_offset_true: self.plant.hand_offset_true_b(),
            head_q: sensors.head_q,
            gaze_w: decision
                .gaze
                .map(|g| (x_wb * nalgebra::Point3::from(g)).coords),
            gaze_error_rad: out.gaze_error_rad,
            events: decision.events,
            hqp_ok: out.hqp_ok,
            target: out.target,
            held_mass_identified_kg: out.held_payload.map(|p| p.mass_kg),
            reference_w: match &decision.command {
                Command::Track(reference) => Some(x_wb * reference.pose),
                _ => None,
            },
            orientation_error_rad: out
                .pose_command
                .orientation
                .map(|desired| out.x_be.rotation.angle_to(&desired)),
            swivel_rad: out.pose_command.swivel_rad.zip(out.robot_swivel_rad),
        })
    }

    /// How the run stands (at its end: how it ended), for the bunches' outcomes.
    pub fn end(&self) -> RunEnd {
        let supervisor = self.onboard.supervisor();
        let truth = self.truth();
        let bunches = 0..truth.bunch_count();
        RunEnd {
            duration_s: self.duration_s,
            mode: supervisor.mode(),
            phase: supervisor.phase(),
            target: supervisor.target_bunch(),
            pending: supervisor.pending(),
            known: supervisor.known_bunches(),
            attached: bunches
                .clone()
                .map(|i| truth.bunch(i).is_none_or(|b| b.attached()))
                .collect(),
            in_container: bunches.map(|i| truth.in_container(i)).collect(),
        }
    }

    /// Runs to the end, calling `on_tick` after every tick (progress).
    pub fn run(&mut self, mut on_tick: impl FnMut(&TickRecord)) -> Result<Summary, BenchError> {
        self.run_with(|_, r| on_tick(r))
    }

    /// Runs to the end, calling `on_tick` with the loop after every tick (recording).
    pub fn run_with(
        &mut self,
        mut on_tick: impl FnMut(&ClosedLoop, &TickRecord),
    ) -> Result<Summary, BenchError> {
        let start = std::time::Instant::now();
        let bunches = self.truth().bunch_count();
        let model = self.model();
        let mut summary =
            Summary::new("", bunches).with_joints(model.joint_names(), &model.coordinate_kinds());
        let limits = model.limits().to_vec();
        let tick_s = self.plant.scene().tick_s();
        while !self.finished() {
            let record = self.step()?;
            summary.add(&record, &limits, tick_s, &self.judge);
            on_tick(self, &record);
        }
        summary.finish(&self.end());
        summary.wall_time_s = start.elapsed().as_secs_f64();
        Ok(summary)
    }
}
