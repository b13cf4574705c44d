//! URDF corners on a small arm of our own (lift, shoulder yaw, elbow, wrist roll):
//! a continuous roll (no position limits), an elbow without velocity or effort limits,
//! a camera on the upper arm (before the roll), a gripper whose right finger mimics the
//! left one, and a head whose pan is continuous. Each goes through the model, the
//! joint-limit CBF level, the workspace check, inverse kinematics, the controller's
//! tick and the head.

use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3};
use vinebench_controller::head::{HeadConfig, HeadController};
use vinebench_controller::kinematics::{inverse_kinematics, Kinematics};
use vinebench_controller::model::{ChainSpec, RobotModel};
use vinebench_controller::onboard::ArmWorkspace;
use vinebench_controller::spatial::Wrench;
use vinebench_controller::supervisor::Workspace;
use vinebench_controller::tasks::admittance::Reference;
use vinebench_controller::tasks::camera_centering::CameraCenteringTask;
use vinebench_controller::tasks::joint_limits::JointLimitBox;
use vinebench_controller::tick::{ArmController, ControllerConfig, ModeCommand};

const TS: f64 = 0.01;
const GAMMA: f64 = 20.0;
const MARGIN: f64 = 1e-3;

const URDF: &str = r#"<robot name="corners">
  <link name="base_link"/>
  <link name="lift_link"/>
  <joint name="lift_joint" type="prismatic">
    <parent link="base_link"/><child link="lift_link"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.3" velocity="0.1" effort="100"/>
  </joint>
  <link name="shoulder_link"/>
  <joint name="shoulder_joint" type="revolute">
    <parent link="lift_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1" effort="50"/>
  </joint>
  <link name="upper_link"/>
  <joint name="elbow_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_link"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="0"/>
  </joint>
  <link name="forearm_camera"/>
  <joint name="forearm_camera_joint" type="fixed">
    <parent link="upper_link"/><child link="forearm_camera"/>
    <origin xyz="0.1 0 0.05" rpy="0 1.5708 0"/>
  </joint>
  <link name="wrist_link"/>
  <joint name="roll_joint" type="continuous">
    <parent link="upper_link"/><child link="wrist_link"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit velocity="2" effort="10"/>
  </joint>
  <link name="tool_link"/>
  <joint name="tool_joint" type="fixed">
    <parent link="wrist_link"/><child link="tool_link"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tcp"/>
  <joint name="tcp_joint" type="fixed">
    <parent link="tool_link"/><child link="tcp"/>
    <origin xyz="0.1 0 0.02" rpy="0 0 0"/>
  </joint>
  <link name="finger_left"/>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="tool_link"/><child link="finger_left"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.03" velocity="0.1" effort="20"/>
  </joint>
  <link name="finger_right"/>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="tool_link"/><child link="finger_right"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.03" upper="0" velocity="0.1" effort="20"/>
    <mimic joint="finger_left_joint" multiplier="-1" offset="0"/>
  </joint>
  <link name="head_link"/>
  <joint name="head_pan_joint" type="continuous">
    <parent link="lift_link"/><child link="head_link"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit velocity="3" effort="5"/>
  </joint>
  <link name="head_camera"/>
  <joint name="head_camera_joint" type="fixed">
    <parent link="head_link"/><child link="head_camera"/>
    <origin xyz="0.05 0 0" rpy="0 1.5708 0"/>
  </joint>
</robot>"#;

fn arm_spec() -> ChainSpec {
    ChainSpec {
        base_link: "base_link".into(),
        tip_link: "tcp".into(),
        joints: ["lift_joint", "shoulder_joint", "elbow_joint", "roll_joint"]
            .map(String::from)
            .to_vec(),
    }
}

fn arm() -> RobotModel {
    RobotModel::from_urdf_str(URDF, "corners.urdf", &arm_spec()).unwrap()
}

const ROLL: usize = 3;
const ELBOW: usize = 2;

