use nalgebra::DVector;
use vinebench_sim::scene::{Bunch, Leaf, PoseSpec, Scene};
use vinebench_sim::world::VineyardWorld;
fn time(scene: &Scene, label: &str) {
    let mut w = VineyardWorld::new(scene, 1).unwrap();
    let mut qdot = DVector::zeros(9);
    qdot[1] = 0.3;
    qdot[2] = 0.2;
    w.set_command(&qdot);
    for _ in 0..20 {
        w.step_tick();
    }
    let t = std::time::Instant::now();
    for _ in 0..200 {
        w.step_tick();
    }
    println!(
        "{label}: {:.3} ms/tick",
        t.elapsed().as_secs_f64() * 1e3 / 200.0
    );
}
fn main() {
    let full = {
        let mut s = Scene::default();
        s.bunch = (0..3)
            .map(|i| Bunch {
                attachment_m: [0.40, -0.45 + 0.15 * i as f64, 1.62],
                ..Bunch::default()
            })
            .collect();
        s.leaf = (0..10)
            .map(|i| Leaf {
                pose: PoseSpec {
                    xyz: [
                        0.30 + 0.08 * (i / 5) as f64,
                        -0.55 + 0.1 * (i % 5) as f64,
                        1.55,
                    ],
                    rpy: [0.0, 0.0, 1.57],
                },
                compliant: i % 2 == 0,
                ..Leaf::default()
            })
            .collect();
        s.robot.initial_positions = vec![
            ("torso_lift_joint".into(), 0.2),
            ("arm_right_2_joint".into(), 1.2),
            ("arm_right_4_joint".into(), 0.6),
        ];
        s
    };
    if std::env::var("ONLY").is_ok() {
        let mut w = VineyardWorld::new(&full, 1).unwrap();
        let mut q = DVector::zeros(9);
        q[1] = 0.3;
        q[2] = 0.2;
        w.set_command(&q);
        for _ in 0..1000 {
            w.step_tick();
        }
        return;
    }
    if std::env::var("STATIC").is_ok() {
        let mut a = full.clone();
        for l in &mut a.leaf {
            l.compliant = false;
        }
        time(&a, "static leaves");
        let mut a = full.clone();
        a.bunch.clear();
        time(&a, "leaves, no bunches");
        return;
    }
    let mut s = Scene::default();
    s.bunch = (0..3)
        .map(|i| Bunch {
            attachment_m: [0.40, -0.45 + 0.15 * i as f64, 1.62],
            ..Bunch::default()
        })
        .collect();
    s.leaf = (0..10)
        .map(|i| Leaf {
            pose: PoseSpec {
                xyz: [
                    0.30 + 0.08 * (i / 5) as f64,
                    -0.55 + 0.1 * (i % 5) as f64,
                    1.55,
                ],
                rpy: [0.0, 0.0, 1.57],
            },
            compliant: i % 2 == 0,
            ..Leaf::default()
        })
        .collect();
    s.robot.initial_positions = vec![
        ("torso_lift_joint".into(), 0.2),
        ("arm_right_2_joint".into(), 1.2),
        ("arm_right_4_joint".into(), 0.6),
    ];
    time(&s, "full");
    let mut a = s.clone();
    a.physics.solver_iterations = 1;
    time(&a, "1 solver iteration");
    let mut a = s.clone();
    a.physics.solver_iterations = 2;
    time(&a, "2 solver iterations");
    let mut a = s.clone();
    a.physics.dt_s = 0.002;
    a.physics.steps_per_tick = 5;
    time(&a, "2 ms x 5");
    let mut a = s.clone();
    a.leaf.clear();
    time(&a, "no leaves");
    let mut a = s.clone();
    a.bunch.clear();
    a.leaf.clear();
    time(&a, "robot only");
    let mut a = s.clone();
    a.bunch.clear();
    a.leaf.clear();
    a.robot.tool_link = None;
    time(&a, "robot only, no tool");
}
