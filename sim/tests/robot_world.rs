//! The robot in Rapier: commanded joint velocities are tracked, the simulated link poses
//! agree with the controller's forward kinematics of the encoder readings, and no joint
//! leaves its limits even when commanded to.

use nalgebra::{DVector, Isometry3};
use rapier3d::prelude::*;
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{ChainSpec, RobotModel};
use vinebench_sim::world::robot::{RobotConfig, SimRobot};

fn urdf() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../assets/robot/vinebench_dual_arm.urdf")
}

fn world() -> PhysicsWorld {
    let mut w = PhysicsWorld::new();
    w.gravity = Vector::new(0.0, 0.0, -9.81);
    w.integration_parameters.dt = 0.001;
    w
}

#[test]
fn commanded_velocities_are_tracked_and_poses_match_kinematics() {
    let mut w = world();
    let mut config = RobotConfig::vinebench(urdf());
    config.initial_positions = [
        ("arm_right_4_joint".into(), 0.8),
        ("torso_lift_joint".into(), 0.1),
    ]
    .into_iter()
    .collect();
    let mut robot = SimRobot::build(&mut w, &config, &Isometry3::identity()).unwrap();
    eprintln!("robot bodies after fusion: {}", robot.body_count());
    let model = RobotModel::from_urdf_file(urdf(), &ChainSpec::vinebench_right_arm()).unwrap();
    let (q0, _) = robot.joint_state();
    assert!(
        (q0[0] - 0.1).abs() < 1e-6 && (q0[5] - 0.8).abs() < 1e-6,
        "initial q {q0}"
    );
    let qdot = DVector::from_vec(vec![0.03, 0.1, 0.2, -0.1, 0.15, 0.2, -0.3, 0.25, 0.1]);
    robot.set_command(&qdot);
    for _ in 0..500 {
        robot.actuate(&mut w, 0.001);
        w.step();
    }
    let (q, v) = robot.joint_state();
    let expected = &q0 + &qdot * 0.5;
    assert!((&q - &expected).amax() < 1e-4, "q {q} vs {expected}");
    assert!((&v - &qdot).amax() < 1e-6, "encoder velocity {v}");
    let k = Kinematics::new(&model, &q).unwrap();
    for frame in [
        "right_tcp",
        "right_ft_sensor",
        "right_wrist_camera",
        "arm_right_4_link",
    ] {
        let sim = robot.frame_pose(&w, frame).unwrap();
        let fk = k.frame_pose(&model, model.frame(frame).unwrap());
        let dp = (sim.translation.vector - fk.translation.vector).norm();
        let dr = sim.rotation.angle_to(&fk.rotation);
        assert!(dp < 1e-4 && dr < 1e-4, "{frame}: {dp} m, {dr} rad");
    }
}

#[test]
fn joints_stop_at_their_limits_even_when_commanded_past_them() {
    let mut w = world();
    let mut robot = SimRobot::build(
        &mut w,
        &RobotConfig::vinebench(urdf()),
        &Isometry3::identity(),
    )
    .unwrap();
    let model = RobotModel::from_urdf_file(urdf(), &ChainSpec::vinebench_right_arm()).unwrap();
    robot.set_command(&DVector::from_element(9, 5.0));
    for _ in 0..6000 {
        robot.actuate(&mut w, 0.001);
        w.step();
        let (q, v) = robot.joint_state();
        for (i, l) in model.limits().iter().enumerate() {
            assert!(
                q[i] >= l.position_min - 1e-5 && q[i] <= l.position_max + 1e-5,
                "joint {i} at {}",
                q[i]
            );
            assert!(
                v[i].abs() <= l.velocity_max + 1e-6,
                "joint {i} speed {}",
                v[i]
            );
        }
    }
    let (q, _) = robot.joint_state();
    // 6 s at the lift's 0.07 m/s covers its 0.35 m range: it sits at its upper limit;
    // the elbow (one-sided range [0, 2.36]) too.
    assert!((q[0] - 0.35).abs() < 1e-4, "lift at {}", q[0]);
    assert!((q[5] - 2.36).abs() < 1e-4, "elbow at {}", q[5]);
}

