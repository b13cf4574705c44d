//! A third-party URDF (TIAGo++: 220 joints, package:// STL/DAE meshes) loads into the
//! simulator with its meshes resolved on the package path; a missing mesh is an error
//! naming the mesh and its link; the operator's hand pushes the tool with a bounded
//! force that the wrist sensor feels.

#[path = "../../tests/support/external.rs"]
mod external;

mod common;

use nalgebra::{DVector, Isometry3, Vector3};
use rapier3d::prelude::*;
use vinebench_controller::ft::external_wrench_at_tcp;
use vinebench_controller::model::ChainSpec;
use vinebench_sim::operator::hand::{Hand, HandParams};
use vinebench_sim::scene::Scene;
use vinebench_sim::world::robot::{HeadChain, RobotConfig, SimRobot};
use vinebench_sim::SimError;

fn example_robot_data() -> Option<std::path::PathBuf> {
    let dir = std::path::PathBuf::from(std::env::var_os("VINEBENCH_EXAMPLE_ROBOT_DATA")?);
    dir.join("robots").is_dir().then_some(dir)
}

/// example-robot-data's folder, or None after reporting it missing (SKIPPED, or a
/// failure when external tools are required).
fn example_robot_data_or_skip() -> Option<std::path::PathBuf> {
    let found = example_robot_data();
    if found.is_none() {
        external::missing(
            "example-robot-data",
            "set VINEBENCH_EXAMPLE_ROBOT_DATA to its share/example-robot-data",
        );
    }
    found
}

fn tiago_config(erd: &std::path::Path) -> RobotConfig {
    RobotConfig {
        urdf: erd.join("robots/tiago_description/robots/tiago_dual.urdf"),
        // URIs read package://example-robot-data/…: the folder that holds the package.
        package_path: vec![erd.parent().unwrap().to_path_buf()],
        chain: ChainSpec {
            base_link: "base_footprint".into(),
            tip_link: "arm_right_tool_link".into(),
            joints: std::iter::once("torso_lift_joint".to_string())
                .chain((1..=7).map(|i| format!("arm_right_{i}_joint")))
                .collect(),
        },
        tool_root_link: None,
        ft_sensor_frame: "wrist_right_ft_link".into(),
        head: HeadChain {
            base_link: "torso_lift_link".into(),
            joints: vec!["head_1_joint".into(), "head_2_joint".into()],
        },
        initial_positions: [("arm_right_4_joint".to_string(), 1.0)]
            .into_iter()
            .collect(),
        ..RobotConfig::default()
    }
}

