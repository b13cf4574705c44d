//! HQP invariants: strict priority (a level's residual is the same with or without the
//! levels below it), level-1 bounds always hold, a cached solver gives the same answer
//! as a fresh one, and an unsolvable level comes back as a value with a safe command.

mod common;

use clarabel::solver::SolverStatus;
use common::Rng;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use vinebench_controller::hqp::solver::{
    HqpSettings, HqpSolution, HqpSolver, LevelFailure, LevelStatus, MinimumNorm,
};
use vinebench_controller::hqp::{JointBox, Level, Rows, Stack};

/// A random stack: 3–9 joints, 1–4 levels of 1–7 rows mixing equalities, two-sided,
/// one-sided and free inequalities, targets large enough that levels conflict with
/// each other and with the box, and sometimes a box that excludes q̇ = 0.
fn random_stack(seed: u64) -> Stack {
    let mut rng = Rng(seed);
    let n = 3 + (rng.next_f64() * 7.0) as usize;
    let lower = DVector::from_fn(n, |_, _| -rng.uniform(0.05, 2.0));
    let upper = DVector::from_fn(n, |_, _| rng.uniform(0.05, 2.0));
    let mut joint_box = JointBox { lower, upper };
    if rng.next_f64() < 0.2 {
        // A joint out of its range: the barrier forces it back (box excludes zero).
        let j = (rng.next_f64() * n as f64) as usize;
        joint_box.lower[j] = 0.3;
        joint_box.upper[j] = 0.5;
    }
    let levels = (0..1 + (rng.next_f64() * 4.0) as usize)
        .map(|l| {
            let m = 1 + (rng.next_f64() * 7.0) as usize;
            let jacobian = DMatrix::from_fn(m, n, |_, _| rng.uniform(-1.0, 1.0));
            let mut lo = DVector::zeros(m);
            let mut up = DVector::zeros(m);
            for r in 0..m {
                let t = rng.uniform(-3.0, 3.0);
                match (rng.next_f64() * 4.0) as usize {
                    0 | 1 => (lo[r], up[r]) = (t, t),
                    2 => (lo[r], up[r]) = (t, t + rng.uniform(0.0, 1.0)),
                    _ if rng.next_f64() < 0.5 => (lo[r], up[r]) = (t, f64::INFINITY),
                    _ => (lo[r], up[r]) = (f64::NEG_INFINITY, t),
                }
            }
            let weight = DVector::from_fn(m, |_, _| rng.uniform(0.1, 10.0));
            Level::new(
                format!("level {}", l + 2),
                Rows::inequality(jacobian, lo, up, weight),
            )
        })
        .collect();
    Stack { joint_box, levels }
}

/// A fixed seed: CI runs the same cases every time (set PROPTEST_CASES to explore more;
/// PROPTEST_RNG_SEED to explore others).
fn config(cases: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(cases);
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20261212);
    ProptestConfig {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..ProptestConfig::default()
    }
}

fn solve(stack: &Stack) -> HqpSolution {
    HqpSolver::new(HqpSettings::default())
        .solve(stack)
        .expect("valid stack")
}

/// The same cascade with Clarabel on every level: the reference.
fn reference(stack: &Stack) -> HqpSolution {
    HqpSolver::new(HqpSettings {
        active_set: false,
        ..HqpSettings::default()
    })
    .solve(stack)
    .expect("valid stack")
}

