//! The robot controller's force limit (`RobotConfig::force_limit_n`): a command that
//! drives the tool into a fixed obstacle meets a kinematic arm's infinite stiffness,
//! and the contact reaches kilonewtons; with the limit, the arm backs the tool off
//! once the push exceeds it (measured: 201 N peak with a 150 N limit, 5.2 kN without).

use nalgebra::{DVector, Vector3};
use rapier3d::prelude::*;
use vinebench_sim::adapter::to_vec;
use vinebench_sim::sensors::ft::{FtNoise, FtSensor};

mod common;

/// A physics step near contact in a scene's default physics (10 ms ticks, 4 steps).
const DT: f64 = 0.0025;

/// The robot with a fixed box 1 cm ahead of where the command below moves the TCP;
/// the command pushes the tool into it for 2 s. Returns the largest tick reading, N,
/// and the steps the limit overrode the command.
fn push_into_a_wall(force_limit_n: f64) -> (f64, u64) {
    let (mut w, mut robot) = common::robot_alone(DT, |config| {
        config.force_limit_n = force_limit_n;
        config.initial_positions = [("arm_right_2_joint", 0.9), ("arm_right_4_joint", 1.2)]
            .map(|(n, v)| (n.to_string(), v))
            .into();
    });
    // The torso lifts the tool at 5 cm/s: a box 1 cm above the tool's top.
    let mut qdot = DVector::zeros(robot.joint_state().0.len());
    qdot[0] = 0.05;
    let tool = robot.tool().unwrap().clone();
    let aabb = w
        .colliders
        .iter()
        .filter(|(_, c)| c.parent() == Some(tool.body))
        .fold(None::<Aabb>, |acc, (_, c)| {
            Some(acc.map_or(c.compute_aabb(), |a| a.merged(&c.compute_aabb())))
        })
        .unwrap();
    let centre = aabb.center();
    let top = aabb.maxs.z as f64;
    let wall = ColliderBuilder::cuboid(0.3, 0.3, 0.02)
        .translation(to_vec(&Vector3::new(
            centre.x as f64,
            centre.y as f64,
            top + 0.01 + 0.02,
        )))
        .build();
    w.colliders.insert(wall);
    let mut sensor = FtSensor::new(
        FtNoise {
            force_noise_n: 0.0,
            torque_noise_nm: 0.0,
            ..FtNoise::default()
        },
        1,
    );
    let weight = 9.81 * tool.mass_kg;
    let mut peak: f64 = 0.0;
    robot.set_command(&qdot);
    for _ in 0..200 {
        for _ in 0..4 {
            robot.actuate(&mut w, DT);
            w.step();
            sensor.sample(&w, &tool);
        }
        let reading = sensor.read(0.01).linear();
        peak = peak.max((reading.norm() - weight).abs());
    }
    (peak, robot.force_limited_steps())
}

#[test]
fn the_force_limit_keeps_a_push_into_a_wall_near_it() {
    let (limited, steps) = push_into_a_wall(150.0);
    let (unlimited, none) = push_into_a_wall(0.0);
    eprintln!("peak push {limited:.0} N with a 150 N limit ({steps} steps backing off), {unlimited:.0} N without");
    assert_eq!(none, 0);
    assert!(steps > 0, "the limit never engaged");
    assert!(limited < 300.0, "{limited} N with the limit");
    assert!(
        unlimited > 1000.0,
        "{unlimited} N without: the wall was not reached?"
    );
}
