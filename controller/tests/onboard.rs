//! The on-board tick behind its boundary: from `Sensors` alone it compensates the F/T
//! reading, asks the head camera first, keeps the command inside the joint box, sets
//! t0 of the arm estimator at `calibration_s` (no operator offset before), and acts on
//! a perception answer only when it arrives.

mod common;

use common::{ready_pose, right_arm};
use nalgebra::{DVector, Vector3};
use vinebench_controller::ft::Payload;
use vinebench_controller::imu_arm::ImuSample;
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::onboard::{EstimatorConfig, Mounting, OnBoard, Sensors};
use vinebench_controller::spatial::Wrench;
use vinebench_controller::supervisor::{
    BunchId, Detection, Mode, PerceptionAnswer, PerceptionRequest, Phase, SupervisorConfig,
};
use vinebench_controller::tick::ControllerConfig;

const G: f64 = 9.81;

/// An IMU lying still, level, facing north: gravity up, field north and down.
fn still_imu() -> ImuSample {
    ImuSample {
        gyro: Vector3::zeros(),
        accel: Vector3::new(0.0, 0.0, G),
        mag: Vector3::new(0.0, 24.9, -39.9),
    }
}

/// What a still robot's sensors read at `time_s`: a tool of 1 kg hanging 5 cm below
/// the sensor, weighed by it.
fn sensors(
    model: &vinebench_controller::model::RobotModel,
    q: &DVector<f64>,
    time_s: f64,
) -> Sensors {
    let kin = Kinematics::new(model, q).unwrap();
    let x_bs = kin.frame_pose(model, model.frame("right_ft_sensor").unwrap());
    let payload = Payload {
        mass_kg: 1.0,
        com_s: Vector3::new(0.0, 0.0, 0.05),
    };
    // The tool's weight, as the sensor sees it (force and moment about S, in S).
    let f_s = x_bs.rotation.inverse() * Vector3::new(0.0, 0.0, -G * payload.mass_kg);
    let t_s = payload.com_s.cross(&f_s);
    Sensors {
        time_s,
        q: q.clone(),
        qdot: DVector::zeros(q.len()),
        head_q: DVector::zeros(0),
        ft_s: Wrench::from_parts(&f_s, &t_s),
        payload,
        imu_upper: still_imu(),
        imu_fore: still_imu(),
        imu_hand: still_imu(),
        button: false,
        perception: None,
        tool: None,
    }
}

fn onboard() -> OnBoard {
    let model = right_arm();
    let controller = ControllerConfig::default();
    let mounting = Mounting {
        ft_sensor_frame: "right_ft_sensor".into(),
        gravity_b: Vector3::new(0.0, 0.0, -G),
    };
    OnBoard::new(
        model,
        &controller,
        SupervisorConfig::default(),
        &EstimatorConfig::default(),
        &mounting,
    )
    .unwrap()
}

#[test]
fn the_onboard_tick_works_from_its_sensors_alone() {
    let mut robot = onboard();
    let model = robot.model().clone();
    let q = ready_pose();
    let calibration_tick = 50; // EstimatorConfig::default().calibration_s / Ts
    for tick in 0..60u32 {
        let out = robot
            .step(&sensors(&model, &q, tick as f64 * 0.01))
            .unwrap();
        // The tool's own weight is compensated away.
        assert!(
            out.telemetry.wrench.norm() < 1e-9,
            "tick {tick}: compensated wrench {:?}",
            out.telemetry.wrench
        );
        assert_eq!(out.telemetry.mode(), Mode::Autonomous);
        // The head camera is asked once, on the first tick, and nothing moves without
        // an answer.
        let asked_head = out.command.perception == Some(PerceptionRequest::Head);
        assert_eq!(
            asked_head,
            tick == 0,
            "tick {tick}: {:?}",
            out.command.perception
        );
        assert_eq!(out.telemetry.phase, Phase::Detect);
        assert!(
            out.command.qdot.norm() < 1e-9,
            "tick {tick}: q̇ = {}",
            out.command.qdot
        );
        assert!(out.telemetry.hqp_ok);
        // No operator offset before t0 is set, one after.
        assert_eq!(
            out.telemetry.operator_offset.is_some(),
            tick >= calibration_tick,
            "tick {tick}: offset {:?}",
            out.telemetry.operator_offset
        );
        if let Some(offset) = out.telemetry.operator_offset {
            assert!(offset.norm() < 1e-3, "a still arm moved by {offset}");
        }
    }
    // An answer arrives: the robot heads for the bunch, inside its joint box.
    let kin = Kinematics::new(&model, &q).unwrap();
    // A bunch the arm can reach (the on-board stack checks the harvest poses first).
    let bunch = kin.x_be().translation.vector + Vector3::new(0.2, 0.0, -0.05);
    let mut s = sensors(&model, &q, 0.6);
    s.perception = Some(PerceptionAnswer::Head(vec![Detection {
        bunch: BunchId(3),
        position: bunch,
    }]));
    let out = robot.step(&s).unwrap();
    assert_eq!(out.telemetry.phase, Phase::ApproachView);
    assert_eq!(out.telemetry.target, Some(BunchId(3)));
    let mut moving = false;
    let mut q = q;
    for tick in 0..100 {
        let out = robot
            .step(&sensors(&model, &q, 0.61 + tick as f64 * 0.01))
            .unwrap();
        for (i, l) in model.limits().iter().enumerate() {
            assert!(out.command.qdot[i].abs() <= l.velocity_max + 1e-12);
        }
        moving |= out.telemetry.tcp_twist.linear().norm() > 1e-3;
        q += &out.command.qdot * 0.01;
    }
    assert!(moving, "the TCP never moved toward the bunch");
}

