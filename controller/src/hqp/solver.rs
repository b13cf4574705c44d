//! The HQP cascade, solved level by level.
//!
//! By default every level is solved by the exact active-set method of
//! [`super::active_set`] (the 100 Hz path calls no general QP solver), warm-started
//! from the bounds the same level held at the previous tick. Each level keeps its
//! problem and the solve's storage from one tick to the next, refilled in place, so a
//! tick allocates only what it returns (the command and the level reports). With
//! [`HqpSettings::active_set`] off, every level goes to Clarabel (interior point)
//! instead: the reference the property tests compare against. One Clarabel solver is
//! kept per level; when the next tick's level has the same structure its numbers are
//! written into the existing solver.
//!
//! After the last level, a minimum-norm level picks the smallest command among its
//! optima (closed form in the usual case). A status other than solved never panics: the
//! level is reported as failed and the command falls back to the solution of the last
//! level that did solve — for level 2 that is [`JointBox::safest`], the smallest command
//! the joint box allows.

use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus};
use nalgebra::{DMatrix, DVector};

use super::active_set::{Scratch, Solved};
use super::assembly::{assemble, HigherLevels, LevelQp};
use super::level_problem::{LevelProblem, Shape};
use super::working_set::{Member, Side, WorkingSet};
use super::{JointBox, Rows, Stack};
use crate::error::Result;

pub use super::active_set::ActiveSetFailure;

/// Tuning of the cascade (the scenario file's `[controller.hqp]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct HqpSettings {
    /// Joint-velocity regularisation ε (Q_u = ε I). Small enough not to bias tracking
    /// (it costs ≈ ε/(w·σ²) relative error for slack weight w and singular value σ).
    pub regularization: f64,
    /// Clarabel's iteration cap per level.
    pub max_iterations: u32,
    /// Clarabel's feasibility / gap tolerance.
    pub tolerance: f64,
    /// Accept Clarabel's `AlmostSolved` (reduced accuracy) as a usable solution.
    pub accept_almost_solved: bool,
    /// Solve every level with the exact active-set method (see
    /// [`super::active_set`]; default). Off: every level goes to Clarabel, the
    /// reference solver the tests compare against (the Clarabel keys above apply only
    /// then).
    pub active_set: bool,
}

impl HqpSettings {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> std::result::Result<(), crate::params::ParamError> {
        let mut c = crate::params::Checker::new();
        c.non_negative("regularization", self.regularization);
        c.at_least("max_iterations", self.max_iterations.into(), 1);
        c.positive("tolerance", self.tolerance);
        c.finish()
    }
}

impl Default for HqpSettings {
    fn default() -> Self {
        Self {
            regularization: 1e-10,
            max_iterations: 50,
            tolerance: 1e-9,
            accept_almost_solved: true,
            active_set: true,
        }
    }
}

/// How one level ended.
#[derive(Debug, Clone, PartialEq)]
pub enum LevelStatus {
    /// Solved to full accuracy by the QP.
    Solved,
    /// Solved exactly by the active-set method of [`super::active_set`] (no QP);
    /// `pinned_joints` joints ended at a bound of the joint box.
    ActiveSet {
        /// Joints at a bound of the box in the solution.
        pinned_joints: usize,
    },
    /// Solved to reduced accuracy and accepted (see [`HqpSettings::accept_almost_solved`]).
    AlmostSolved,
    /// Not solved, and why.
    Failed(LevelFailure),
    /// Not attempted because a higher level failed.
    Skipped,
}

/// Why a level was not solved.
#[derive(Debug, Clone, PartialEq)]
pub enum LevelFailure {
    /// Clarabel ended with this status (iteration cap, infeasibility, …) and it is not
    /// accepted.
    Solver(SolverStatus),
    /// Clarabel reported a solution with non-finite values.
    NonFinite,
    /// Clarabel refused the problem at setup (the text is its message).
    Setup(String),
    /// The active-set method gave up (it should not: this is a bug to report).
    ActiveSet(ActiveSetFailure),
}

impl std::fmt::Display for LevelFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LevelFailure::Solver(status) => write!(f, "Clarabel ended with {status:?}"),
            LevelFailure::NonFinite => write!(f, "Clarabel's solution is not finite"),
            LevelFailure::Setup(why) => write!(f, "solver setup: {why}"),
            LevelFailure::ActiveSet(why) => write!(f, "{why}"),
        }
    }
}

