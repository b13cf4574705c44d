//! The four regimes of the control tick on the 9-DoF right-arm chain, shared by the
//! tick bench (latency per regime) and `tests/tick_regimes.rs` (every tick solved by
//! the exact path, deterministic).
#![allow(dead_code)]

use std::time::{Duration, Instant};

use nalgebra::{DVector, Isometry3, Point3, Translation3, Vector3};
use vinebench_controller::head::{HeadController, HeadOutput};
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{ChainSpec, RobotModel};
use vinebench_controller::spatial::{Twist, Wrench};
use vinebench_controller::tasks::admittance::Reference;
use vinebench_controller::tasks::teleoperation::TeleopInput;
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand, TickOutput};

/// Control period, s.
pub const TS: f64 = 0.01;
/// The wrist camera the teleoperation regime centres with.
pub const WRIST_CAMERA: &str = "right_wrist_camera";

/// One way of driving the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Regime {
    /// Autonomous: an 8 cm min-jerk reach in 4 s, every joint inside its box.
    BoxFree,
    /// Autonomous: a 32 cm reach in 2.5 s, which drives the 0.07 m/s torso lift and
    /// other joints into their bounds on two thirds of the ticks.
    JointsAtBounds,
    /// Hand-guiding: a 40 N push turning around the vertical (and a 2 N·m twist).
    HandGuiding,
    /// Teleoperation along a 12 cm circle drifting 20 cm, with the wrist camera
    /// centring a point (level 3).
    TeleopCentring,
}

impl Regime {
    /// All of them, in the order the bench prints them.
    pub const ALL: [Regime; 4] = [
        Regime::BoxFree,
        Regime::JointsAtBounds,
        Regime::HandGuiding,
        Regime::TeleopCentring,
    ];

    /// For reports.
    pub fn name(self) -> &'static str {
        match self {
            Regime::BoxFree => "box free (8 cm reach in 4 s)",
            Regime::JointsAtBounds => "joints at bounds (32 cm reach in 2.5 s)",
            Regime::HandGuiding => "hand-guiding (40 N turning push)",
            Regime::TeleopCentring => "teleoperation + camera centring",
        }
    }

    /// Ticks in one run.
    pub fn ticks(self) -> usize {
        let duration_s = match self {
            Regime::BoxFree => 4.5,
            Regime::JointsAtBounds => 3.0,
            Regime::HandGuiding | Regime::TeleopCentring => 3.0,
        };
        (duration_s / TS) as usize + 1
    }
}

/// The robot model of the bench.
pub fn model() -> RobotModel {
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/robot/vinebench_dual_arm.urdf"
    );
    RobotModel::from_urdf_file(urdf, &ChainSpec::vinebench_right_arm()).expect("URDF")
}

/// The start posture.
pub fn start_pose() -> DVector<f64> {
    DVector::from_vec(vec![0.05, 0.0, 1.2, 0.3, 0.2, 1.0, 0.1, -0.6, 0.2])
}

/// The reference of a min-jerk reach by `reach` over `duration_s`, at tick k.
pub fn reach_reference(
    start: &Isometry3<f64>,
    reach: Vector3<f64>,
    duration_s: f64,
    k: usize,
) -> Reference {
    let tau = (k as f64 * TS / duration_s).clamp(0.0, 1.0);
    let s = tau.powi(3) * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let ds = 30.0 * tau * tau * (1.0 - tau).powi(2) / duration_s;
    let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (duration_s * duration_s);
    let mut twist = Twist::zeros();
    let mut accel = Twist::zeros();
    twist.fixed_rows_mut::<3>(0).copy_from(&(reach * ds));
    accel.fixed_rows_mut::<3>(0).copy_from(&(reach * dds));
    let pose = Isometry3::from_parts(
        Translation3::from(start.translation.vector + reach * s),
        start.rotation,
    );
    Reference { pose, twist, accel }
}

/// A controller for `regime` (the teleoperation one knows the wrist camera).
pub fn controller(model: &RobotModel, regime: Regime) -> ArmController {
    let config = ControllerConfig {
        camera_frame: (regime == Regime::TeleopCentring).then(|| WRIST_CAMERA.to_string()),
        ..ControllerConfig::default()
    };
    ArmController::new(model.clone(), &config).expect("controller")
}

