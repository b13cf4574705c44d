//! The HQP cascade, solved level by level with Clarabel (interior point).
//!
//! One Clarabel solver is kept per level. When the next tick's level has the same
//! structure (same rows, same finite bounds), its numbers are written into the existing
//! solver instead of building a new one: no allocation, no new symbolic factorisation.
//! After the last level, a minimum-norm level picks the smallest command among its
//! optima (closed form in the usual case). A status other than solved never panics: the level is reported as failed and the
//! command falls back to the solution of the last level that did solve — for level 2
//! that is [`JointBox::safest`], the smallest command the joint box allows.

use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus};
use nalgebra::{DMatrix, DVector};

use super::active_set::BoxedLeastSquares;
use super::assembly::{assemble, HigherLevels, LevelQp};
use super::{JointBox, Rows, Stack};
use crate::error::Result;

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
    /// Solve all-equality levels under equality-only higher levels with the exact
    /// active-set method (see [`super::active_set`]); Clarabel takes the rest, and any
    /// case the active set cannot certify. Off: every level goes to Clarabel.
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
    /// An all-equality level under equality-only higher levels, solved exactly by the
    /// active-set method of [`super::active_set`] (no QP); `pinned_joints` of them
    /// ended at a bound of the joint box.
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
}

impl std::fmt::Display for LevelFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LevelFailure::Solver(status) => write!(f, "Clarabel ended with {status:?}"),
            LevelFailure::NonFinite => write!(f, "Clarabel's solution is not finite"),
            LevelFailure::Setup(why) => write!(f, "solver setup: {why}"),
        }
    }
}

/// What happened on one level.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelReport {
    /// The level's name.
    pub name: String,
    /// How it ended.
    pub status: LevelStatus,
    /// Optimal slack w_i* (empty unless solved).
    pub slack: DVector<f64>,
    /// The slack cost ½ w*ᵀ Q_w w* this level could not avoid.
    pub slack_cost: f64,
    /// Interior-point iterations.
    pub iterations: u32,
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
    /// Closed form: the last level's active-set solution pinned no joint (it is then the
    /// projection onto its optimal set), or the projection of 0 onto the fixed
    /// equalities satisfied every other constraint.
    ClosedForm,
    /// A QP was needed (box or inequalities active).
    Qp,
    /// Solved by the exact active-set method.
    ActiveSet,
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
}

struct CachedLevel {
    qp: LevelQp,
    solver: DefaultSolver<f64>,
}

/// Solves [`Stack`]s. Keep one per control loop: it caches a solver per level.
pub struct HqpSolver {
    settings: HqpSettings,
    cache: Vec<Option<CachedLevel>>,
}