#[test]
fn tiago_dual_loads_with_its_meshes_and_moves() {
    let Some(erd) = example_robot_data_or_skip() else {
        return;
    };
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    world.integration_parameters.dt = 0.001;
    world.integration_parameters.num_solver_iterations = 1;
    let mut robot =
        SimRobot::build(&mut world, &tiago_config(&erd), &Isometry3::identity()).unwrap();
    let colliders = world.colliders.len();
    eprintln!(
        "TIAGo++: {} bodies after fusion, {colliders} colliders",
        robot.body_count()
    );
    assert!(
        robot.body_count() < 20 && colliders > 10,
        "fused into few bodies with mesh colliders"
    );
    let mut qdot = DVector::zeros(8);
    qdot[2] = 0.5;
    robot.set_command(&qdot);
    let t = std::time::Instant::now();
    for _ in 0..1000 {
        robot.actuate(&mut world, 0.001);
        world.step();
    }
    eprintln!("1 s simulated in {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let (q, _) = robot.joint_state();
    assert!((q[2] - 0.5).abs() < 1e-3, "arm_right_2 moved to {}", q[2]);
}

/// TIAGo's whole Hey5 hand (palm, 33 finger joints frozen, the grasping frame) is one
/// tool body whose mass is the sum of its links' masses in the URDF.
#[test]
fn the_tiago_hand_is_one_tool_body_with_the_subtree_mass() {
    let Some(erd) = example_robot_data_or_skip() else {
        return;
    };
    let mut config = tiago_config(&erd);
    config.chain.tip_link = "hand_right_grasping_frame".into();
    config.tool_root_link = Some("wrist_right_ft_tool_link".into());
    let urdf = urdf_rs::read_file(&config.urdf).unwrap();
    let mut subtree = vec!["wrist_right_ft_tool_link".to_string()];
    let mut k = 0;
    while k < subtree.len() {
        let parent = subtree[k].clone();
        let children = urdf.joints.iter().filter(|j| j.parent.link == parent);
        subtree.extend(children.map(|j| j.child.link.clone()));
        k += 1;
    }
    let mass: f64 = urdf
        .links
        .iter()
        .filter(|l| subtree.contains(&l.name))
        .map(|l| l.inertial.mass.value)
        .sum();
    let mut world = PhysicsWorld::new();
    let robot = SimRobot::build(&mut world, &config, &Isometry3::identity()).unwrap();
    let tool = robot.tool().expect("a tool body");
    eprintln!(
        "Hey5: {} links, {:.4} kg, COM {:?} in the sensor frame",
        subtree.len(),
        tool.mass_kg,
        tool.com_in_sensor
    );
    assert!(subtree.len() > 30, "{} links", subtree.len());
    assert!(
        (tool.mass_kg - mass).abs() < 1e-9,
        "{} vs {mass}",
        tool.mass_kg
    );
    // The grasping frame (inside the hand) is posed with the arm, 13 cm past the palm.
    let tcp = robot
        .frame_pose(&world, "hand_right_grasping_frame")
        .unwrap();
    let sensor = robot.sensor_pose(&world).unwrap();
    let d = (tcp.translation.vector - sensor.translation.vector).norm();
    assert!(d > 0.1 && d < 0.2, "TCP {d} m from the sensor");
}

#[test]
fn a_missing_mesh_names_itself_and_its_link() {
    let Some(erd) = example_robot_data_or_skip() else {
        return;
    };
    // The same URDF naming a package that is on no search path (the real one is found
    // through VINEBENCH_EXAMPLE_ROBOT_DATA).
    let mut config = tiago_config(&erd);
    let text = std::fs::read_to_string(&config.urdf).unwrap().replace(
        "package://example-robot-data/",
        "package://example-robot-data-elsewhere/",
    );
    let urdf = std::env::temp_dir().join(format!("vinebench-missing-{}.urdf", std::process::id()));
    std::fs::write(&urdf, text).unwrap();
    config.urdf = urdf.clone();
    config.package_path = vec![std::env::temp_dir()];
    let mut world = PhysicsWorld::new();
    match SimRobot::build(&mut world, &config, &Isometry3::identity()) {
        Err(SimError::Urdf { problem, .. }) => {
            assert!(
                problem.contains("package://example-robot-data-elsewhere")
                    && problem.contains("link `"),
                "{problem}"
            );
        }
        other => panic!("expected a URDF error, got {:?}", other.map(|_| ())),
    }
    let _ = std::fs::remove_file(&urdf);
}

#[test]
fn the_hand_pushes_with_a_bounded_force_the_sensor_feels() {
    let mut scene = Scene::default();
    scene.bunch.clear();
    scene.sensors.ft.force_noise_n = 0.0;
    scene.sensors.ft.torque_noise_nm = 0.0;
    let tcp = Vector3::new(0.3, -0.3, 1.4);
    let mut w = common::world_with_tcp_at(&mut scene, &common::approach(tcp), 2);
    common::settle(&mut w, 10);
    // The robot holds still (kinematic); the hand pulls toward a point 20 cm away.
    let target = tcp + Vector3::new(0.0, 0.2, 0.0);
    let up = w.tool_up_axis();
    w.set_hand(Some(Hand::new(target, &HandParams::default(), up)));
    let payload = w.tool_payload();
    let mut felt = Vector3::zeros();
    for _ in 0..100 {
        w.step_tick();
        let (x_ws, x_we) = (
            w.truth().frame_pose("right_ft_sensor").unwrap(),
            w.truth().tcp_pose().unwrap(),
        );
        let h = external_wrench_at_tcp(
            &w.ft_reading(),
            &x_ws,
            &x_we,
            &payload,
            &Vector3::new(0.0, 0.0, -9.81),
        );
        felt = h.fixed_rows::<3>(0).into_owned();
        assert!(
            felt.norm() < 30.0 * 1.05,
            "a human pulls with at most 30 N, felt {}",
            felt.norm()
        );
    }
    // 300 N/m × 0.2 m saturates at 30 N, along +y.
    eprintln!("hand force felt at the TCP: {felt:?}");
    assert!(
        (felt - Vector3::new(0.0, 30.0, 0.0)).norm() < 0.5,
        "{felt:?}"
    );
}
