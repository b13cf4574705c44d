//! Kinematics invariants: every Jacobian equals the finite differences of forward
//! kinematics — on our robot and on third-party URDFs (package:// meshes, mimic joints,
//! hundreds of joints) — and bad URDF input gives an error naming the file and the item.

#[path = "../../tests/support/external.rs"]
mod external;

mod common;

use common::*;
use nalgebra::{DVector, Vector3};
use vinebench_controller::kinematics::{inverse_kinematics, reaches, Kinematics};
use vinebench_controller::model::{ChainSpec, RobotModel};
use vinebench_controller::ControllerError;

/// The tip Jacobian and the Jacobians of the sensor and camera frames match finite
/// differences of forward kinematics at 200 random configurations.
#[test]
fn jacobians_match_finite_differences_on_our_robot() {
    let model = right_arm();
    assert_eq!(model.dof(), 9);
    let frames = [
        "right_tcp",
        "right_ft_sensor",
        "right_wrist_camera",
        "arm_right_4_link",
        "torso_yaw_link",
    ];
    let mut rng = Rng(7);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let q = rng.config(&model);
        for f in frames {
            worst = worst.max(jacobian_error(&model, model.frame(f).unwrap(), &q));
        }
    }
    eprintln!("worst |J − J_fd| over 200 configurations × 5 frames: {worst:e}");
    assert!(worst < 1e-7, "worst |J − J_fd| = {worst:e}");
}

/// Inverse kinematics finds a pose the arm can take from a start near it (it is a
/// local method: from far away it may stall at the joint limits): the tip of a random
/// configuration, solved from that configuration moved by up to ±0.15 rad per joint.
#[test]
fn inverse_kinematics_reaches_poses_the_arm_can_take() {
    let model = right_arm();
    let mut rng = Rng(11);
    let mut worst: f64 = 0.0;
    for _ in 0..20 {
        let q_target = rng.config(&model);
        let target = *Kinematics::new(&model, &q_target).unwrap().x_be();
        let start = DVector::from_iterator(
            model.dof(),
            q_target
                .iter()
                .zip(model.limits())
                .map(|(q, l)| (q + rng.uniform(-0.15, 0.15)).clamp(l.position_min, l.position_max)),
        );
        let (q, _) = inverse_kinematics(&model, &target, &[start]).unwrap();
        let reached = *Kinematics::new(&model, &q).unwrap().x_be();
        let error = (reached.translation.vector - target.translation.vector).norm()
            + reached.rotation.angle_to(&target.rotation);
        worst = worst.max(error);
    }
    assert!(worst < 1e-6, "worst residual {worst:e}");
}

/// The reach check stops early, yet answers as the full solve does on these targets:
/// for targets near and far (tips of random configurations, moved up to 0.5 m),
/// `reaches` within 2 cm is true exactly when the full solve from the same start ends
/// within 2 cm. (It may say yes where the full solve ends farther off only if the
/// error grows again after coming within the tolerance.)
#[test]
fn the_reach_check_answers_as_the_full_solve_does() {
    let model = right_arm();
    let tolerance = 0.02;
    let mut rng = Rng(5);
    let (mut yes, mut no) = (0, 0);
    for _ in 0..40 {
        let mut target = *Kinematics::new(&model, &rng.config(&model)).unwrap().x_be();
        let shift = Vector3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        );
        target.translation.vector += shift * rng.uniform(0.0, 0.5);
        let start = rng.config(&model);
        let full = inverse_kinematics(&model, &target, std::slice::from_ref(&start))
            .unwrap()
            .1
            <= tolerance;
        assert_eq!(reaches(&model, &target, &start, tolerance).unwrap(), full);
        if full {
            yes += 1;
        } else {
            no += 1;
        }
    }
    assert!(
        yes >= 5 && no >= 5,
        "both answers are exercised: {yes} yes, {no} no"
    );
}

