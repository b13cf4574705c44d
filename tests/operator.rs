//! The goal-directed operator, over seeds: in the paper's experiment 1 the person finds a
//! viewpoint that shows the peduncle within their patience (the teleoperation episode
//! ends with the wrist camera finding the cut point) in at least 95 % of seeds; and the
//! on-board offset, with the person differing from the estimator's model, stays within
//! a few centimetres of the hand's true displacement (RMS printed for the note).

use std::path::PathBuf;

use vinebench::closed_loop::ClosedLoop;
use vinebench::record::EachTick;
use vinebench::run::judged;
use vinebench::scenario::Scenario;
use vinebench_controller::supervisor::{EventKind, Mode};

#[test]
fn the_operator_reveals_the_peduncle_in_experiment_1_at_95_percent_of_seeds() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/teleoperation.toml");
    let seeds: Vec<u64> = (1..=20).collect();
    let outcomes: Vec<(u64, bool, f64)> = std::thread::scope(|scope| {
        let handles: Vec<_> = seeds
            .chunks(10)
            .map(|chunk| {
                let path = path.clone();
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&seed| {
                            let mut scenario = Scenario::load(&path).unwrap();
                            scenario.meta.seed = seed;
                            let mut sim = ClosedLoop::new(&scenario).unwrap();
                            let mut revealed = false;
                            let mut mode = Mode::Autonomous;
                            let mut watch = EachTick::new(|_, r| {
                                for e in &r.events {
                                    if let EventKind::Query { success: true, .. } = e.kind {
                                        revealed |= mode == Mode::Teleoperation;
                                    }
                                }
                                mode = r.mode;
                            });
                            let summary =
                                judged(&mut sim, &scenario.judge, &mut [&mut watch]).unwrap();
                            (seed, revealed, summary.teleop_offset_error_rms_m)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let revealed = outcomes.iter().filter(|(_, r, _)| *r).count();
    let mut rms: Vec<f64> = outcomes.iter().map(|(_, _, e)| *e).collect();
    rms.sort_by(f64::total_cmp);
    eprintln!(
        "the operator revealed the peduncle in {revealed} of {} seeds; offset error RMS: \
         median {:.1} mm, worst {:.1} mm",
        outcomes.len(),
        rms[rms.len() / 2] * 1e3,
        rms[rms.len() - 1] * 1e3
    );
    for (seed, r, _) in &outcomes {
        if !r {
            eprintln!("  seed {seed}: not revealed");
        }
    }
    assert!(
        revealed * 100 >= 95 * outcomes.len(),
        "{revealed} of {}",
        outcomes.len()
    );
    // With the default mismatch (a few cm, a few degrees) and MEMS-grade IMUs the error
    // is centimetres, not decimetres.
    assert!(
        rms[rms.len() / 2] < 0.08,
        "median offset error {} m",
        rms[rms.len() / 2]
    );
}

/// The scripted policy stays available to replay the paper's experiment 1 exactly: the
/// operator makes the two listed moves, pressing after each, whatever the robot sees.
#[test]
fn the_scripted_operator_replays_its_moves() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/teleoperation.toml");
    let text = std::fs::read_to_string(&path).unwrap().replace(
        "policy = \"goal\"",
        "policy = \"script\"\nteleop = [\n  { wait_s = 1.0, move_m = [-0.06, 0.0, 0.0], over_s = 2.5 },\n  { wait_s = 1.0, move_m = [-0.06, 0.0, 0.0], over_s = 2.5 },\n]",
    );
    let scenario = Scenario::parse(&text, &path).unwrap();
    let mut sim = ClosedLoop::new(&scenario).unwrap();
    let mut last_true = nalgebra::Vector3::zeros();
    let mut watch = EachTick::new(|_, r| {
        if r.mode == Mode::Teleoperation {
            last_true = r.operator_offset_true;
        }
    });
    let summary = judged(&mut sim, &scenario.judge, &mut [&mut watch]).unwrap();
    // The autonomous query, then one per move (the second move's press reveals the stem
    // at this seed; a first-move reveal would stop the script there).
    let moves = summary.queries as f64 - 1.0;
    assert!((1.0..=2.0).contains(&moves), "{} queries", summary.queries);
    // West in the earth frame is the robot's +y (the person faces its front, 3° off):
    // 6 cm per move, within the tremor.
    assert!((last_true.y - 0.06 * moves).abs() < 0.01, "{last_true}");
    assert!(
        last_true.x.abs() < 0.012 && last_true.z.abs() < 0.01,
        "{last_true}"
    );
}