/// Every bound of the level-1 box at `q` is a number and the box is not empty.
fn assert_box_sane(model: &RobotModel, q: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
    let limits = JointLimitBox::new(model, GAMMA, TS, MARGIN).unwrap();
    let b = limits.joint_box(q);
    for i in 0..q.len() {
        assert!(
            !b.lower[i].is_nan() && !b.upper[i].is_nan(),
            "joint {i}: {b:?}"
        );
        assert!(b.lower[i] <= b.upper[i], "joint {i}: {b:?}");
    }
    (b.lower, b.upper)
}

/// A continuous roll: no position limits in the model, its middle is 0, the CBF box
/// bounds it by its velocity limit alone however far it has turned, inverse kinematics
/// turns it past ±π, and the workspace check starts from a finite middle (an encoder
/// reading it cannot use leaves it that start, not NaN).
#[test]
fn a_continuous_roll_has_no_position_limits_anywhere() {
    let model = arm();
    let roll = model.limits()[ROLL];
    assert_eq!(
        (roll.position_min, roll.position_max),
        (f64::NEG_INFINITY, f64::INFINITY)
    );
    assert_eq!(roll.velocity_max, 2.0);
    let middle = model.mid_range();
    assert_eq!(middle.as_slice(), &[0.15, 0.0, 0.0, 0.0]);
    // Turned 12 rad (almost two turns): the box is the velocity limit.
    let q = DVector::from_vec(vec![0.1, 0.2, 0.3, 12.0]);
    let (lower, upper) = assert_box_sane(&model, &q);
    assert_eq!((lower[ROLL], upper[ROLL]), (-2.0, 2.0));
    // A pose at roll 3.0 from a start at −3.0: Newton goes the long way, through 0,
    // or the short way, past π; either way it gets there.
    let goal = DVector::from_vec(vec![0.2, 0.5, -0.4, 3.0]);
    let target = *Kinematics::new(&model, &goal).unwrap().x_be();
    let start = DVector::from_vec(vec![0.2, 0.5, -0.4, -3.0]);
    let (q, residual) = inverse_kinematics(&model, &target, std::slice::from_ref(&start)).unwrap();
    assert!(residual < 1e-9, "residual {residual} at {q}");
    // The workspace check: reachable from the encoders, and from the middle when the
    // encoders give something unusable.
    assert!(ArmWorkspace::new(&model, &start, 0.02)
        .check(&target)
        .is_ok());
    let broken = DVector::from_vec(vec![0.2, 0.5, f64::NAN, -3.0]);
    assert_eq!(
        ArmWorkspace::new(&model, &broken, 0.02).check(&target),
        Ok(())
    );
}

/// A pose beyond the arm: the check says how far it got, and which joints stopped it;
/// never the continuous roll (it has no limit to stop at).
#[test]
fn an_unreachable_pose_names_the_joints_at_their_limits() {
    let model = arm();
    let q = DVector::from_vec(vec![0.1, 0.2, 0.3, 1.0]);
    // 2 m up: the lift at its top, the elbow turned as high as it can.
    let far = Isometry3::from_parts(Translation3::new(0.3, 0.0, 2.6), UnitQuaternion::identity());
    let shortfall = ArmWorkspace::new(&model, &q, 0.02)
        .check(&far)
        .expect_err("out of reach");
    assert!(
        shortfall.position_error_m > 1.0 && shortfall.position_error_m.is_finite(),
        "{shortfall:?}"
    );
    assert!(shortfall.angle_error_rad.is_finite(), "{shortfall:?}");
    let names: Vec<&str> = shortfall
        .at_limits
        .iter()
        .map(|j| j.joint.as_str())
        .collect();
    assert!(names.contains(&"lift_joint"), "{shortfall:?}");
    assert!(!names.contains(&"roll_joint"), "{shortfall:?}");
    let lift = &shortfall.at_limits[0];
    assert_eq!(lift.side.name(), "upper");
    assert!((lift.position - 0.3).abs() < 2e-3, "{lift:?}");
}

