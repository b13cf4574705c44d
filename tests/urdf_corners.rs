//! URDF corners through the whole loop: vinebench's own robot with its wrist roll made
//! a continuous joint (no position limits), a forearm joint without velocity or effort
//! limits, a gripper with a mimic finger inside the tool, and the wrist camera moved
//! onto the forearm, before the wrist roll. The clear-view bunch must still be
//! harvested in A alone, and the mimic finger is frozen where its leader puts it.

use std::path::{Path, PathBuf};

use vinebench::closed_loop::ClosedLoop;
use vinebench::record::EachTick;
use vinebench::scenario::Scenario;
use vinebench_controller::supervisor::Mode;

const CLONE: &str = env!("CARGO_MANIFEST_DIR");

/// A fresh folder for the test's files, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("vinebench-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// `text` with `from` replaced by `to`, which must occur exactly once.
fn once(text: &str, from: &str, to: &str) -> String {
    assert_eq!(text.matches(from).count(), 1, "{from:?}");
    text.replacen(from, to, 1)
}

/// A small link with mass and no collision shape (it rides in the tool).
fn finger_link(name: &str) -> String {
    format!(
        r#"<link name="{name}"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>"#
    )
}

/// The bundled URDF with the corners.
fn corner_urdf() -> String {
    let urdf =
        std::fs::read_to_string(Path::new(CLONE).join("assets/robot/vinebench_dual_arm.urdf"))
            .unwrap();
    // The wrist roll: continuous, with a velocity limit but no position limits.
    let urdf = once(
        &urdf,
        r#"<joint name="arm_right_7_joint" type="revolute">"#,
        r#"<joint name="arm_right_7_joint" type="continuous">"#,
    );
    let urdf = once(
        &urdf,
        r#"<axis xyz="0 0 1"/>
    <limit lower="-2.09" upper="2.09" velocity="1.76" effort="6.6"/>
  </joint>
  <link name="right_ft_sensor">"#,
        r#"<axis xyz="0 0 1"/>
    <limit velocity="1.76" effort="6.6"/>
  </joint>
  <link name="right_ft_sensor">"#,
    );
    // Joint 5: velocity 0 (URDF's "unset") and no effort.
    let urdf = once(
        &urdf,
        r#"<limit lower="-2.09" upper="2.09" velocity="1.95" effort="3"/>
  </joint>
  <link name="arm_right_6_link">"#,
        r#"<limit lower="-2.09" upper="2.09" velocity="0"/>
  </joint>
  <link name="arm_right_6_link">"#,
    );
    // A two-finger gripper in the tool: the right finger mimics the left one.
    let gripper = format!(
        r#"  {}
  <joint name="finger_left_joint" type="prismatic">
    <parent link="right_tool_link"/><child link="finger_left"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.03" velocity="0.1" effort="20"/>
  </joint>
  {}
  <joint name="finger_right_joint" type="prismatic">
    <parent link="right_tool_link"/><child link="finger_right"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.03" upper="0" velocity="0.1" effort="20"/>
    <mimic joint="finger_left_joint" multiplier="-1" offset="0"/>
  </joint>
</robot>"#,
        finger_link("finger_left"),
        finger_link("finger_right")
    );
    once(&urdf, "</robot>", &gripper)
}

/// The bundled profile on that URDF, the wrist camera on the forearm (arm_right_6_link,
/// before the wrist roll) where it was at a roll of 0, and the left finger half open.
fn corner_profile(urdf: &Path) -> String {
    let profile =
        std::fs::read_to_string(Path::new(CLONE).join("assets/robots/vinebench_dual_arm.toml"))
            .unwrap();
    let profile = once(
        &profile,
        r#"urdf = "../robot/vinebench_dual_arm.urdf""#,
        &format!("urdf = {:?}", urdf.display().to_string()),
    );
    let profile = once(&profile, "frames = []\n", "");
    let profile = once(
        &profile,
        "[cameras.wrist]\nframe = \"right_wrist_camera\"",
        "[cameras.wrist]\nframe = \"forearm_camera\"",
    );
    let profile = once(
        &profile,
        "head_tilt_joint = 0.4",
        "head_tilt_joint = 0.4\nfinger_left_joint = 0.02",
    );
    // right_wrist_camera in arm_right_6_link at q7 = 0: 4 cm to link 7, 3 cm to the
    // sensor (turned π about x), then the camera's own offset.
    profile
        + r#"
[[frames]]
name = "forearm_camera"
parent = "arm_right_6_link"
xyz = [0.0, -0.07, -0.10]
rpy = [-0.25, 3.14159265359, 0.0]
"#
}

#[test]
fn a_robot_with_urdf_corners_harvests_the_clear_view() {
    let dir = Scratch::new("urdf-corners");
    let urdf = dir.0.join("corner.urdf");
    std::fs::write(&urdf, corner_urdf()).unwrap();
    let profile = dir.0.join("corner.toml");
    std::fs::write(&profile, corner_profile(&urdf)).unwrap();
    let scenario =
        std::fs::read_to_string(Path::new(CLONE).join("scenarios/clear_view.toml")).unwrap();
    let scenario = format!("robot = {:?}\n{scenario}", profile.display().to_string());
    let path = dir.0.join("corner_clear_view.toml");
    std::fs::write(&path, &scenario).unwrap();
    let scenario = Scenario::load(&path).unwrap();
    let mut sim = ClosedLoop::new(&scenario).unwrap();
    // The mimic finger is frozen at −1 × its leader's 2 cm: 4 cm between the fingers.
    let truth = sim.truth();
    let (left_body, left) = truth.fused_link("finger_left").expect("left finger");
    let (right_body, right) = truth.fused_link("finger_right").expect("right finger");
    assert_eq!(left_body, right_body, "both fingers ride in the tool");
    let gap_m = (left.translation.vector - right.translation.vector).norm();
    assert!((gap_m - 0.04).abs() < 1e-9, "fingers {gap_m} m apart");
    let mut modes = vec![];
    let mut roll_rad = (f64::INFINITY, f64::NEG_INFINITY);
    let mut watch = EachTick::new(|_, r| {
        if modes.last() != Some(&r.mode) {
            modes.push(r.mode);
        }
        assert!(r.q.iter().all(|q| q.is_finite()), "q {:?}", r.q);
        assert!(r.qdot.iter().all(|v| v.is_finite()), "q̇ {:?}", r.qdot);
        let roll = r.q[8];
        roll_rad = (roll_rad.0.min(roll), roll_rad.1.max(roll));
    });
    let summary = vinebench::run::judged(&mut sim, &scenario.judge, &mut [&mut watch]).unwrap();
    let failures = summary.failures(&scenario.expect, &scenario.judge);
    assert!(failures.is_empty(), "{failures:?}\n{}", summary.table());
    assert_eq!(modes, vec![Mode::Autonomous]);
    eprintln!(
        "wrist roll between {:.3} and {:.3} rad",
        roll_rad.0, roll_rad.1
    );
}