/// What happened on one level.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelReport {
    /// The level's name.
    pub name: std::borrow::Cow<'static, str>,
    /// How it ended.
    pub status: LevelStatus,
    /// Optimal slack w_i* (empty unless solved).
    pub slack: DVector<f64>,
    /// The slack cost ½ w*ᵀ Q_w w* this level could not avoid.
    pub slack_cost: f64,
    /// Interior-point iterations (Clarabel) or working sets solved (active set).
    pub iterations: u32,
    /// Whether the active set started from the bounds this level held last tick.
    pub warm_started: bool,
}

/// The command of one tick and how it was obtained.
#[derive(Debug, Clone, PartialEq)]
pub struct HqpSolution {
    /// Joint-velocity command, always inside the joint box.
    pub qdot: DVector<f64>,
    /// One report per task level (level 1, the box, needs none).
    pub levels: Vec<LevelReport>,
    /// Index (into `levels`) of the first level that failed, if any: the command then
    /// comes from the levels above it only.
    pub failed_level: Option<usize>,
    /// How the final minimum-norm selection was made.
    pub min_norm: MinimumNorm,
}

/// How the command was picked among the optima of the last level.
#[derive(Debug, Clone, PartialEq)]
pub enum MinimumNorm {
    /// Closed form: the projection of 0 onto the fixed equalities satisfied every
    /// other constraint.
    ClosedForm,
    /// A QP was needed (box or inequalities active).
    Qp,
    /// Solved by the exact active-set method.
    ActiveSet,
    /// Not needed: the last level has one minimiser only (the objective and the
    /// constraints it holds fix every joint, and no held bound is degenerate), so it
    /// is the command.
    Unique,
    /// The QP failed; the last level's own solution is used.
    Failed(LevelFailure),
    /// Not run (a level failed, or there are no levels).
    NotRun,
}

impl HqpSolution {
    /// Whether every level solved.
    pub fn ok(&self) -> bool {
        self.failed_level.is_none()
    }

    /// Whether every level and the minimum-norm selection were solved by the exact
    /// method (active set or closed form), with no QP: what the 100 Hz path requires.
    pub fn solved_exactly(&self) -> bool {
        self.ok()
            && self
                .levels
                .iter()
                .all(|l| matches!(l.status, LevelStatus::ActiveSet { .. }))
            && matches!(
                self.min_norm,
                MinimumNorm::ClosedForm | MinimumNorm::ActiveSet | MinimumNorm::Unique
            )
    }
}

/// How one level was solved (by either path), before its report is written.
struct LevelSolved {
    status: LevelStatus,
    /// Interior-point iterations or working sets solved.
    iterations: u32,
    /// Whether the active set started from last tick's bounds.
    warm_started: bool,
    /// Whether the minimiser is the level's only one (the active set certifies it;
    /// Clarabel's path never claims it).
    unique: bool,
}

struct CachedLevel {
    qp: LevelQp,
    solver: DefaultSolver<f64>,
}

/// The bounds a level held at its last optimum, for the next tick's warm start.
#[derive(Debug, Clone)]
struct WarmStart {
    shape: Shape,
    active: Vec<(usize, Side)>,
}

/// What the active-set path keeps per level between ticks: the level's problem, the
/// start point and the solve's storage, refilled in place (a level of the same shape
/// as at the last tick allocates nothing).
struct ExactLevel {
    problem: LevelProblem,
    start: DVector<f64>,
    scratch: Scratch,
}

impl ExactLevel {
    fn new() -> Self {
        Self {
            problem: LevelProblem::new(),
            start: DVector::zeros(0),
            scratch: Scratch::new(),
        }
    }
}

/// The closed form of the minimum-norm level: its working set and point, kept
/// between ticks.
struct LeastNorm {
    working: WorkingSet,
    point: DVector<f64>,
    coefficients: Vec<f64>,
}

/// Solves [`Stack`]s. Keep one per control loop: it keeps each level's last active
/// set (and, on the reference path, a Clarabel solver per level).
pub struct HqpSolver {
    settings: HqpSettings,
    cache: Vec<Option<CachedLevel>>,
    warm: Vec<Option<WarmStart>>,
    exact: Vec<ExactLevel>,
    least_norm: LeastNorm,
    higher: HigherLevels,
}

