//! The whole loop on the simulated vineyard (paper gains, K_P = 0): a bunch in clear
//! view is harvested in autonomous mode alone — detected by the head camera, its cut
//! point estimated by the wrist camera, grasped, cut and dropped into the container,
//! every outcome coming from physics and perception.

use vinebench_controller::supervisor::{EventKind, Mode, Phase, SupervisorConfig};
use vinebench_controller::tick::ControllerConfig;
use vinebench_sim::closed_loop::{ClosedLoop, LoopConfig, OperatorScript};
use vinebench_sim::perception::PerceptionSpec;
use vinebench_sim::scene::Scene;

fn config(scene: Scene) -> LoopConfig {
    LoopConfig {
        scene,
        controller: ControllerConfig::default(),
        supervisor: SupervisorConfig::default(),
        perception: PerceptionSpec::default(),
        operator: OperatorScript::default(),
        duration_s: 90.0,
        seed: 1,
    }
}

#[test]
fn clear_view_is_harvested_autonomously() {
    let mut scene = Scene::default();
    scene.robot.initial_positions = vec![
        ("torso_lift_joint".into(), 0.15),
        ("arm_right_2_joint".into(), 0.9),
        ("arm_right_4_joint".into(), 1.2),
    ];
    let mut run = ClosedLoop::new(config(scene)).unwrap();
    let mut modes = vec![];
    let mut harvested = 0;
    while !run.finished() {
        let r = run.step().unwrap();
        for e in &r.events {
            eprintln!("{:7.2} {:?} — {}", e.time_s, e.kind, e.reason);
            if matches!(e.kind, EventKind::Harvested(_)) {
                harvested += 1;
            }
        }
        if modes.last() != Some(&r.mode) {
            modes.push(r.mode);
        }
    }
    assert_eq!(modes, vec![Mode::Autonomous]);
    assert_eq!(harvested, 1);
    assert!(
        run.world().in_container(0),
        "the bunch lies in the container"
    );
    assert_eq!(
        run.step().map(|r| r.phase).unwrap_or(Phase::Done),
        Phase::Done
    );
}