impl HqpSolver {
    /// A solver with the given settings.
    pub fn new(settings: HqpSettings) -> Self {
        Self {
            settings,
            cache: Vec::new(),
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
        let mut qdot = box1.safest();
        let mut higher = HigherLevels::new(box1);
        // Whether the last level's command is already the smallest among its optima.
        let mut min_norm_done = false;
        let mut reports = Vec::with_capacity(stack.levels.len());
        let mut failed_level = None;
        // One cached solver per level, plus one for the minimum-norm level.
        if self.cache.len() < stack.levels.len() + 1 {
            self.cache.resize_with(stack.levels.len() + 1, || None);
        }
        for (i, level) in stack.levels.iter().enumerate() {
            let skipped = || LevelReport {
                name: level.name.clone(),
                status: LevelStatus::Skipped,
                slack: DVector::zeros(0),
                slack_cost: 0.0,
                iterations: 0,
            };
            if failed_level.is_some() {
                reports.push(skipped());
                continue;
            }
            let exact = if self.settings.active_set {
                equality_level(box1, &higher, &level.rows, &qdot)
            } else {
                None
            };
            let (status, x, iterations) = match exact {
                Some((solution, pinned_joints)) => {
                    // With no joint at a bound the active set's answer is the projection
                    // onto the level's optimal set: already the smallest command.
                    min_norm_done = pinned_joints == 0;
                    let mut x: Vec<f64> = solution.iter().copied().collect();
                    x.extend((&level.rows.upper - &level.rows.jacobian * &solution).iter());
                    (LevelStatus::ActiveSet { pinned_joints }, x, 0)
                }
                None => {
                    min_norm_done = false;
                    let qp = assemble(box1, &higher, &level.rows, self.settings.regularization);
                    self.solve_level(i, qp)
                }
            };
            match status {
                LevelStatus::Solved | LevelStatus::AlmostSolved | LevelStatus::ActiveSet { .. } => {
                    let n = box1.dim();
                    qdot = box1.clamp(&DVector::from_column_slice(&x[..n]));
                    let slack = DVector::from_column_slice(&x[n..]);
                    let slack_cost = 0.5
                        * slack
                            .iter()
                            .zip(level.rows.weight.iter())
                            .map(|(w, q)| q * w * w)
                            .sum::<f64>();
                    if i + 1 < stack.levels.len() || !min_norm_done {
                        higher.fix(&level.rows, &qdot);
                    }
                    reports.push(LevelReport {
                        name: level.name.clone(),
                        status,
                        slack,
                        slack_cost,
                        iterations,
                    });
                }
                failed => {
                    failed_level = Some(i);
                    reports.push(LevelReport {
                        status: failed,
                        iterations,
                        ..skipped()
                    });
                }
            }
        }
        let min_norm = match (failed_level, min_norm_done) {
            (None, true) => MinimumNorm::ClosedForm,
            (None, false) if !stack.levels.is_empty() => {
                let (q, how) = self.minimum_norm(stack.levels.len(), box1, &higher, qdot);
                qdot = q;
                how
            }
            _ => MinimumNorm::NotRun,
        };
        Ok(HqpSolution {
            qdot,
            levels: reports,
            failed_level,
            min_norm,
        })
    }

    /// The last, implicit level: the smallest ‖q̇‖ that keeps every level's optimum.
    /// The tiny ε of the task levels makes them strictly convex but cannot pick the
    /// command inside a level's optimal set accurately (its cost is below the solver's
    /// tolerance); without this level the self-motion of a redundant arm would be
    /// arbitrary. Closed form when the projection onto the fixed equalities already
    /// satisfies the box and the inequalities (the usual case), a QP otherwise.
    fn minimum_norm(
        &mut self,
        slot: usize,
        joint_box: &JointBox,
        higher: &HigherLevels,
        qdot: DVector<f64>,
    ) -> (DVector<f64>, MinimumNorm) {
        let n = joint_box.dim();
        if self.settings.active_set && higher.inequality.nrows() == 0 {
            let problem = BoxedLeastSquares {
                a: &DMatrix::identity(n, n),
                c: &DVector::zeros(n),
                e: &higher.task_equality,
                t: &higher.task_equality_target,
                joint_box,
            };
            if let Some(solution) = problem.solve(&qdot) {
                return (solution.x, MinimumNorm::ActiveSet);
            }
        }
        let candidate = higher.equality.transpose() * &higher.equality_target;
        let y = &higher.inequality * &candidate;
        let inequalities_hold = (0..y.len()).all(|r| {
            y[r] >= higher.inequality_lower[r] - 1e-9 && y[r] <= higher.inequality_upper[r] + 1e-9
        });
        if inequalities_hold && joint_box.contains(&candidate, 1e-12) {
            return (joint_box.clamp(&candidate), MinimumNorm::ClosedForm);
        }
        // No task rows and Q_u = I: the QP is min ½‖q̇‖² over everything fixed so far.
        let no_rows = Rows::equality(DMatrix::zeros(0, n), DVector::zeros(0), DVector::zeros(0));
        let qp = assemble(joint_box, higher, &no_rows, 1.0);
        match self.solve_level(slot, qp) {
            (
                LevelStatus::Solved | LevelStatus::AlmostSolved | LevelStatus::ActiveSet { .. },
                x,
                _,
            ) => (
                joint_box.clamp(&DVector::from_column_slice(&x[..n])),
                MinimumNorm::Qp,
            ),
            (LevelStatus::Failed(why), _, _) => (qdot, MinimumNorm::Failed(why)),
            (LevelStatus::Skipped, _, _) => (qdot, MinimumNorm::NotRun),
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

/// The exact active-set solution of an all-equality level, when its structure allows
/// (higher levels fixed only equalities): returns the command and the number of joints
/// pinned at a bound, or None for Clarabel to decide.
fn equality_level(
    joint_box: &JointBox,
    higher: &HigherLevels,
    rows: &Rows,
    start: &DVector<f64>,
) -> Option<(DVector<f64>, usize)> {
    let all_equalities = (0..rows.dim()).all(|r| rows.lower[r] == rows.upper[r]);
    if !all_equalities || higher.inequality.nrows() > 0 {
        return None;
    }
    // ½‖W^½ (J x − b)‖² is the level's slack cost with the slack eliminated.
    let sqrt_w = rows.weight.map(f64::sqrt);
    let mut a = rows.jacobian.clone();
    for r in 0..rows.dim() {
        a.row_mut(r).scale_mut(sqrt_w[r]);
    }
    let c = rows.upper.component_mul(&sqrt_w);
    let problem = BoxedLeastSquares {
        a: &a,
        c: &c,
        e: &higher.task_equality,
        t: &higher.task_equality_target,
        joint_box,
    };
    let solution = problem.solve(start)?;
    Some((solution.x, solution.pinned_joints))
}