/// The active set's answer agrees with Clarabel's within the tolerances of
/// `closed_form_and_qp_agree`: the same slack cost on every level, the same command norm
/// and nearly the same command. Where the two differ by more on some level, either the
/// exact method is the better one there (Clarabel stops at its gap tolerance: on nearly
/// degenerate levels it can miss a tiny optimum by more than 0.1 %), or Clarabel already
/// missed a higher level's optimum (by less than the tolerance, but by more than
/// round-off), which loosens every level below for it. The levels below such a
/// difference are not compared (their feasible sets differ; strict priority of the
/// active set's own cascade is a property test of its own).
fn assert_agrees_with_clarabel(stack: &Stack) -> std::result::Result<(), TestCaseError> {
    let exact = solve(stack);
    prop_assert!(
        exact.solved_exactly(),
        "not by the active set: {:?} {:?}",
        exact.levels,
        exact.min_norm
    );
    prop_assert!(stack.joint_box.contains(&exact.qdot, 1e-12));
    let qp = reference(stack);
    if !qp.ok() {
        // The reference itself gave up (an interior point on a degenerate stack: about
        // one in 4 000 degenerate stacks); strict priority is checked separately.
        return Ok(());
    }
    // Whether Clarabel's cost exceeded the exact optimum on a level above.
    let mut clarabel_missed_above = false;
    for level in &stack.levels {
        let (a, b) = (
            level.rows.violation_cost(&exact.qdot),
            level.rows.violation_cost(&qp.qdot),
        );
        if (a - b).abs() <= 1e-8 + 1e-3 * a.max(b) {
            clarabel_missed_above |= a < b - 1e-12 * (1.0 + b);
            continue;
        }
        prop_assert!(
            a < b || clarabel_missed_above,
            "{}: {a} (active set) vs {b} (Clarabel)",
            level.name
        );
        return Ok(());
    }
    let (na, nb) = (exact.qdot.norm(), qp.qdot.norm());
    prop_assert!((na - nb).abs() <= 1e-3 * (1.0 + nb), "norms {na} vs {nb}");
    prop_assert!(
        (&exact.qdot - &qp.qdot).amax() < 1e-2,
        "{} vs {}",
        exact.qdot,
        qp.qdot
    );
    Ok(())
}

proptest! {
    #![proptest_config(config(300))]

    /// For every level k, its weighted violation under the full stack's command equals
    /// its violation when levels below k are absent (within solver tolerance), and the
    /// command always lies in the joint box.
    #[test]
    fn lower_levels_never_change_a_higher_levels_residual(seed in any::<u64>()) {
        let stack = random_stack(seed);
        let full = solve(&stack);
        prop_assert!(full.ok(), "full stack: {:?}", full.levels);
        prop_assert!(full.solved_exactly(), "not by the active set: {:?} {:?}", full.levels, full.min_norm);
        prop_assert!(stack.joint_box.contains(&full.qdot, 1e-12));
        for k in 1..=stack.levels.len() {
            let truncated = solve(&stack.truncated(k));
            prop_assert!(truncated.ok(), "stack of {k}: {:?}", truncated.levels);
            prop_assert!(truncated.solved_exactly(), "stack of {k}: {:?}", truncated.levels);
            prop_assert!(stack.joint_box.contains(&truncated.qdot, 1e-12));
            let rows = &stack.levels[k - 1].rows;
            let alone = rows.violation_cost(&truncated.qdot);
            let under_lower_levels = rows.violation_cost(&full.qdot);
            prop_assert!(
                (alone - under_lower_levels).abs() <= 1e-6 * (1.0 + alone),
                "level {k}: residual {alone} alone, {under_lower_levels} with the levels below"
            );
        }
    }
}

proptest! {
    #![proptest_config(config(300))]

    /// The exact active-set solver of all-equality levels and Clarabel agree: same
    /// command (within solver tolerance) whether the active set is tried or every level
    /// is a QP.
    #[test]
    fn closed_form_and_qp_agree(seed in any::<u64>()) {
        let stack = equality_stack(seed);
        let with = solve(&stack);
        let without = reference(&stack);
        prop_assert!(with.ok() && without.ok());
        prop_assert!(with.solved_exactly(), "{:?} {:?}", with.levels, with.min_norm);
        // The same optimum on every level and the same (minimal) command norm, within
        // what Clarabel's tolerance allows. Loosely: where a level's optimum is nearly
        // degenerate (a many-row level pinning joints at bounds, costs below Clarabel's
        // 1e-9 gap tolerance), Clarabel's small error there moves the next levels'
        // feasible set; over 18 000 random stacks the worst gap seen was 1.6e-4
        // relative, on a level below such a one.
        for level in &stack.levels {
            let (a, b) = (level.rows.violation_cost(&with.qdot), level.rows.violation_cost(&without.qdot));
            prop_assert!((a - b).abs() <= 1e-8 + 1e-3 * a.max(b), "{}: {a} vs {b}", level.name);
        }
        let (na, nb) = (with.qdot.norm(), without.qdot.norm());
        prop_assert!((na - nb).abs() <= 1e-3 * (1.0 + nb), "norms {na} vs {nb}");
        prop_assert!((&with.qdot - &without.qdot).amax() < 1e-2, "{} vs {}", with.qdot, without.qdot);
    }
}