impl HqpSolver {
    /// A solver with the given settings.
    pub fn new(settings: HqpSettings) -> Self {
        Self {
            settings,
            cache: Vec::new(),
            warm: Vec::new(),
            exact: Vec::new(),
            least_norm: LeastNorm {
                working: WorkingSet::new(0),
                point: DVector::zeros(0),
                coefficients: Vec::new(),
            },
            higher: HigherLevels::default(),
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &HqpSettings {
        &self.settings
    }

    /// Runs the cascade. An invalid stack is an error; a level that cannot be solved is
    /// a value in the returned solution.
    pub fn solve(&mut self, stack: &Stack) -> Result<HqpSolution> {
        stack.validate()?;
        let box1: &JointBox = &stack.joint_box;
        let n = box1.dim();
        let mut qdot = box1.safest();
        // The solver's own, kept between ticks (taken out while `self` is borrowed).
        let mut higher = std::mem::take(&mut self.higher);
        higher.reset(box1);
        let mut reports = Vec::with_capacity(stack.levels.len());
        let mut failed_level = None;
        // Whether the last level solved has one minimiser only.
        let mut last_unique = false;
        // One slot per level, plus one for the minimum-norm level.
        let slots = stack.levels.len() + 1;
        if self.cache.len() < slots {
            self.cache.resize_with(slots, || None);
        }
        if self.warm.len() < slots {
            self.warm.resize_with(slots, || None);
        }
        if self.exact.len() < slots {
            self.exact.resize_with(slots, ExactLevel::new);
        }
        for (i, level) in stack.levels.iter().enumerate() {
            let skipped = || LevelReport {
                name: level.name.clone(),
                status: LevelStatus::Skipped,
                slack: DVector::zeros(0),
                slack_cost: 0.0,
                iterations: 0,
                warm_started: false,
            };
            if failed_level.is_some() {
                reports.push(skipped());
                continue;
            }
            let mut reference_x = DVector::zeros(0);
            let solved = if self.settings.active_set {
                self.exact_level(i, box1, &higher, &level.rows, &qdot)
            } else {
                let qp = assemble(box1, &higher, &level.rows, self.settings.regularization);
                let (status, x, iterations) = self.solve_level(i, qp);
                match status {
                    LevelStatus::Failed(why) => Err((why, iterations)),
                    status => {
                        reference_x = DVector::from_column_slice(&x[..n]);
                        Ok(LevelSolved {
                            status,
                            iterations,
                            warm_started: false,
                            unique: false,
                        })
                    }
                }
            };
            match solved {
                Ok(LevelSolved {
                    status,
                    iterations,
                    warm_started,
                    unique,
                }) => {
                    last_unique = unique;
                    // The level's minimiser: the active set's (left in its storage) or
                    // Clarabel's.
                    let x = if self.settings.active_set {
                        &self.exact[i].scratch.z
                    } else {
                        &reference_x
                    };
                    box1.clamp_into(x, &mut qdot);
                    higher.fix(&level.rows, &qdot);
                    let slack = row_slack(&level.rows, higher.last_product());
                    let slack_cost = 0.5
                        * (slack.as_slice().iter())
                            .zip(level.rows.weight.as_slice())
                            .map(|(w, q)| q * w * w)
                            .sum::<f64>();
                    reports.push(LevelReport {
                        name: level.name.clone(),
                        status,
                        slack,
                        slack_cost,
                        iterations,
                        warm_started,
                    });
                }
                Err((why, iterations)) => {
                    failed_level = Some(i);
                    reports.push(LevelReport {
                        status: LevelStatus::Failed(why),
                        iterations,
                        ..skipped()
                    });
                }
            }
        }
        let min_norm = match failed_level {
            // The last level's optima are the minimum-norm level's feasible set: one
            // point, the command already.
            None if last_unique => MinimumNorm::Unique,
            None if !stack.levels.is_empty() => {
                self.minimum_norm(stack.levels.len(), box1, &higher, &mut qdot)
            }
            _ => MinimumNorm::NotRun,
        };
        self.higher = higher;
        Ok(HqpSolution {
            qdot,
            levels: reports,
            failed_level,
            min_norm,
        })
    }

    /// Level `slot` by the active set, warm-started from its last active bounds: how it
    /// went (the minimiser left in the slot's storage), or why it failed.
    fn exact_level(
        &mut self,
        slot: usize,
        joint_box: &JointBox,
        higher: &HigherLevels,
        rows: &Rows,
        qdot: &DVector<f64>,
    ) -> std::result::Result<LevelSolved, (LevelFailure, u32)> {
        let exact = &mut self.exact[slot];
        exact.problem.set_task(joint_box, higher, rows);
        exact.problem.start_into(Some(rows), qdot, &mut exact.start);
        match self.run_active_set(slot) {
            Ok(solved) => {
                let n = joint_box.dim();
                let active = &self.exact[slot].scratch.active;
                let pinned_joints = active.iter().filter(|&&(r, _)| r < n).count();
                Ok(LevelSolved {
                    status: LevelStatus::ActiveSet { pinned_joints },
                    iterations: solved.iterations,
                    warm_started: solved.warm,
                    unique: solved.unique,
                })
            }
            Err(why) => Err((LevelFailure::ActiveSet(why), 0)),
        }
    }

    /// Solves the problem of `slot` (filled in by the caller) from its start with its
    /// warm start, and stores the new warm start.
    fn run_active_set(&mut self, slot: usize) -> std::result::Result<Solved, ActiveSetFailure> {
        let exact = &mut self.exact[slot];
        let shape = Shape::of(&exact.problem.dense);
        let guess = self.warm[slot]
            .as_ref()
            .filter(|w| w.shape == shape)
            .map(|w| w.active.as_slice());
        let result = exact
            .problem
            .dense
            .solve_in(&exact.start, guess, &mut exact.scratch);
        let held = &exact.scratch.active;
        match (&result, &mut self.warm[slot]) {
            (Ok(_), Some(warm)) => {
                warm.shape = shape;
                warm.active.clear();
                warm.active.extend_from_slice(held);
            }
            (Ok(_), none) => {
                *none = Some(WarmStart {
                    shape,
                    active: held.clone(),
                })
            }
            (Err(_), warm) => *warm = None,
        }
        result
    }

    /// The last, implicit level: the smallest ‖q̇‖ that keeps every level's optimum.
    /// The levels' optima are not unique on a redundant arm (and the active set returns
    /// any one of them); without this level the self-motion would be arbitrary. Closed
    /// form when the projection of 0 onto the fixed equalities already satisfies the
    /// box and the inequalities (the usual case), the active set (or, on the reference
    /// path, a QP) otherwise.
    /// `qdot` (the last level's command) is replaced by the selected one.
    fn minimum_norm(
        &mut self,
        slot: usize,
        joint_box: &JointBox,
        higher: &HigherLevels,
        qdot: &mut DVector<f64>,
    ) -> MinimumNorm {
        let n = joint_box.dim();
        if self.settings.active_set && self.min_norm_held_bounds(slot) {
            // Last tick's minimum norm held bounds: the closed form would most likely
            // fail again, and the warm-started active set's first subproblem costs what
            // the closed form does.
            return self.minimum_norm_by_active_set(slot, joint_box, higher, qdot);
        }
        let reference_candidate;
        let candidate = if self.settings.active_set {
            least_norm_point(higher, &mut self.least_norm);
            &self.least_norm.point
        } else {
            let (basis, target) = higher.orthonormal_equality();
            reference_candidate = basis.transpose() * target;
            &reference_candidate
        };
        let inequalities_hold = (0..higher.inequalities()).all(|r| {
            // The product `J_r q̇` in gemv's order (equal to it up to the sign of a zero).
            let y: f64 = (higher.inequality_row(r).iter())
                .zip(candidate.iter())
                .map(|(a, x)| a * x)
                .sum();
            let (lower, upper) = higher.inequality_bounds(r);
            y >= lower - 1e-9 && y <= upper + 1e-9
        });
        if inequalities_hold && joint_box.contains(candidate, 1e-12) {
            joint_box.clamp_into(candidate, qdot);
            return MinimumNorm::ClosedForm;
        }
        if self.settings.active_set {
            return self.minimum_norm_by_active_set(slot, joint_box, higher, qdot);
        }
        // No task rows and Q_u = I: the QP is min ½‖q̇‖² over everything fixed so far.
        let no_rows = Rows::equality(DMatrix::zeros(0, n), DVector::zeros(0), DVector::zeros(0));
        let qp = assemble(joint_box, higher, &no_rows, 1.0);
        match self.solve_level(slot, qp) {
            (
                LevelStatus::Solved | LevelStatus::AlmostSolved | LevelStatus::ActiveSet { .. },
                x,
                _,
            ) => {
                *qdot = joint_box.clamp(&DVector::from_column_slice(&x[..n]));
                MinimumNorm::Qp
            }
            (LevelStatus::Failed(why), _, _) => MinimumNorm::Failed(why),
            (LevelStatus::Skipped, _, _) => MinimumNorm::NotRun,
        }
    }

    /// Whether the minimum-norm level of `slot` held a bound at its last optimum.
    fn min_norm_held_bounds(&self, slot: usize) -> bool {
        self.warm[slot]
            .as_ref()
            .is_some_and(|w| !w.active.is_empty())
    }

    /// The minimum-norm level by the active set, warm-started from its last bounds;
    /// `qdot` is kept if it fails.
    fn minimum_norm_by_active_set(
        &mut self,
        slot: usize,
        joint_box: &JointBox,
        higher: &HigherLevels,
        qdot: &mut DVector<f64>,
    ) -> MinimumNorm {
        let exact = &mut self.exact[slot];
        exact.problem.set_minimum_norm(joint_box, higher);
        exact.problem.start_into(None, qdot, &mut exact.start);
        match self.run_active_set(slot) {
            Ok(_) => {
                joint_box.clamp_into(&self.exact[slot].scratch.z, qdot);
                MinimumNorm::ActiveSet
            }
            Err(why) => MinimumNorm::Failed(LevelFailure::ActiveSet(why)),
        }
    }

    /// Solves one level, reusing the cached solver when the structure is unchanged.
    fn solve_level(&mut self, i: usize, qp: LevelQp) -> (LevelStatus, Vec<f64>, u32) {
        let reusable = self.cache[i]
            .as_ref()
            .is_some_and(|c| c.qp.same_structure(&qp));
        if reusable {
            if let Some(cached) = self.cache[i].as_mut() {
                let s = &mut cached.solver;
                let updated = s
                    .update_P(&qp.p.nzval)
                    .and_then(|_| s.update_q(&qp.q))
                    .and_then(|_| s.update_A(&qp.a.nzval))
                    .and_then(|_| s.update_b(&qp.b));
                if updated.is_err() {
                    self.cache[i] = None;
                } else {
                    cached.qp = qp;
                    return self.run(i);
                }
            }
        }
        let settings = DefaultSettings::<f64> {
            verbose: false,
            max_iter: self.settings.max_iterations,
            tol_feas: self.settings.tolerance,
            tol_gap_abs: self.settings.tolerance,
            tol_gap_rel: self.settings.tolerance,
            // Keep the problem's structure exactly as assembled so that data updates are allowed.
            presolve_enable: false,
            input_sparse_dropzeros: false,
            ..DefaultSettings::default()
        };
        match DefaultSolver::new(&qp.p, &qp.q, &qp.a, &qp.b, &qp.cones(), settings) {
            Ok(solver) => {
                self.cache[i] = Some(CachedLevel { qp, solver });
                self.run(i)
            }
            Err(e) => {
                self.cache[i] = None;
                (
                    LevelStatus::Failed(LevelFailure::Setup(e.to_string())),
                    Vec::new(),
                    0,
                )
            }
        }
    }

    fn run(&mut self, i: usize) -> (LevelStatus, Vec<f64>, u32) {
        let Some(cached) = self.cache[i].as_mut() else {
            return (
                LevelStatus::Failed(LevelFailure::Setup("no cached solver".into())),
                Vec::new(),
                0,
            );
        };
        cached.solver.solve();
        let sol = &cached.solver.solution;
        let finite = sol.x.iter().all(|v| v.is_finite());
        let status = match sol.status {
            SolverStatus::Solved if finite => LevelStatus::Solved,
            SolverStatus::AlmostSolved if finite && self.settings.accept_almost_solved => {
                LevelStatus::AlmostSolved
            }
            SolverStatus::Solved | SolverStatus::AlmostSolved if !finite => {
                LevelStatus::Failed(LevelFailure::NonFinite)
            }
            other => LevelStatus::Failed(LevelFailure::Solver(other)),
        };
        (status, sol.x.clone(), sol.iterations)
    }
}

/// Each row's slack at q̇ (`y` = J q̇): how far J_r q̇ must move to reach
/// [lower_r, upper_r].
fn row_slack(rows: &Rows, y: &DVector<f64>) -> DVector<f64> {
    DVector::from_fn(rows.dim(), |r, _| {
        y[r].clamp(rows.lower[r], rows.upper[r]) - y[r]
    })
}

/// The smallest q̇ satisfying the fixed equalities and pinned joints (which are
/// consistent: the last command satisfies them), by Gram–Schmidt, without an SVD,
/// into `out.point`.
fn least_norm_point(higher: &HigherLevels, out: &mut LeastNorm) {
    let n = higher.dim();
    let working = &mut out.working;
    working.reset(n);
    for &j in &higher.pinned_joints {
        let member = Member {
            id: super::working_set::Constraint::Bound(j),
            side: Side::Fixed,
            value: higher.anchor()[j],
        };
        working.add_unit(member, j);
    }
    for r in 0..higher.equalities() {
        let member = Member {
            id: super::working_set::Constraint::Equality(r),
            side: Side::Fixed,
            value: higher.equality_target()[r],
        };
        working.add_from(member, higher.equality_row(r));
    }
    if out.point.len() != n {
        out.point = DVector::zeros(n);
    }
    working.least_norm_point_into(&mut out.point, &mut out.coefficients);
}