/// The head is a second commanded chain: its command turns the head camera as the
/// controller's head model predicts, the arm's command leaves it alone, and it stops at
/// its limits too.
#[test]
fn the_head_chain_turns_the_head_camera_and_keeps_its_limits() {
    let mut w = world();
    let config = RobotConfig::vinebench(urdf());
    let mut robot = SimRobot::build(&mut w, &config, &Isometry3::identity()).unwrap();
    let head_model = config.head_model().unwrap().unwrap();
    let whole = RobotModel::from_urdf_file(
        urdf(),
        &ChainSpec {
            base_link: "base_link".into(),
            tip_link: "head_camera".into(),
            joints: [
                "torso_lift_joint",
                "torso_yaw_joint",
                "head_pan_joint",
                "head_tilt_joint",
            ]
            .map(String::from)
            .to_vec(),
        },
    )
    .unwrap();
    let h0 = robot.head_state();
    assert_eq!(h0.len(), 2);
    // The arm moves, the head holds still; then the head turns.
    robot.set_command(&DVector::from_element(9, 0.05));
    for _ in 0..200 {
        robot.actuate(&mut w, 0.001);
        w.step();
    }
    assert_eq!(robot.head_state(), h0, "the arm's command moved the head");
    let head_qdot = DVector::from_vec(vec![0.5, -0.3]);
    robot.set_head_command(&head_qdot);
    robot.set_command(&DVector::zeros(9));
    for _ in 0..400 {
        robot.actuate(&mut w, 0.001);
        w.step();
    }
    let h = robot.head_state();
    assert!((&h - (&h0 + &head_qdot * 0.4)).amax() < 1e-9, "head at {h}");
    let (q, _) = robot.joint_state();
    let fk = *Kinematics::new(&whole, &DVector::from_vec(vec![q[0], q[1], h[0], h[1]]))
        .unwrap()
        .x_be();
    let sim = robot.frame_pose(&w, "head_camera").unwrap();
    assert!((sim.translation.vector - fk.translation.vector).norm() < 1e-4);
    assert!(sim.rotation.angle_to(&fk.rotation) < 1e-4);
    // Commanded past its range, it stops at the limit.
    robot.set_head_command(&DVector::from_vec(vec![3.0, 3.0]));
    for _ in 0..2000 {
        robot.actuate(&mut w, 0.001);
        w.step();
    }
    let h = robot.head_state();
    for (i, l) in head_model.limits().iter().enumerate() {
        assert!(
            (h[i] - l.position_max).abs() < 1e-9,
            "head joint {i} at {}",
            h[i]
        );
    }
}

/// `text` with `from` replaced by `to`, which must occur exactly once.
fn once(text: &str, from: &str, to: &str) -> String {
    assert_eq!(text.matches(from).count(), 1, "{from:?}");
    text.replacen(from, to, 1)
}

/// The plant with URDF corners: the wrist roll made continuous turns on past ±π (no
/// position clamp, its velocity limit kept), and joint 5 with `velocity="0"` (unset)
/// follows a command faster than its old limit; the link poses still agree with the
/// controller's kinematics.
#[test]
fn a_continuous_joint_turns_on_and_an_unset_velocity_limit_clamps_nothing() {
    let text = std::fs::read_to_string(urdf()).unwrap();
    let text = once(
        &text,
        r#"<joint name="arm_right_7_joint" type="revolute">"#,
        r#"<joint name="arm_right_7_joint" type="continuous">"#,
    );
    let text = once(
        &text,
        r#"<limit lower="-2.09" upper="2.09" velocity="1.76" effort="6.6"/>
  </joint>
  <link name="right_ft_sensor">"#,
        r#"<limit velocity="1.76" effort="6.6"/>
  </joint>
  <link name="right_ft_sensor">"#,
    );
    let text = once(
        &text,
        r#"<limit lower="-2.09" upper="2.09" velocity="1.95" effort="3"/>
  </joint>
  <link name="arm_right_6_link">"#,
        r#"<limit lower="-2.09" upper="2.09" velocity="0"/>
  </joint>
  <link name="arm_right_6_link">"#,
    );
    let dir = std::env::temp_dir().join(format!("vinebench-corner-plant-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("corner.urdf");
    std::fs::write(&path, text).unwrap();
    let mut w = world();
    let mut robot = SimRobot::build(
        &mut w,
        &RobotConfig::vinebench(path.clone()),
        &Isometry3::identity(),
    )
    .unwrap();
    let model = RobotModel::from_urdf_file(&path, &ChainSpec::vinebench_right_arm()).unwrap();
    // Joint 5 (index 6) at 3 rad/s for 0.5 s; the roll (index 8) asked for 3 rad/s,
    // turned at its 1.76 rad/s for 4 s.
    let mut qdot = DVector::zeros(9);
    qdot[6] = 3.0;
    qdot[8] = 3.0;
    robot.set_command(&qdot);
    for step in 0..4000 {
        if step == 500 {
            qdot[6] = 0.0;
            robot.set_command(&qdot);
        }
        robot.actuate(&mut w, 0.001);
        w.step();
    }
    let (q, _) = robot.joint_state();
    assert!((q[6] - 1.5).abs() < 1e-9, "joint 5 at {}", q[6]);
    assert!((q[8] - 1.76 * 4.0).abs() < 1e-9, "the roll at {}", q[8]);
    let k = Kinematics::new(&model, &q).unwrap();
    for frame in ["right_tcp", "right_wrist_camera"] {
        let sim = robot.frame_pose(&w, frame).unwrap();
        let fk = k.frame_pose(&model, model.frame(frame).unwrap());
        let dp = (sim.translation.vector - fk.translation.vector).norm();
        let dr = sim.rotation.angle_to(&fk.rotation);
        assert!(dp < 1e-4 && dr < 1e-4, "{frame}: {dp} m, {dr} rad");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