proptest! {
    #![proptest_config(config(300))]

    /// On general random stacks (equalities, two- and one-sided inequalities, levels in
    /// conflict with each other and with the box) the active set and Clarabel agree.
    #[test]
    fn active_set_and_clarabel_agree_on_random_stacks(seed in any::<u64>()) {
        assert_agrees_with_clarabel(&random_stack(seed))?;
    }

    /// And on degenerate ones: redundant rows, rows at the box bounds with zero
    /// multipliers, rank-deficient tasks, pinned joints, infeasible levels.
    #[test]
    fn active_set_and_clarabel_agree_on_degenerate_stacks(seed in any::<u64>()) {
        assert_agrees_with_clarabel(&degenerate_stack(seed))?;
    }

    /// Degenerate stacks keep strict priority too.
    #[test]
    fn degenerate_stacks_keep_strict_priority(seed in any::<u64>()) {
        let stack = degenerate_stack(seed);
        let full = solve(&stack);
        prop_assert!(full.solved_exactly(), "{:?} {:?}", full.levels, full.min_norm);
        for k in 1..=stack.levels.len() {
            let truncated = solve(&stack.truncated(k));
            prop_assert!(truncated.solved_exactly(), "stack of {k}: {:?}", truncated.levels);
            let rows = &stack.levels[k - 1].rows;
            let (alone, under) = (rows.violation_cost(&truncated.qdot), rows.violation_cost(&full.qdot));
            prop_assert!(
                (alone - under).abs() <= 1e-6 * (1.0 + alone),
                "level {k}: residual {alone} alone, {under} with the levels below"
            );
        }
    }
}

/// A random stack made degenerate in every way the cascade meets (each with some
/// probability): a row repeated in its level, a higher level's row repeated below with
/// another target, unit rows whose target is exactly a box bound (optimum on the bound,
/// multiplier zero) as equalities and as inequalities touching the bound, a
/// rank-deficient Jacobian, a pinned joint (lower = upper), and far targets.
fn degenerate_stack(seed: u64) -> Stack {
    let mut rng = Rng(seed ^ 0x005e_ed0f_de6e);
    let mut stack = random_stack(seed);
    let n = stack.joint_box.dim();
    let pick = |rng: &mut Rng, k: usize| ((rng.next_f64() * k as f64) as usize).min(k - 1);
    if rng.next_f64() < 0.3 {
        let j = pick(&mut rng, n);
        let v = stack.joint_box.lower[j]
            .max(0.0)
            .min(stack.joint_box.upper[j]);
        stack.joint_box.lower[j] = v;
        stack.joint_box.upper[j] = v;
    }
    let levels = stack.levels.len();
    for l in 0..levels {
        let mut rows = stack.levels[l].rows.clone();
        if rng.next_f64() < 0.4 {
            // Rank-deficient: J = L R with rank < min(m, n).
            let (m, n) = rows.jacobian.shape();
            let rank = pick(&mut rng, m.min(n)).max(1);
            let left = DMatrix::from_fn(m, rank, |_, _| rng.uniform(-1.0, 1.0));
            let right = DMatrix::from_fn(rank, n, |_, _| rng.uniform(-1.0, 1.0));
            rows.jacobian = left * right;
        }
        if rng.next_f64() < 0.5 {
            // A repeated row (same bounds): redundant within the level.
            let r = pick(&mut rng, rows.dim());
            let dup = sub_rows(&rows, r);
            rows = rows.stacked(&dup);
        }
        if l > 0 && rng.next_f64() < 0.5 {
            // A higher level's row again, with another target: redundant across levels.
            let above = &stack.levels[pick(&mut rng, l)].rows;
            let mut dup = sub_rows(above, pick(&mut rng, above.dim()));
            let t = rng.uniform(-1.0, 1.0);
            dup.lower[0] = t;
            dup.upper[0] = t;
            rows = rows.stacked(&dup);
        }
        if rng.next_f64() < 0.6 {
            // Unit rows with targets on the box bounds.
            let j = pick(&mut rng, n);
            let (lo, up) = (stack.joint_box.lower[j], stack.joint_box.upper[j]);
            let mut unit = DMatrix::zeros(1, n);
            unit[(0, j)] = 1.0;
            let w = DVector::from_element(1, rng.uniform(0.1, 10.0));
            let row = match pick(&mut rng, 3) {
                0 => Rows::equality(unit, DVector::from_element(1, up), w),
                1 => Rows::inequality(
                    unit,
                    DVector::from_element(1, up),
                    DVector::from_element(1, f64::INFINITY),
                    w,
                ),
                _ => Rows::inequality(
                    unit,
                    DVector::from_element(1, f64::NEG_INFINITY),
                    DVector::from_element(1, lo),
                    w,
                ),
            };
            rows = rows.stacked(&row);
        }
        stack.levels[l].rows = rows;
    }
    stack
}

