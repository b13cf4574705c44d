//! The emulated F/T sensor: at rest it weighs the tool (and compensation removes it at
//! any pose); a known 10 N force applied at the TCP reads back within 2 % after
//! settling, with the documented sign convention.

use nalgebra::{DVector, Vector3};
use rapier3d::prelude::*;
use vinebench_controller::ft::{external_wrench_at_tcp, Payload};
use vinebench_controller::spatial::Wrench;
use vinebench_sim::adapter::to_vec;
use vinebench_sim::sensors::ft::{FtNoise, FtSensor};
use vinebench_sim::world::robot::SimRobot;

mod common;

const DT: f64 = 0.001;

fn setup(initial: &[(&str, f64)]) -> (PhysicsWorld, SimRobot) {
    common::robot_alone(DT, |config| {
        config.initial_positions = initial.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    })
}

/// Runs `ticks` control ticks of 10 substeps, applying `force_w` at the TCP, and
/// returns the last noiseless reading.
fn settle(
    w: &mut PhysicsWorld,
    robot: &mut SimRobot,
    force_w: Vector3<f64>,
    ticks: usize,
) -> Wrench {
    let tool = robot.tool().unwrap().clone();
    let mut sensor = FtSensor::new(
        FtNoise {
            force_noise_n: 0.0,
            torque_noise_nm: 0.0,
            ..FtNoise::default()
        },
        1,
    );
    let mut reading = Wrench::zeros();
    for _ in 0..ticks {
        for _ in 0..10 {
            robot.actuate(w, DT);
            let tcp = robot.frame_pose(w, "right_tcp").unwrap().translation.vector;
            let body = &mut w.bodies[tool.body];
            body.reset_forces(true);
            body.reset_torques(true);
            body.add_force_at_point(to_vec(&force_w), to_vec(&tcp), true);
            w.step();
            sensor.sample(w, &tool);
        }
        reading = sensor.read(0.01);
    }
    reading
}

#[test]
fn at_rest_the_sensor_weighs_the_tool_and_compensation_removes_it() {
    for pose in [
        vec![("arm_right_2_joint", 0.0)],
        vec![
            ("arm_right_2_joint", 1.2),
            ("arm_right_4_joint", 0.8),
            ("arm_right_6_joint", -0.5),
        ],
        vec![
            ("torso_yaw_joint", 0.4),
            ("arm_right_1_joint", 1.5),
            ("arm_right_5_joint", 1.0),
            ("arm_right_6_joint", 0.9),
        ],
    ] {
        let (mut w, mut robot) = setup(&pose);
        robot.set_command(&DVector::zeros(9));
        let reading = settle(&mut w, &mut robot, Vector3::zeros(), 50);
        let tool = robot.tool().unwrap();
        let x_ws = robot.sensor_pose(&w).unwrap();
        let g = Vector3::new(0.0, 0.0, -9.81);
        let weight_s = x_ws.rotation.inverse() * (g * tool.mass_kg);
        let force = reading.fixed_rows::<3>(0).into_owned();
        assert!(
            (force - weight_s).norm() < 0.01 * weight_s.norm(),
            "{pose:?}: reads {force:?}, weight {weight_s:?}"
        );
        let x_we = robot.frame_pose(&w, "right_tcp").unwrap();
        let payload = Payload {
            mass_kg: tool.mass_kg,
            com_s: tool.com_in_sensor,
        };
        let h = external_wrench_at_tcp(&reading, &x_ws, &x_we, &payload, &g);
        assert!(
            h.fixed_rows::<3>(0).norm() < 0.02 && h.fixed_rows::<3>(3).norm() < 0.005,
            "{pose:?}: compensated {h:?}"
        );
    }
}

#[test]
fn a_ten_newton_push_at_the_tcp_reads_back_within_two_percent() {
    let (mut w, mut robot) = setup(&[("arm_right_2_joint", 1.0), ("arm_right_4_joint", 1.0)]);
    robot.set_command(&DVector::zeros(9));
    let g = Vector3::new(0.0, 0.0, -9.81);
    for push in [
        Vector3::new(10.0, 0.0, 0.0),
        Vector3::new(0.0, -6.0, 8.0),
        Vector3::new(0.0, 0.0, -10.0),
    ] {
        let reading = settle(&mut w, &mut robot, push, 60);
        let tool = robot.tool().unwrap();
        let (x_ws, x_we) = (
            robot.sensor_pose(&w).unwrap(),
            robot.frame_pose(&w, "right_tcp").unwrap(),
        );
        let payload = Payload {
            mass_kg: tool.mass_kg,
            com_s: tool.com_in_sensor,
        };
        let h = external_wrench_at_tcp(&reading, &x_ws, &x_we, &payload, &g);
        let f = h.fixed_rows::<3>(0).into_owned();
        eprintln!(
            "push {:?}: compensated force error {:.3} %",
            push.as_slice(),
            (f - push).norm() / push.norm() * 100.0
        );
        assert!(
            (f - push).norm() < 0.02 * push.norm(),
            "push {push:?} read {f:?}"
        );
        let moment = h.fixed_rows::<3>(3).into_owned();
        assert!(moment.norm() < 0.02, "moment at the TCP {moment:?}");
    }
}
