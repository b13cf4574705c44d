//! Helpers shared by the sim tests: placing the robot's TCP by inverse kinematics.
#![allow(dead_code)]

use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3};
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::linalg::JacobiSvd;
use vinebench_controller::model::RobotModel;
use vinebench_controller::spatial::orientation_error;
use vinebench_sim::scene::Scene;
use vinebench_sim::world::VineyardWorld;

/// Joint positions that put the TCP at `target` (W = B here), by damped Newton steps
/// on the controller's own kinematics from a few starting postures.
pub fn ik(scene: &Scene, target: &Isometry3<f64>) -> DVector<f64> {
    let model = RobotModel::from_urdf_file(&scene.robot.urdf, &scene.robot.chain).unwrap();
    let starts = [
        [0.2, 0.0, 1.2, 0.3, 0.0, 1.0, 0.0, -0.4, 0.0],
        [0.1, 0.0, 0.8, 0.0, 0.5, 1.6, -0.5, -0.8, 0.3],
        [0.25, 0.3, 1.5, 0.2, -0.5, 1.2, 0.5, 0.3, 0.0],
        [0.3, -0.3, 1.0, 0.5, 1.0, 0.6, -1.0, 0.5, -0.5],
    ];
    let mut best = (f64::INFINITY, DVector::zeros(9));
    for start in starts {
        let mut q = DVector::from_row_slice(&start);
        for _ in 0..300 {
            let k = Kinematics::new(&model, &q).unwrap();
            let x = k.x_be();
            let mut e = DVector::zeros(6);
            e.rows_mut(0, 3)
                .copy_from(&(target.translation.vector - x.translation.vector));
            e.rows_mut(3, 3)
                .copy_from(&(-2.0 * orientation_error(&x.rotation, &target.rotation)));
            let j = nalgebra::DMatrix::from_column_slice(6, 9, k.j_be().as_slice());
            q += JacobiSvd::new(&j).solve(&(e * 0.5), 1e-6);
            for (i, l) in model.limits().iter().enumerate() {
                q[i] = q[i].clamp(l.position_min + 1e-3, l.position_max - 1e-3);
            }
        }
        let x = *Kinematics::new(&model, &q).unwrap().x_be();
        let err = (x.translation.vector - target.translation.vector).norm()
            + x.rotation.angle_to(&target.rotation);
        if err < best.0 {
            best = (err, q);
        }
    }
    assert!(
        best.0 < 1e-4,
        "IK did not reach {target:?} (error {})",
        best.0
    );
    best.1
}

/// The tool pointing along `yaw` (0: +x) with its thin side (y) vertical, TCP at `p`.
pub fn approach_yaw(p: Vector3<f64>, yaw: f64) -> Isometry3<f64> {
    let half_pi = std::f64::consts::FRAC_PI_2;
    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), half_pi)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), half_pi);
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