/// Both arms and the head chain load, and their Jacobians match finite differences.
#[test]
fn every_chain_of_our_robot_has_a_correct_jacobian() {
    let chains = [
        ChainSpec {
            base_link: "base_link".into(),
            tip_link: "left_tcp".into(),
            joints: ["torso_lift_joint", "torso_yaw_joint"]
                .into_iter()
                .map(String::from)
                .chain((1..=7).map(|i| format!("arm_left_{i}_joint")))
                .collect(),
        },
        ChainSpec {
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
    ];
    let mut rng = Rng(11);
    for spec in chains {
        let model = RobotModel::from_urdf_file(robot_urdf(), &spec).unwrap();
        for _ in 0..50 {
            let q = rng.config(&model);
            let err = jacobian_error(&model, model.tip(), &q);
            assert!(err < 1e-7, "{}: |J − J_fd| = {err:e}", spec.tip_link);
        }
    }
}

/// Geometry sanity of our robot: at q = 0 the right arm hangs straight down on the
/// right side (y < 0), the TCP's approach axis (z) points down, the lift moves it up.
#[test]
fn our_robot_has_the_documented_zero_pose() {
    let model = right_arm();
    let k0 = Kinematics::new(&model, &DVector::zeros(9)).unwrap();
    let p = k0.x_be().translation.vector;
    assert!(
        p.y < -0.2 && p.z > 0.3 && p.z < 1.0,
        "TCP at zero pose: {p:?}"
    );
    let approach = k0.x_be().rotation * Vector3::z();
    assert!(
        (approach - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9,
        "approach axis {approach:?}"
    );
    let mut q = DVector::zeros(9);
    q[0] = 0.3;
    let k1 = Kinematics::new(&model, &q).unwrap();
    assert!((k1.x_be().translation.vector - p - Vector3::new(0.0, 0.0, 0.3)).norm() < 1e-12);
    // Reach from the shoulder to the TCP with the arm straight: 0.85 m.
    let shoulder = k0
        .frame_pose(&model, model.frame("arm_right_2_link").unwrap())
        .translation
        .vector;
    assert!(((shoulder - p).norm() - 0.85).abs() < 1e-9);
}

/// The 220-joint TIAGo++ URDF (package:// meshes, gazebo tags) loads, and the torso +
/// right-arm chain's Jacobian matches finite differences.
#[test]
fn third_party_tiago_dual_loads_and_its_jacobian_is_right() {
    let Some(dir) = example_robot_data() else {
        external::missing(
            "example-robot-data",
            "set VINEBENCH_EXAMPLE_ROBOT_DATA to its share/example-robot-data",
        );
        return;
    };
    let urdf = dir.join("robots/tiago_description/robots/tiago_dual.urdf");
    let text = std::fs::read_to_string(&urdf).unwrap();
    assert!(text.matches("<joint ").count() > 200 && text.contains("package://"));
    let spec = ChainSpec {
        base_link: "base_footprint".into(),
        tip_link: "arm_right_tool_link".into(),
        joints: std::iter::once("torso_lift_joint".to_string())
            .chain((1..=7).map(|i| format!("arm_right_{i}_joint")))
            .collect(),
    };
    let model = RobotModel::from_urdf_file(&urdf, &spec).unwrap();
    assert_eq!(model.dof(), 8);
    assert!(
        (model.limits()[0].velocity_max - 0.07).abs() < 1e-12,
        "torso lift velocity limit"
    );
    let mut rng = Rng(3);
    for _ in 0..50 {
        let q = rng.config(&model);
        for f in ["arm_right_tool_link", "wrist_right_ft_link"] {
            let err = jacobian_error(&model, model.frame(f).unwrap(), &q);
            assert!(err < 1e-7, "{f}: |J − J_fd| = {err:e}");
        }
    }
}

/// TALOS's gripper fingers are mimic joints of `gripper_left_joint`: a chain to a
/// fingertip carries them with their multipliers, and its Jacobian is still right.
#[test]
fn third_party_mimic_joints_follow_their_leader() {
    let Some(dir) = example_robot_data() else {
        external::missing(
            "example-robot-data",
            "set VINEBENCH_EXAMPLE_ROBOT_DATA to its share/example-robot-data",
        );
        return;
    };
    let urdf = dir.join("robots/talos_data/robots/talos_full_v2.urdf");
    let spec = ChainSpec {
        base_link: "torso_2_link".into(),
        tip_link: "gripper_left_fingertip_1_link".into(),
        joints: (1..=7)
            .map(|i| format!("arm_left_{i}_joint"))
            .chain(["gripper_left_joint".to_string()])
            .collect(),
    };
    let model = RobotModel::from_urdf_file(&urdf, &spec).unwrap();
    let moving: Vec<&str> = model.moving_joints_on_path().collect();
    assert!(
        moving.contains(&"gripper_left_inner_double_joint")
            && moving.contains(&"gripper_left_fingertip_1_joint")
    );
    assert_eq!(model.dof(), 8);
    let mut rng = Rng(5);
    for _ in 0..50 {
        let q = rng.config(&model);
        let err = jacobian_error(&model, model.tip(), &q);
        assert!(err < 1e-7, "|J − J_fd| = {err:e}");
    }
    // Inner (+1) and fingertip (−1) mimic the same leader: the fingertip's orientation
    // does not change with the gripper coordinate, its position does.
    let mut q = DVector::zeros(8);
    let k0 = Kinematics::new(&model, &q).unwrap();
    q[7] = 0.3;
    let k1 = Kinematics::new(&model, &q).unwrap();
    assert!(k0.x_be().rotation.angle_to(&k1.x_be().rotation) < 1e-12);
    assert!((k0.x_be().translation.vector - k1.x_be().translation.vector).norm() > 1e-3);
}

fn error_text(r: Result<RobotModel, ControllerError>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

/// Missing file, malformed XML, an unknown joint, a joint off the chain, an unlisted
/// moving joint and a wrong-size q: each an error naming the file and the item.
#[test]
fn bad_urdf_input_is_a_clear_error() {
    let spec = ChainSpec::vinebench_right_arm();
    let missing = error_text(RobotModel::from_urdf_file("/no/such/robot.urdf", &spec));
    assert!(missing.contains("/no/such/robot.urdf"), "{missing}");

    let malformed = error_text(RobotModel::from_urdf_str(
        "<robot name='x'><link name=",
        "broken.urdf",
        &spec,
    ));
    assert!(malformed.contains("broken.urdf"), "{malformed}");

    let mut typo = spec.clone();
    typo.joints[4] = "arm_right_3_jiont".into();
    let unknown = error_text(RobotModel::from_urdf_file(robot_urdf(), &typo));
    assert!(
        unknown.contains("arm_right_3_jiont") && unknown.contains("vinebench_dual_arm.urdf"),
        "{unknown}"
    );

    let mut off_chain = spec.clone();
    off_chain.joints[8] = "arm_left_7_joint".into();
    let off = error_text(RobotModel::from_urdf_file(robot_urdf(), &off_chain));
    assert!(
        off.contains("arm_left_7_joint") && off.contains("not on the path"),
        "{off}"
    );

    let mut unlisted = spec.clone();
    unlisted.joints.remove(1);
    let u = error_text(RobotModel::from_urdf_file(robot_urdf(), &unlisted));
    assert!(
        u.contains("torso_yaw_joint") && u.contains("not in the chain"),
        "{u}"
    );

    let mut no_tip = spec.clone();
    no_tip.tip_link = "right_tpc".into();
    let t = error_text(RobotModel::from_urdf_file(robot_urdf(), &no_tip));
    assert!(t.contains("right_tpc"), "{t}");

    let model = right_arm();
    let e = Kinematics::new(&model, &DVector::zeros(8))
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected 9") && e.contains("got 8"), "{e}");
    let mut q = DVector::zeros(9);
    q[3] = f64::NAN;
    let e = Kinematics::new(&model, &q).unwrap_err().to_string();
    assert!(e.contains("arm_right_2_joint"), "{e}");
    assert!(model.frame("left_tcp").is_err());
}

/// Our URDF passes urdfdom's `check_urdf` (Debian liburdfdom-tools), a parser we did not write.
#[test]
fn our_urdf_passes_check_urdf() {
    let out = match std::process::Command::new("check_urdf")
        .arg(robot_urdf())
        .output()
    {
        Ok(out) => out,
        Err(_) => {
            external::missing("check_urdf", "apt-get install liburdfdom-tools");
            return;
        }
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "check_urdf failed: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("Successfully Parsed XML") && stdout.contains("right_tcp"));
}
