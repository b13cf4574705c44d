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

/// What pushing the tool into the wall for 2 s read.
struct Push {
    /// The largest tick reading less the tool's weight, N.
    peak_n: f64,
    /// Its mean over the last second, N.
    last_second_mean_n: f64,
    /// Physics steps the limit overrode the command.
    limited_steps: u64,
}

/// The robot with a fixed box 1 cm above the tool, and a command that lifts the torso
/// (and the tool) into it at 5 cm/s for 2 s.
fn push_into_a_wall(force_limit_n: f64) -> Push {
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
    let (mut peak_n, mut last_second_n) = (0.0_f64, 0.0);
    robot.set_command(&qdot);
    for tick in 0..200 {
        for _ in 0..4 {
            robot.actuate(&mut w, DT);
            w.step();
            sensor.sample(&w, &tool);
        }
        let push = (sensor.read(0.01).linear().norm() - weight).abs();
        peak_n = peak_n.max(push);
        if tick >= 100 {
            last_second_n += push / 100.0;
        }
    }
    Push {
        peak_n,
        last_second_mean_n: last_second_n,
        limited_steps: robot.force_limited_steps(),
    }
}

#[test]
fn the_force_limit_keeps_a_push_into_a_wall_near_it() {
    let limited = push_into_a_wall(150.0);
    let unlimited = push_into_a_wall(0.0);
    eprintln!(
        "peak push {:.0} N with a 150 N limit (last second {:.0} N, {} steps backing off), {:.0} N without (last second {:.0} N)",
        limited.peak_n,
        limited.last_second_mean_n,
        limited.limited_steps,
        unlimited.peak_n,
        unlimited.last_second_mean_n
    );
    assert!(limited.limited_steps > 0, "the limit never engaged");
    // It overshoots by what one step's motion adds, and then, with the command still
    // pushing, cycles between half the limit and the limit.
    assert!(
        limited.peak_n < 300.0,
        "{} N with the limit",
        limited.peak_n
    );
    assert!(
        limited.last_second_mean_n < 180.0,
        "{} N on average",
        limited.last_second_mean_n
    );
    assert!(
        unlimited.last_second_mean_n > 1000.0,
        "{} N without: the wall was not reached?",
        unlimited.last_second_mean_n
    );
}
