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

/// A run stopped by its time limit says, for the bunch it worked on, where it was and
/// what it waited for; the joint lines of the summary name a joint of the chain.
#[test]
fn an_unfinished_bunch_says_where_the_run_stopped_and_what_was_pending() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/clear_view.toml");
    let mut scenario = Scenario::load(&path).unwrap();
    scenario.meta.duration_s = 5.0;
    let mut sim = ClosedLoop::new(&scenario).unwrap();
    let names = sim.model().joint_names().to_vec();
    let summary = vinebench::run::judged(&mut sim, &scenario.judge, &mut []).unwrap();
    match &summary.bunches[0] {
        vinebench::judge::BunchOutcome::Unfinished(reason) => {
            assert!(
                reason.starts_with("the time limit of 5 s was reached in phase ApproachView")
                    && reason.contains("(pending: the TCP to reach its waypoint, "),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
    let table = summary.table();
    let line = |key: &str| {
        table
            .lines()
            .find(|l| l.trim_start().starts_with(key))
            .unwrap_or_else(|| panic!("no `{key}` line in\n{table}"))
            .to_string()
    };
    for key in ["closest to a joint limit", "fastest joint command"] {
        let l = line(key);
        assert!(names.iter().any(|n| l.contains(n.as_str())), "{l}");
        assert!(l.contains(" at ") && l.ends_with(" s"), "{l}");
    }
    let at_limits = line("time at a joint limit");
    assert!(
        at_limits.contains("limit      0.00 s of 5.0"),
        "{at_limits}"
    );
    assert!(line("why:").contains("the time limit of 5 s"), "{table}");
}
