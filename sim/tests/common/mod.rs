//! Helpers shared by the sim tests: placing the robot's TCP by inverse kinematics.
#![allow(dead_code)]

use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3};
use vinebench_controller::kinematics::inverse_kinematics;
use vinebench_sim::scene::Scene;
use vinebench_sim::world::VineyardWorld;

/// Joint positions that put the TCP at `target` (W = B here), from a few postures.
pub fn ik(scene: &Scene, target: &Isometry3<f64>) -> DVector<f64> {
    let model = scene.robot.model().unwrap();
    let starts: Vec<DVector<f64>> = [
        [0.2, 0.0, 1.2, 0.3, 0.0, 1.0, 0.0, -0.4, 0.0],
        [0.1, 0.0, 0.8, 0.0, 0.5, 1.6, -0.5, -0.8, 0.3],
        [0.25, 0.3, 1.5, 0.2, -0.5, 1.2, 0.5, 0.3, 0.0],
        [0.3, -0.3, 1.0, 0.5, 1.0, 0.6, -1.0, 0.5, -0.5],
    ]
    .iter()
    .map(|s| DVector::from_row_slice(s))
    .collect();
    let (q, residual) = inverse_kinematics(&model, target, &starts).unwrap();
    assert!(
        residual < 1e-4,
        "IK did not reach {target:?} (residual {residual})"
    );
    q
}

/// The tool pointing along `yaw` (0: +x) with its thin side (y) vertical, TCP at `p`.
pub fn approach_yaw(p: Vector3<f64>, yaw: f64) -> Isometry3<f64> {
    // The supervisor's harvesting orientation, turned by `yaw` about the vertical.
    let harvest = vinebench_controller::supervisor::SupervisorConfig::default().harvest_orientation;
    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * harvest;
    Isometry3::from_parts(Translation3::from(p), r)
}

/// The tool pointing forward (+x), TCP at `p`.
pub fn approach(p: Vector3<f64>) -> Isometry3<f64> {
    approach_yaw(p, 0.0)
}

/// A world whose robot starts with its TCP at `tcp`.
pub fn world_with_tcp_at(scene: &mut Scene, tcp: &Isometry3<f64>, seed: u64) -> VineyardWorld {
    let q = ik(scene, tcp);
    scene.robot.initial_positions = scene
        .robot
        .chain
        .joints
        .iter()
        .cloned()
        .zip(q.iter().copied())
        .collect();
    VineyardWorld::new(scene, seed).unwrap()
}

/// Holds still for `ticks` control ticks.
pub fn settle(w: &mut VineyardWorld, ticks: usize) {
    w.set_command(&DVector::zeros(9));
    for _ in 0..ticks {
        w.step_tick();
    }
}

/// A physics world with gravity, time step `dt_s` and a scene's default solver
/// iterations, holding our robot configured by `configure` at base pose identity.
pub fn robot_alone(
    dt_s: f64,
    configure: impl FnOnce(&mut vinebench_sim::world::robot::RobotConfig),
) -> (
    rapier3d::prelude::PhysicsWorld,
    vinebench_sim::world::robot::SimRobot,
) {
    use rapier3d::prelude::*;
    use vinebench_sim::world::robot::{RobotConfig, SimRobot};
    let mut w = PhysicsWorld::new();
    w.gravity = Vector::new(0.0, 0.0, -9.81);
    w.integration_parameters.dt = dt_s as Real;
    w.integration_parameters.num_solver_iterations =
        vinebench_sim::scene::PhysicsSpec::default().solver_iterations;
    let urdf = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../assets/robot/vinebench_dual_arm.urdf");
    let mut config = RobotConfig::vinebench(urdf);
    configure(&mut config);
    let robot = SimRobot::build(&mut w, &config, &Isometry3::identity()).unwrap();
    (w, robot)
}