/// An elbow with `velocity="0"` and no effort (URDF's "unset"): unlimited speed and
/// effort in the model, a box from its position CBF alone, and the controller's tick
/// solves with it (finite commands).
#[test]
fn a_joint_without_velocity_or_effort_limits_is_bounded_by_its_position_cbf() {
    let model = arm();
    let elbow = model.limits()[ELBOW];
    assert_eq!(elbow.velocity_max, f64::INFINITY);
    assert_eq!(elbow.effort_max, f64::INFINITY);
    let q = DVector::from_vec(vec![0.1, 0.2, 0.3, 1.0]);
    let (lower, upper) = assert_box_sane(&model, &q);
    let expected_upper = GAMMA * (2.0 - MARGIN - 0.3);
    assert!((upper[ELBOW] - expected_upper).abs() < 1e-9, "{upper}");
    assert!(
        (lower[ELBOW] + GAMMA * (0.3 + 2.0 - MARGIN)).abs() < 1e-9,
        "{lower}"
    );
    // And the roll without a velocity limit either: a joint free both ways.
    let free = URDF.replace(
        r#"<limit velocity="2" effort="10"/>"#,
        r#"<limit velocity="0" effort="0"/>"#,
    );
    let free = RobotModel::from_urdf_str(&free, "corners.urdf", &arm_spec()).unwrap();
    let (lower, upper) = assert_box_sane(&free, &q);
    assert_eq!(
        (lower[ROLL], upper[ROLL]),
        (f64::NEG_INFINITY, f64::INFINITY)
    );
    for model in [model, free] {
        tick_ahead(&model, &q);
    }
}

/// One controller tick towards a pose 2 cm ahead of the TCP at `q`: solved, finite.
fn tick_ahead(model: &RobotModel, q: &DVector<f64>) {
    let mut controller = ArmController::new(model.clone(), &ControllerConfig::default()).unwrap();
    let here = *Kinematics::new(model, q).unwrap().x_be();
    let ahead = Isometry3::from_parts(
        Translation3::from(here.translation.vector + Vector3::new(0.02, 0.0, 0.01)),
        here.rotation,
    );
    let reference = Reference::hold(ahead);
    let wrench = Wrench::zeros();
    let out = controller
        .tick(
            q,
            ModeCommand::Autonomous {
                reference: &reference,
                wrench: &wrench,
            },
        )
        .unwrap();
    assert!(out.solution.ok());
    assert!(
        out.solution.qdot.iter().all(|v| v.is_finite()),
        "{}",
        out.solution.qdot
    );
}

/// A camera on the upper arm, before the roll: a frame of the chain whose pose and
/// Jacobian ignore the roll (its column is zero), the Jacobian matching finite
/// differences of the pose, and a camera-centring task can use it.
#[test]
fn a_camera_before_the_wrist_moves_with_the_arm_not_the_roll() {
    let model = arm();
    let camera = model.frame("forearm_camera").unwrap();
    let q = DVector::from_vec(vec![0.1, 0.2, 0.3, 1.0]);
    let k = Kinematics::new(&model, &q).unwrap();
    let x = k.frame_pose(&model, camera);
    let j = k.frame_jacobian(&model, camera);
    assert_eq!(j.column(ROLL).norm(), 0.0);
    let mut rolled = q.clone();
    rolled[ROLL] += 2.0;
    let x_rolled = Kinematics::new(&model, &rolled)
        .unwrap()
        .frame_pose(&model, camera);
    assert!((x_rolled.translation.vector - x.translation.vector).norm() < 1e-12);
    const H: f64 = 1e-7;
    for i in 0..model.dof() {
        let mut ahead = q.clone();
        ahead[i] += H;
        let moved = Kinematics::new(&model, &ahead)
            .unwrap()
            .frame_pose(&model, camera);
        let v = (moved.translation.vector - x.translation.vector) / H;
        let column = j.column(i);
        assert!(
            (v - column.fixed_rows::<3>(0)).norm() < 1e-5,
            "joint {i}: {v} vs {column}"
        );
    }
    CameraCenteringTask::new(&model, "forearm_camera", 2.0, 1.0).unwrap();
}

