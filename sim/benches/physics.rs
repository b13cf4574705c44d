//! The simulated vineyard's costs: one control tick of physics (10 ms of simulated time,
//! the robot moving among 3 bunches and 10 leaves), one peduncle visibility query, and
//! one 160×120 depth + segmentation frame.
//!
//! `cargo bench -p vinebench-sim --bench physics`

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::DVector;
use std::hint::black_box;
use vinebench_sim::perception::{Perception, PerceptionSpec};
use vinebench_sim::scene::{Bunch, Leaf, PoseSpec, Scene};
use vinebench_sim::sensors::camera::PinholeCamera;
use vinebench_sim::world::VineyardWorld;

/// Three bunches in a row under the pergola, ten leaves around them, robot arm raised.
fn scene() -> Scene {
    let mut scene = Scene::default();
    scene.bunch = (0..3)
        .map(|i| Bunch {
            name: format!("bunch{i}"),
            attachment_m: [0.40, -0.45 + 0.15 * i as f64, 1.62],
            ..Bunch::default()
        })
        .collect();
    scene.leaf = (0..10)
        .map(|i| {
            let (row, col) = (i / 5, i % 5);
            Leaf {
                name: format!("leaf{i}"),
                pose: PoseSpec {
                    xyz: [
                        0.30 + 0.08 * row as f64,
                        -0.55 + 0.1 * col as f64,
                        1.55 + 0.05 * row as f64,
                    ],
                    rpy: [0.0, 0.0, std::f64::consts::FRAC_PI_2 + 0.2 * col as f64],
                },
                compliant: i % 2 == 0,
                ..Leaf::default()
            }
        })
        .collect();
    scene.robot.initial_positions = vec![
        ("torso_lift_joint".into(), 0.2),
        ("arm_right_2_joint".into(), 1.2),
        ("arm_right_4_joint".into(), 0.6),
    ];
    scene
}

fn bench(c: &mut Criterion) {
    let scene = scene();
    let mut world = VineyardWorld::new(&scene, 1).unwrap();
    let ticks_per_sweep = 200;
    let mut k = 0usize;
    c.bench_function("physics tick (10 ms: robot, 3 bunches, 10 leaves)", |b| {
        b.iter(|| {
            // Sweep the arm back and forth so that it keeps brushing leaves.
            let phase = if (k / ticks_per_sweep) % 2 == 0 {
                1.0
            } else {
                -1.0
            };
            let mut qdot = DVector::zeros(9);
            qdot[1] = 0.3 * phase;
            qdot[2] = 0.2 * phase;
            world.set_command(&qdot);
            world.step_tick();
            k += 1;
            black_box(world.ft_reading()[0])
        })
    });
    let wrist = PinholeCamera::new(&scene.cameras.wrist);
    let perception = Perception::new(PerceptionSpec::default(), 1);
    c.bench_function("visibility query (16 rays on a peduncle)", |b| {
        b.iter(|| black_box(perception.peduncle_visibility(&world, &wrist, 1)))
    });
    let view = world.camera_view(&scene.cameras.wrist.frame).unwrap();
    c.bench_function("depth + segmentation frame 160x120", |b| {
        b.iter(|| black_box(wrist.render(&world.physics, &view)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
