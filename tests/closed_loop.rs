//! The whole loop on the simulated vineyard (paper gains, K_P = 0): a bunch in clear
//! view is harvested in autonomous mode alone — detected by the head camera, its cut
//! point estimated by the wrist camera, grasped, cut and dropped into the container,
//! every outcome coming from physics and perception. The scenario is built in code,
//! from the parameter structs' defaults.

use std::path::Path;

use vinebench::closed_loop::ClosedLoop;
use vinebench::scenario::{Scenario, ScenarioFile};
use vinebench_controller::supervisor::{EventKind, Mode, Phase};
use vinebench_sim::scene::Bunch;

#[test]
fn clear_view_is_harvested_autonomously() {
    let mut file = ScenarioFile::example();
    file.scenario.seed = 1;
    file.scenario.duration_s = 90.0;
    file.bunch = vec![Bunch::default()];
    file.leaf.clear();
    for (joint, q) in [
        ("torso_lift_joint", 0.15),
        ("arm_right_2_joint", 0.9),
        ("arm_right_4_joint", 1.2),
    ] {
        file.initial_positions.insert(joint.into(), q);
    }
    let scenario = Scenario::from_file(file, Path::new("in-code.toml")).unwrap();
    let mut run = ClosedLoop::new(&scenario).unwrap();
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
        run.truth().in_container(0),
        "the bunch lies in the container"
    );
    assert_eq!(
        run.step().map(|r| r.phase).unwrap_or(Phase::Done),
        Phase::Done
    );
}