/// A gripper whose right finger mimics the left one: the arm chain ignores both (they
/// hang off it), a finger is no frame of the chain (a clear error), and a chain to the
/// right finger driven by the left finger's coordinate moves it by −1 × that.
#[test]
fn a_mimic_finger_in_the_tool_follows_its_leader() {
    let model = arm();
    let err = model.frame("finger_right").unwrap_err().to_string();
    assert!(
        err.contains("finger_right") && err.contains("corners.urdf"),
        "{err}"
    );
    let mut spec = arm_spec();
    spec.tip_link = "finger_right".into();
    spec.joints.push("finger_left_joint".into());
    let fingers = RobotModel::from_urdf_str(URDF, "corners.urdf", &spec).unwrap();
    let mut q = DVector::from_vec(vec![0.1, 0.2, 0.3, 0.0, 0.0]);
    let closed = *Kinematics::new(&fingers, &q).unwrap().x_be();
    q[4] = 0.02;
    let k = Kinematics::new(&fingers, &q).unwrap();
    let opened = closed.inverse() * k.x_be();
    assert!((opened.translation.vector - Vector3::new(0.0, -0.02, 0.0)).norm() < 1e-12);
    let column = k.j_be().column(4).fixed_rows::<3>(0).into_owned();
    let axis_b = closed.rotation * Vector3::y();
    assert!((column + axis_b).norm() < 1e-12, "{column}");
}

/// A head whose pan is continuous: its own box holds no NaN, and it turns the camera
/// onto a point behind the robot (past ±π/2 either way), with finite commands.
#[test]
fn a_head_with_a_continuous_pan_turns_round() {
    let model = arm();
    let head_model = RobotModel::from_urdf_str(
        URDF,
        "corners.urdf",
        &ChainSpec {
            base_link: "lift_link".into(),
            tip_link: "head_camera".into(),
            joints: vec!["head_pan_joint".into()],
        },
    )
    .unwrap();
    assert_eq!(head_model.mid_range()[0], 0.0);
    let mut head = HeadController::new(
        &model,
        head_model,
        &HeadConfig::default(),
        GAMMA,
        TS,
        MARGIN,
    )
    .unwrap();
    let arm_q = DVector::from_vec(vec![0.1, 0.2, 0.3, 1.0]);
    let kinematics = Kinematics::new(&model, &arm_q).unwrap();
    let behind = Vector3::new(-2.0, 0.3, 1.0);
    let mut pan = DVector::from_vec(vec![0.0]);
    let mut error_rad = f64::INFINITY;
    for _ in 0..2000 {
        let out = head.tick(&model, &kinematics, &pan, Some(&behind)).unwrap();
        assert!(out.hqp_ok);
        assert!(out.qdot[0].is_finite());
        pan += out.qdot * TS;
        error_rad = out.gaze_error_rad.unwrap_or(f64::INFINITY);
    }
    assert!(error_rad < 0.05, "gaze error {error_rad} rad at pan {pan}");
    assert!(pan[0].abs() > std::f64::consts::FRAC_PI_2, "pan {pan}");
}

/// A `<limit>` without its `velocity` attribute is not a URDF the parser takes: the
/// error names the file and the attribute.
#[test]
fn a_limit_without_velocity_is_a_clear_error() {
    let text = URDF.replace(
        r#"<limit lower="-2" upper="2" velocity="0"/>"#,
        r#"<limit lower="-2" upper="2"/>"#,
    );
    let err = RobotModel::from_urdf_str(&text, "corners.urdf", &arm_spec())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("corners.urdf") && err.contains("velocity"),
        "{err}"
    );
}