/// Row `r` of `rows` alone.
fn sub_rows(rows: &Rows, r: usize) -> Rows {
    Rows::inequality(
        rows.jacobian.rows(r, 1).into_owned(),
        DVector::from_element(1, rows.lower[r]),
        DVector::from_element(1, rows.upper[r]),
        DVector::from_element(1, rows.weight[r]),
    )
}

/// The same stack solved twice by fresh solvers gives bit-identical commands, and a
/// warm-started solver (which solved other stacks before) agrees with a fresh one.
#[test]
fn solving_is_deterministic_and_warm_starts_do_not_change_the_answer() {
    let mut warm = HqpSolver::new(HqpSettings::default());
    for seed in 0..200u64 {
        let stack = if seed % 2 == 0 {
            random_stack(seed / 2)
        } else {
            degenerate_stack(seed / 2)
        };
        let (a, b) = (solve(&stack), solve(&stack));
        assert_eq!(a.qdot.as_slice(), b.qdot.as_slice(), "seed {seed}");
        let w = warm.solve(&stack).unwrap();
        assert!(w.solved_exactly());
        assert!(
            (&w.qdot - &a.qdot).amax() < 1e-6,
            "seed {seed}: warm {} vs fresh {}",
            w.qdot,
            a.qdot
        );
    }
}

/// An all-equality random stack with small targets, so that the box binds only sometimes.
fn equality_stack(seed: u64) -> Stack {
    let mut stack = random_stack(seed);
    for level in &mut stack.levels {
        level.rows.upper = level
            .rows
            .lower
            .map(|v| if v.is_finite() { 0.2 * v } else { 0.0 });
        level.rows.lower = level.rows.upper.clone();
    }
    stack
}