/// Runs one closed loop of `regime` on a fresh controller (q integrates the command),
/// calling `each(tick, output, time the tick took)`.
pub fn run(model: &RobotModel, regime: Regime, mut each: impl FnMut(usize, &TickOutput, Duration)) {
    let mut ctl = controller(model, regime);
    let q0 = start_pose();
    let k0 = Kinematics::new(model, &q0).expect("kinematics");
    let x0 = *k0.x_be();
    let camera = model.frame(WRIST_CAMERA).expect("wrist camera");
    let look_at = k0
        .frame_pose(model, camera)
        .transform_point(&Point3::new(0.05, -0.03, 0.4))
        .coords;
    let mut q = q0;
    for k in 0..regime.ticks() {
        let t = k as f64 * TS;
        let (reference, wrench);
        let command = match regime {
            Regime::BoxFree | Regime::JointsAtBounds => {
                let (reach, duration_s) = if regime == Regime::BoxFree {
                    (Vector3::new(0.06, -0.02, 0.05), 4.0)
                } else {
                    (Vector3::new(0.25, -0.05, 0.20), 2.5)
                };
                reference = reach_reference(&x0, reach, duration_s, k);
                wrench = Wrench::zeros();
                ModeCommand::Autonomous {
                    reference: &reference,
                    wrench: &wrench,
                }
            }
            Regime::HandGuiding => {
                let angle = 2.0 * t;
                wrench = Wrench::new(40.0 * angle.cos(), 40.0 * angle.sin(), 15.0, 0.0, 0.0, 2.0);
                ModeCommand::HandGuiding { wrench: &wrench }
            }
            Regime::TeleopCentring => {
                let w = std::f64::consts::PI; // 0.5 Hz
                let drift = Vector3::new(0.2, 0.0, 0.1) * (t / 3.0);
                let circle = Vector3::new(0.0, (w * t).cos() - 1.0, (w * t).sin()) * 0.12;
                let velocity = Vector3::new(0.2, 0.0, 0.1) / 3.0
                    + Vector3::new(0.0, -(w * t).sin(), (w * t).cos()) * 0.12 * w;
                ModeCommand::Teleoperation {
                    input: TeleopInput {
                        position: x0.translation.vector + drift + circle,
                        velocity,
                    },
                    look_at: Some(look_at),
                    pose: Default::default(),
                }
            }
        };
        let started = Instant::now();
        let out = ctl.tick(&q, command).expect("tick");
        let took = started.elapsed();
        each(k, &out, took);
        q += &out.solution.qdot * TS;
    }
}

/// The head's chain (pan, tilt) from the torso to the head camera.
pub fn head_model() -> RobotModel {
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/robot/vinebench_dual_arm.urdf"
    );
    let spec = ChainSpec {
        base_link: "torso_yaw_link".into(),
        tip_link: "head_camera".into(),
        joints: vec!["head_pan_joint".into(), "head_tilt_joint".into()],
    };
    RobotModel::from_urdf_file(urdf, &spec).expect("URDF")
}

/// Ticks of one head run.
pub const HEAD_TICKS: usize = 400;

/// Runs the head's own HQP for 4 s on a fresh controller, the arm still at the start
/// posture: a gaze point ahead, then one behind the robot (beyond the pan range, so
/// the head ends held by its joint limit), each for 2 s; q integrates the command.
/// Calls `each(tick, output, time the tick took)`.
pub fn head_run(
    model: &RobotModel,
    head_model: &RobotModel,
    mut each: impl FnMut(usize, &HeadOutput, Duration),
) {
    let config = ControllerConfig::default();
    let mut head = HeadController::new(
        model,
        head_model.clone(),
        &config.head,
        config.cbf_gamma,
        TS,
        config.limit_margin,
    )
    .expect("head");
    let arm = Kinematics::new(model, &start_pose()).expect("kinematics");
    let mut q = DVector::zeros(head_model.dof());
    for k in 0..HEAD_TICKS {
        let gaze = if k < HEAD_TICKS / 2 {
            Vector3::new(1.2, -0.4, 0.6)
        } else {
            Vector3::new(-3.0, -0.2, 1.7)
        };
        let pose = head.pose(model, &arm, &q).expect("head pose");
        let started = Instant::now();
        let out = head.tick_at(&pose, Some(&gaze)).expect("head tick");
        let took = started.elapsed();
        each(k, &out, took);
        q += &out.qdot * TS;
    }
}
