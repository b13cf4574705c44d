//! The control tick in each regime of the bench (box free, joints at bounds,
//! hand-guiding, teleoperation with camera centring): every tick is solved by the
//! exact path — no QP, no failure —, the active set is warm-started from the last tick
//! on most levels, and the same inputs give bit-identical commands.

#[path = "../benches/regimes/mod.rs"]
mod regimes;

use regimes::{model, run, Regime};
use vinebench_controller::hqp::solver::{LevelStatus, MinimumNorm};

#[test]
fn every_tick_of_every_regime_is_solved_by_the_exact_path() {
    let model = model();
    for regime in Regime::ALL {
        let (mut pinned, mut warm, mut levels, mut min_norm_qp) = (0, 0, 0, 0);
        run(&model, regime, |k, out, _| {
            let s = &out.solution;
            assert!(
                s.solved_exactly(),
                "{}: tick {k} not solved exactly: {:?} / {:?}",
                regime.name(),
                s.levels,
                s.min_norm
            );
            pinned += s
                .levels
                .iter()
                .filter(|l| !matches!(l.status, LevelStatus::ActiveSet { pinned_joints: 0 }))
                .count();
            warm += s.levels.iter().filter(|l| l.warm_started).count();
            levels += s.levels.len();
            min_norm_qp += usize::from(s.min_norm == MinimumNorm::ActiveSet);
        });
        eprintln!(
            "{}: {levels} levels, {pinned} with joints at bounds, {warm} warm-started, {min_norm_qp} min-norm by active set",
            regime.name()
        );
        let expect_levels = if regime == Regime::TeleopCentring {
            2
        } else {
            1
        };
        assert_eq!(levels, expect_levels * regime.ticks());
        match regime {
            Regime::BoxFree => assert_eq!(pinned, 0, "the slow reach keeps the box free"),
            _ => assert!(
                pinned > 20,
                "{}: only {pinned} levels at bounds",
                regime.name()
            ),
        }
        assert!(
            warm * 2 > levels,
            "{}: {warm} of {levels} warm",
            regime.name()
        );
    }
}

#[test]
fn the_same_inputs_give_bit_identical_commands() {
    let model = model();
    for regime in Regime::ALL {
        let mut first = Vec::new();
        run(&model, regime, |_, out, _| {
            first.push(out.solution.qdot.clone())
        });
        let mut k = 0;
        run(&model, regime, |_, out, _| {
            assert_eq!(
                out.solution.qdot.as_slice(),
                first[k].as_slice(),
                "{}: tick {k}",
                regime.name()
            );
            k += 1;
        });
    }
}