/// The agreement tests above cover the active set's cases: on these stacks levels are
/// solved with no joint at a bound and with joints pinned at bounds, the minimum-norm
/// level in closed form and by the active set — and never by a QP.
#[test]
fn active_set_cases_are_exercised() {
    let (mut free, mut pinned, mut qp) = (0, 0, 0);
    let (mut closed_form, mut min_norm_active_set, mut unique, mut warm) = (0, 0, 0, 0);
    let mut solver = HqpSolver::new(HqpSettings::default());
    for seed in 0..600 {
        let stack = match seed % 3 {
            0 => equality_stack(seed),
            1 => random_stack(seed),
            _ => degenerate_stack(seed),
        };
        // Each stack twice in a row: the second solve starts from the first's active set.
        solver.solve(&stack).unwrap();
        let solution = solver.solve(&stack).unwrap();
        for level in &solution.levels {
            match level.status {
                LevelStatus::ActiveSet { pinned_joints: 0 } => free += 1,
                LevelStatus::ActiveSet { .. } => pinned += 1,
                _ => qp += 1,
            }
            warm += usize::from(level.warm_started);
        }
        match solution.min_norm {
            MinimumNorm::ClosedForm => closed_form += 1,
            MinimumNorm::ActiveSet => min_norm_active_set += 1,
            MinimumNorm::Unique => unique += 1,
            _ => qp += 1,
        }
    }
    eprintln!(
        "levels: {free} without pinned joints, {pinned} with, {warm} warm-started, {qp} not by \
         the active set; minimum norm: {closed_form} closed form, {min_norm_active_set} active set, \
         {unique} not needed (one minimiser)"
    );
    assert_eq!(qp, 0);
    assert!(free > 100 && pinned > 100, "free {free}, pinned {pinned}");
    assert!(closed_form > 25 && min_norm_active_set > 25 && unique > 100);
    assert!(warm > (free + pinned) / 2, "{warm} warm starts");
}

/// Re-solving with the cached (updated-in-place) solvers gives the fresh solvers' answer,
/// also after the numbers change and after the structure changes.
#[test]
fn cached_solvers_agree_with_fresh_ones() {
    let mut cached = HqpSolver::new(HqpSettings::default());
    for seed in 0..40u64 {
        let mut stack = random_stack(seed / 4); // same structure four times in a row
        for level in &mut stack.levels {
            level.rows.jacobian *= 1.0 + 0.1 * (seed % 4) as f64; // new numbers
        }
        let a = cached.solve(&stack).unwrap();
        let b = solve(&stack);
        assert!(
            (&a.qdot - &b.qdot).amax() < 1e-6,
            "seed {seed}: {} vs {}",
            a.qdot,
            b.qdot
        );
    }
}

/// An infeasible equality in level 2 is relaxed through its slack (the paper's eq. 3),
/// not reported as a failure; level 3 still gets the remaining freedom.
#[test]
fn conflicting_levels_are_relaxed_by_slack() {
    let n = 2;
    let joint_box = JointBox {
        lower: DVector::from_element(n, -1.0),
        upper: DVector::from_element(n, 1.0),
    };
    // Level 2 asks q̇₀ = 3 (beyond the box): best is q̇₀ = 1 with slack 2.
    let l2 = Rows::equality(
        DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
        DVector::from_element(1, 3.0),
        DVector::from_element(1, 1.0),
    );
    // Level 3 asks q̇₀ = −1 and q̇₁ = 0.5: only the second is compatible with level 2.
    let l3 = Rows::equality(
        DMatrix::identity(2, 2),
        DVector::from_vec(vec![-1.0, 0.5]),
        DVector::from_element(2, 1.0),
    );
    let stack = Stack {
        joint_box,
        levels: vec![Level::new("a", l2), Level::new("b", l3)],
    };
    let s = solve(&stack);
    assert!(s.ok());
    assert!(
        (s.qdot[0] - 1.0).abs() < 1e-6 && (s.qdot[1] - 0.5).abs() < 1e-6,
        "{:?}",
        s.qdot
    );
    assert!((s.levels[0].slack[0] - 2.0).abs() < 1e-6);
}

/// A level's report counts the joints it pinned at their box bounds, not the higher
/// levels' inequality rows it holds (the bound rows after the box's).
#[test]
fn pinned_joints_count_box_bounds_only() {
    let n = 2;
    let joint_box = JointBox {
        lower: DVector::from_element(n, -1.0),
        upper: DVector::from_element(n, 1.0),
    };
    // Level 2: q̇₀ + q̇₁ ≤ 0.5, met at the start; level 3 asks q̇₀ + q̇₁ = 1 and can only
    // reach the higher inequality's bound, inside the box.
    let sum = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    let at_most = Rows::inequality(
        sum.clone(),
        DVector::from_element(1, f64::NEG_INFINITY),
        DVector::from_element(1, 0.5),
        DVector::from_element(1, 1.0),
    );
    let wants = Rows::equality(
        sum,
        DVector::from_element(1, 1.0),
        DVector::from_element(1, 1.0),
    );
    let stack = Stack {
        joint_box,
        levels: vec![Level::new("at most", at_most), Level::new("wants", wants)],
    };
    let s = solve(&stack);
    assert!(s.solved_exactly(), "{:?}", s.levels);
    assert!((s.qdot.sum() - 0.5).abs() < 1e-9, "{}", s.qdot);
    assert!(s.qdot.amax() < 1.0 - 1e-9, "inside the box: {}", s.qdot);
    assert_eq!(
        s.levels[1].status,
        LevelStatus::ActiveSet { pinned_joints: 0 },
        "the held row is level 2's inequality, not a joint"
    );
}

