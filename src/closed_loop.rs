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

use nalgebra::Vector3;
use vinebench_controller::messages::Phase;
use vinebench_controller::model::RobotModel;
use vinebench_controller::onboard::{Mounting, OnBoard};
use vinebench_sim::operator::GRAVITY;
use vinebench_sim::plant::{Actuation, Plant};
use vinebench_sim::world::Truth;

use crate::error::BenchError;
use crate::judge::{Judging, Summary};
use crate::record::{LoopView, Observer, RunEnd};
use crate::scenario::Scenario;

pub use crate::record::TickRecord;

#[doc(no_inline)]
pub use vinebench_controller::onboard::Sensors;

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
        let (command, telemetry) = (out.command, out.telemetry);
        let force_limited_before = self.plant.force_limited_steps();
        self.plant.act(&Actuation {
            qdot: &command.qdot,
            head_qdot: &command.head_qdot,
            tool: command.tool,
            perception: command.perception,
            mode: telemetry.mode(),
            target: telemetry.target,
        });
        let x_wb = *self.plant.x_wb();
        let tcp_w = x_wb * telemetry.x_be;
        let tick_s = self.plant.scene().tick_s();
        let tcp_speed_measured_m_s = self
            .previous_tcp_w
            .replace(tcp_w.translation.vector)
            .map_or(0.0, |p| (tcp_w.translation.vector - p).norm() / tick_s);
        Ok(TickRecord {
            force_limited: self.plant.force_limited_steps() > force_limited_before,
            time_s: sensors.time_s,
            mode: telemetry.mode(),
            phase: telemetry.phase,
            q: sensors.q,
            qdot: command.qdot,
            tcp_w,
            tcp_twist: telemetry.tcp_twist,
            tcp_speed_measured_m_s,
            wrench: telemetry.wrench,
            operator_offset: telemetry.operator_offset,
            operator_offset_true: self.plant.hand_offset_true_b(),
            head_q: sensors.head_q,
            gaze_w: command
                .gaze_b
                .map(|g| (x_wb * nalgebra::Point3::from(g)).coords),
            gaze_error_rad: telemetry.gaze_error_rad,
            events: telemetry.events,
            hqp_ok: telemetry.hqp_ok,
            target: telemetry.target,
            held_mass_identified_kg: telemetry.held_payload.map(|p| p.mass_kg),
            reference_w: telemetry.reference_b.map(|pose| x_wb * pose),
            orientation_error_rad: telemetry
                .orientation_reference_b
                .map(|desired| telemetry.x_be.rotation.angle_to(&desired)),
            swivel_rad: telemetry
                .swivel_reference_rad
                .zip(telemetry.robot_swivel_rad),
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

    /// What observers see of the loop now.
    pub fn view(&self) -> LoopView<'_> {
        LoopView {
            truth: self.truth(),
            model: self.model(),
            tick_s: self.plant.scene().tick_s(),
        }
    }

    /// Runs to the end, handing every tick's record to each observer in turn, then
    /// how the run ended; returns that end. An observer's error stops the run.
    pub fn observe(&mut self, observers: &mut [&mut dyn Observer]) -> Result<RunEnd, BenchError> {
        while !self.finished() {
            let record = self.step()?;
            let view = self.view();
            for observer in observers.iter_mut() {
                observer.tick(&view, &record)?;
            }
        }
        let end = self.end();
        let view = self.view();
        for observer in observers.iter_mut() {
            observer.finish(&view, &end)?;
        }
        Ok(end)
    }

    /// Runs to the end, calling `on_tick` with the loop after every tick (recording);
    /// the judge watches the run and its summary is returned.
    pub fn run_with(
        &mut self,
        mut on_tick: impl FnMut(&ClosedLoop, &TickRecord),
    ) -> Result<Summary, BenchError> {
        let mut judging = Judging::new(&self.view(), self.judge.clone());
        while !self.finished() {
            let record = self.step()?;
            judging.tick(&self.view(), &record)?;
            on_tick(self, &record);
        }
        judging.finish(&self.view(), &self.end())?;
        Ok(judging.into_summary())
    }
}
