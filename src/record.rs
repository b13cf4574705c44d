//! What a run produces tick by tick, and who watches it: the [`TickRecord`] of every
//! tick, the [`RunEnd`] at its end, and the [`Observer`]s the closed loop hands them
//! to (the judge's summary, the recorder, the CSV writer, the figures, progress).
//!
//! A leaf of the bench: it names only the on-board stack's and the plant's types, so
//! every module that reads a run (judge, recorder, outputs, campaign rows) depends on
//! it and not on the loop that produces the records.

use nalgebra::{DVector, Isometry3, Vector3};
use vinebench_controller::model::RobotModel;
use vinebench_controller::onboard::StageTimes as OnBoardStageTimes;
use vinebench_controller::spatial::{Twist, Wrench};
use vinebench_controller::supervisor::{BunchId, Event, Mode, Phase};
use vinebench_sim::plant::StageTimes as PlantStageTimes;
use vinebench_sim::world::Truth;

use crate::error::BenchError;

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

/// How a run ended, as the supervisor and the world left it: what the bunches'
/// outcomes are explained from ([`Summary::finish`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RunEnd {
    /// The scenario's duration, s.
    pub duration_s: f64,
    /// The supervisor's mode and phase at the end.
    pub mode: Mode,
    /// See `mode`.
    pub phase: Phase,
    /// The bunch it worked on at the end.
    pub target: Option<BunchId>,
    /// What it waited for at the end, in words.
    pub pending: Option<String>,
    /// Every bunch its head camera detected.
    pub known: Vec<BunchId>,
    /// Per bunch (world truth): still on its cane.
    pub attached: Vec<bool>,
    /// Per bunch (world truth): in the container.
    pub in_container: Vec<bool>,
}

/// What an observer sees of the loop besides the tick record: the world's truth and
/// the robot model, as they stand after the tick.
pub struct LoopView<'a> {
    /// Ground truth of the plant.
    pub truth: Truth<'a>,
    /// The robot model the on-board controller uses.
    pub model: &'a RobotModel,
    /// The control tick, s.
    pub tick_s: f64,
    /// Wall time of the plant's stages in the tick (a profile, not part of the run).
    pub plant_stages: PlantStageTimes,
    /// Wall time of the on-board stack's stages in the tick.
    pub onboard_stages: OnBoardStageTimes,
}

/// Watches a run: handed every tick's record in order, then how the run ended.
pub trait Observer {
    /// One tick, after the plant acted on it.
    fn tick(&mut self, run: &LoopView<'_>, record: &TickRecord) -> Result<(), BenchError>;

    /// The run is over (after its last tick).
    fn finish(&mut self, _run: &LoopView<'_>, _end: &RunEnd) -> Result<(), BenchError> {
        Ok(())
    }
}

/// A closure as an observer, called with every tick (a test's probe, a bench's clock).
pub struct EachTick<F>(F);

impl<F: FnMut(&LoopView<'_>, &TickRecord)> EachTick<F> {
    /// Calls `on_tick` with the loop's view and the record of every tick.
    pub fn new(on_tick: F) -> Self {
        Self(on_tick)
    }
}

impl<F: FnMut(&LoopView<'_>, &TickRecord)> Observer for EachTick<F> {
    fn tick(&mut self, run: &LoopView<'_>, record: &TickRecord) -> Result<(), BenchError> {
        (self.0)(run, record);
        Ok(())
    }
}
