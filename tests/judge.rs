//! The judge sees what the controller commanded: a command that would take a joint past
//! its box within one tick fails the run (before any clamp of the plant), and so does a
//! failed HQP level unless the scenario allows it.

use std::path::PathBuf;

use vinebench::closed_loop::{ClosedLoop, TickRecord};
use vinebench::judge::{JudgeConfig, Summary};
use vinebench::scenario::Scenario;

/// Two seconds of a real run: its records, limits and tick.
fn records() -> (
    Vec<TickRecord>,
    Vec<vinebench_controller::model::JointLimits>,
    f64,
    Scenario,
) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/clear_view.toml");
    let scenario = Scenario::load(&path).unwrap();
    let mut sim = ClosedLoop::new(&scenario).unwrap();
    let records: Vec<TickRecord> = (0..200).map(|_| sim.step().unwrap()).collect();
    let limits = sim.model().limits().to_vec();
    (records, limits, scenario.scene.tick_s(), scenario)
}

fn judge(
    records: &[TickRecord],
    limits: &[vinebench_controller::model::JointLimits],
    tick_s: f64,
    judge: &JudgeConfig,
) -> Vec<String> {
    let mut summary = Summary::new("judged", 1);
    for r in records {
        summary.add(r, limits, tick_s, judge);
    }
    summary.failures(&Default::default(), judge)
}

#[test]
fn a_command_past_the_joint_box_fails_the_run() {
    let (mut records, limits, tick_s, scenario) = records();
    assert!(judge(&records, &limits, tick_s, &scenario.judge).is_empty());
    // The fastest joint sits a milliradian inside its upper bound, and the controller
    // commands it outward at half its speed limit: within one tick it would be past.
    let i = (0..limits.len())
        .max_by(|&a, &b| limits[a].velocity_max.total_cmp(&limits[b].velocity_max))
        .unwrap();
    let r = &mut records[150];
    r.q[i] = limits[i].position_max - 1e-3;
    r.qdot[i] = 0.5 * limits[i].velocity_max;
    assert!(r.q[i] + tick_s * r.qdot[i] > limits[i].position_max + 1e-4);
    let failures = judge(&records, &limits, tick_s, &scenario.judge);
    assert!(
        failures.iter().any(|f| f.contains("commanded a joint")),
        "{failures:?}"
    );
}

#[test]
fn a_failed_hqp_level_fails_the_run_unless_allowed() {
    let (mut records, limits, tick_s, scenario) = records();
    records[120].hqp_ok = false;
    let failures = judge(&records, &limits, tick_s, &scenario.judge);
    assert!(failures.iter().any(|f| f.contains("HQP")), "{failures:?}");
    let tolerant = JudgeConfig {
        hqp_failures_allowed: 1,
        ..scenario.judge.clone()
    };
    assert!(judge(&records, &limits, tick_s, &tolerant).is_empty());
}