/// A level the solver cannot finish is a value: its status says why, the levels below
/// are skipped, and the command is the safest one the box allows.
#[test]
fn a_failed_level_falls_back_to_the_safest_box_command() {
    let stack = random_stack(42);
    let mut solver = HqpSolver::new(HqpSettings {
        max_iterations: 1,
        active_set: false,
        ..HqpSettings::default()
    });
    let s = solver.solve(&stack).unwrap();
    assert_eq!(s.failed_level, Some(0));
    assert!(
        matches!(
            &s.levels[0].status,
            LevelStatus::Failed(LevelFailure::Solver(SolverStatus::MaxIterations))
        ),
        "{:?}",
        s.levels[0]
    );
    assert!(s.levels[1..]
        .iter()
        .all(|l| l.status == LevelStatus::Skipped));
    assert_eq!(s.qdot, stack.joint_box.safest());
    assert_eq!(
        s.levels[0].iterations, 1,
        "Clarabel's one iteration is reported"
    );
    assert!(!s.solved_exactly());
}

/// `solved_exactly` (what the 100 Hz path asserts) holds only when every level and the
/// minimum-norm selection were solved without a QP.
#[test]
fn solved_exactly_means_no_qp_anywhere() {
    let stack = random_stack(3);
    let exact = solve(&stack);
    assert!(
        exact.solved_exactly(),
        "{:?} {:?}",
        exact.levels,
        exact.min_norm
    );
    let qp = reference(&stack);
    assert!(qp.ok() && !qp.solved_exactly(), "Clarabel's levels are QPs");
    for min_norm in [
        MinimumNorm::Qp,
        MinimumNorm::NotRun,
        MinimumNorm::Failed(LevelFailure::NonFinite),
    ] {
        let s = HqpSolution {
            min_norm,
            ..exact.clone()
        };
        assert!(!s.solved_exactly(), "{:?}", s.min_norm);
    }
    for min_norm in [
        MinimumNorm::ClosedForm,
        MinimumNorm::ActiveSet,
        MinimumNorm::Unique,
    ] {
        let s = HqpSolution {
            min_norm,
            ..exact.clone()
        };
        assert!(s.solved_exactly(), "{:?}", s.min_norm);
    }
}

/// Malformed stacks (NaN, empty bounds, wrong sizes, non-positive weights) are errors.
#[test]
fn malformed_stacks_are_errors() {
    let good = random_stack(1);
    let mut solver = HqpSolver::new(HqpSettings::default());
    let mut nan = good.clone();
    nan.levels[0].rows.jacobian[(0, 0)] = f64::NAN;
    let mut empty = good.clone();
    empty.levels[0].rows.lower[0] = 1.0;
    empty.levels[0].rows.upper[0] = 0.0;
    let mut size = good.clone();
    size.levels[0].rows.weight = DVector::zeros(0);
    let mut weight = good.clone();
    weight.levels[0].rows.weight[0] = 0.0;
    let mut bad_box = good.clone();
    bad_box.joint_box.lower[0] = 1.0;
    bad_box.joint_box.upper[0] = -1.0;
    for (what, s) in [
        ("nan", nan),
        ("empty", empty),
        ("size", size),
        ("weight", weight),
        ("box", bad_box),
    ] {
        assert!(solver.solve(&s).is_err(), "{what} accepted");
    }
}
