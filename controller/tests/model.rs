//! The chain model's bookkeeping: the robot's name, the moving joints in chain order,
//! joint limits as the URDF gives them (continuous and "0 = unset" joints unlimited,
//! empty or NaN ranges refused, a single-point range accepted), the mid-range posture,
//! and unknown base or tip links named as such.

mod common;

use common::right_arm;
use vinebench_controller::model::{joint_limits, ChainSpec, RobotModel};
use vinebench_controller::ControllerError;

/// A two-joint arm: a continuous base yaw, then a revolute elbow with `limit`.
fn arm(limit: &str) -> String {
    format!(
        r#"<robot name="probe">
  <link name="base"/><link name="upper"/><link name="tip"/>
  <joint name="yaw" type="continuous"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit effort="0" velocity="2"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="tip"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>{limit}</joint>
</robot>"#
    )
}

fn spec(base: &str, tip: &str) -> ChainSpec {
    ChainSpec {
        base_link: base.into(),
        tip_link: tip.into(),
        joints: vec!["yaw".into(), "elbow".into()],
    }
}

fn load(limit: &str, base: &str, tip: &str) -> vinebench_controller::Result<RobotModel> {
    RobotModel::from_urdf_str(&arm(limit), "probe.urdf", &spec(base, tip))
}

#[test]
fn names_joints_limits_and_mid_range() {
    let ours = right_arm();
    assert_eq!(ours.robot_name(), "vinebench_dual_arm");
    let moving: Vec<&str> = ours.moving_joints_on_path().collect();
    assert_eq!(moving, ChainSpec::vinebench_right_arm().joints);

    let m = load(
        r#"<limit lower="-1.0" upper="2.0" effort="0" velocity="0"/>"#,
        "base",
        "tip",
    )
    .unwrap();
    assert_eq!(m.robot_name(), "probe");
    assert_eq!(
        m.moving_joints_on_path().collect::<Vec<_>>(),
        ["yaw", "elbow"]
    );
    let (yaw, elbow) = (m.limits()[0], m.limits()[1]);
    assert!(yaw.position_min == f64::NEG_INFINITY && yaw.position_max == f64::INFINITY);
    assert_eq!(yaw.velocity_max, 2.0);
    assert_eq!(yaw.effort_max, f64::INFINITY, "effort 0 means unset");
    assert_eq!((elbow.position_min, elbow.position_max), (-1.0, 2.0));
    assert_eq!(elbow.velocity_max, f64::INFINITY, "velocity 0 means unset");
    // Mid-range: 0 where unlimited, the midpoint elsewhere.
    assert_eq!(m.mid_range().as_slice(), &[0.0, 0.5]);
    let lifted = load(
        r#"<limit lower="0.2" upper="0.6" effort="1" velocity="1"/>"#,
        "base",
        "tip",
    )
    .unwrap();
    assert!((lifted.mid_range()[1] - 0.4).abs() < 1e-15);
}

#[test]
fn joint_ranges_must_be_numbers_and_not_empty() {
    assert!(load(
        r#"<limit lower="0.5" upper="0.5" effort="1" velocity="1"/>"#,
        "base",
        "tip"
    )
    .is_ok());
    for bad in [
        r#"<limit lower="1.0" upper="-1.0" effort="1" velocity="1"/>"#,
        r#"<limit lower="NaN" upper="1.0" effort="1" velocity="1"/>"#,
        r#"<limit lower="-1.0" upper="NaN" effort="1" velocity="1"/>"#,
    ] {
        let Err(e) = load(bad, "base", "tip") else {
            panic!("{bad}: accepted")
        };
        assert!(
            matches!(&e, ControllerError::BadJoint { joint, .. } if joint == "elbow"),
            "{bad}: {e}"
        );
    }
    let robot = urdf_rs::read_from_string(&arm(
        r#"<limit lower="-1" upper="1" effort="-3" velocity="-2"/>"#,
    ))
    .unwrap();
    let elbow = robot.joints.iter().find(|j| j.name == "elbow").unwrap();
    let l = joint_limits(elbow).unwrap();
    assert_eq!(
        (l.velocity_max, l.effort_max),
        (f64::INFINITY, f64::INFINITY)
    );
}

#[test]
fn unknown_base_or_tip_links_are_named() {
    let limit = r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#;
    for (base, tip, missing) in [
        ("nowhere", "tip", "nowhere"),
        ("base", "nothing", "nothing"),
    ] {
        let Err(e) = load(limit, base, tip) else {
            panic!("{base} → {tip}: accepted")
        };
        assert!(
            matches!(&e, ControllerError::UnknownLink { link, .. } if link == missing),
            "{e}"
        );
    }
}

/// A frame hanging off the chain through two fixed joints sits at the product of their
/// origins, in order (rotations make the order matter).
#[test]
fn frames_through_fixed_joints_compose_in_order() {
    use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3};
    use vinebench_controller::kinematics::Kinematics;
    let text = r#"<robot name="frames">
  <link name="base"/><link name="tip"/><link name="mount"/><link name="camera"/>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="tip"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="to_mount" type="fixed"><parent link="tip"/><child link="mount"/>
    <origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/></joint>
  <joint name="to_camera" type="fixed"><parent link="mount"/><child link="camera"/>
    <origin xyz="0.2 0 0.05" rpy="0.3 0 0"/></joint>
</robot>"#;
    let spec = ChainSpec {
        base_link: "base".into(),
        tip_link: "tip".into(),
        joints: vec!["yaw".into()],
    };
    let m = RobotModel::from_urdf_str(text, "frames.urdf", &spec).unwrap();
    let q = DVector::from_vec(vec![0.4]);
    let kin = Kinematics::new(&m, &q).unwrap();
    let camera = kin.frame_pose(&m, m.frame("camera").unwrap());
    let rot = |r: f64, p: f64, y: f64| UnitQuaternion::from_euler_angles(r, p, y);
    let expected = Isometry3::from_parts(Translation3::identity(), rot(0.0, 0.0, 0.4))
        * Isometry3::from_parts(
            Translation3::new(0.1, 0.0, 0.0),
            rot(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        )
        * Isometry3::from_parts(Translation3::new(0.2, 0.0, 0.05), rot(0.3, 0.0, 0.0));
    let error = (camera.translation.vector - expected.translation.vector).norm()
        + camera.rotation.angle_to(&expected.rotation);
    assert!(error < 1e-12, "camera at {camera:?}, expected {expected:?}");
    // The camera is 0.2 m along the mount's x, which is the tip's y.
    let tip_y = kin.x_be().rotation * Vector3::y();
    assert!(
        (camera.translation.vector
            - kin.x_be().translation.vector
            - tip_y * 0.2
            - Vector3::new(0.0, 0.0, 0.05)
            - kin.x_be().rotation * Vector3::new(0.1, 0.0, 0.0))
        .norm()
            < 1e-12
    );
}