/// A 10 N push at the TCP shows in the on-board wrench as 10 N at E, in B, whatever
/// the tool weighs.
#[test]
fn a_push_at_the_tcp_is_the_onboard_wrench() {
    let mut robot = onboard();
    let model = robot.model().clone();
    let q = ready_pose();
    let kin = Kinematics::new(&model, &q).unwrap();
    let x_bs = kin.frame_pose(&model, model.frame("right_ft_sensor").unwrap());
    let push_b = Vector3::new(10.0, -4.0, 2.0);
    let push_s = x_bs.rotation.inverse() * push_b;
    let tcp_s = x_bs.inverse_transform_point(&kin.x_be().translation.vector.into());
    let mut s = sensors(&model, &q, 0.0);
    let (f, t) = (
        s.ft_s.linear() + push_s,
        s.ft_s.angular() + tcp_s.coords.cross(&push_s),
    );
    s.ft_s = Wrench::from_parts(&f, &t);
    let out = robot.step(&s).unwrap();
    assert!(
        (out.telemetry.wrench.linear() - push_b).norm() < 1e-9
            && out.telemetry.wrench.angular().norm() < 1e-9,
        "on-board wrench {}",
        out.telemetry.wrench
    );
}

#[test]
fn bad_mounting_names_the_frame() {
    let mounting = Mounting {
        ft_sensor_frame: "no_such_sensor".into(),
        gravity_b: Vector3::new(0.0, 0.0, -G),
    };
    let e = OnBoard::new(
        right_arm(),
        &ControllerConfig::default(),
        SupervisorConfig::default(),
        &EstimatorConfig::default(),
        &mounting,
    )
    .err()
    .expect("refused");
    assert!(e.to_string().contains("no_such_sensor"), "{e}");
}

/// The output's two halves: the command holds what the robot acts on, the telemetry
/// what level 2 was asked to do. In A the telemetry carries the tracked TCP pose and
/// no teleoperation position; once a failed wrist query hands over to T, the other way
/// round, the operator's position starting where the tool is. A robot without a head
/// has no gaze point and no head command.
#[test]
fn the_telemetry_names_level_twos_reference_in_each_mode() {
    let mut robot = onboard();
    let model = robot.model().clone();
    let mut q = ready_pose();
    let first = robot.step(&sensors(&model, &q, 0.0)).unwrap();
    // Detect holds the measured pose.
    assert_eq!(first.telemetry.reference_b, Some(first.telemetry.x_be));
    assert_eq!(first.telemetry.teleop_position_b, None);
    assert_eq!(first.command.perception, Some(PerceptionRequest::Head));
    assert_eq!(
        (first.command.gaze_b, first.command.head_qdot.len()),
        (None, 0)
    );
    let kin = Kinematics::new(&model, &q).unwrap();
    let bunch = kin.x_be().translation.vector + Vector3::new(0.2, 0.0, -0.05);
    let mut s = sensors(&model, &q, 0.01);
    s.perception = Some(PerceptionAnswer::Head(vec![Detection {
        bunch: BunchId(3),
        position: bunch,
    }]));
    robot.step(&s).unwrap();
    // On to the view pose with the arm following its command exactly, until the wrist
    // camera is asked.
    let mut tick = 2;
    let asked = loop {
        let out = robot
            .step(&sensors(&model, &q, tick as f64 * 0.01))
            .unwrap();
        assert_eq!(out.telemetry.mode(), Mode::Autonomous, "tick {tick}");
        assert!(out.telemetry.reference_b.is_some() && out.telemetry.teleop_position_b.is_none());
        q += &out.command.qdot * 0.01;
        tick += 1;
        if let Some(PerceptionRequest::Wrist(request)) = out.command.perception {
            break request;
        }
        assert!(
            tick < 3000,
            "no wrist query by {tick}: {:?}",
            out.telemetry.phase
        );
    };
    assert_eq!(asked.bunch, BunchId(3));
    let mut s = sensors(&model, &q, tick as f64 * 0.01);
    s.perception = Some(PerceptionAnswer::Wrist {
        bunch: BunchId(3),
        cut_point: None,
        reason: "occluded".into(),
    });
    let handed_over = robot.step(&s).unwrap().telemetry;
    assert_eq!(
        (handed_over.mode(), handed_over.phase),
        (Mode::Teleoperation, Phase::Teleoperate)
    );
    assert_eq!(handed_over.reference_b, None);
    assert_eq!(
        handed_over.teleop_position_b,
        Some(handed_over.x_be.translation.vector)
    );
}
