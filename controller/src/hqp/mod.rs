//! Hierarchical QP (the paper's eq. 3): a strict-priority cascade of task levels.
//!
//! Level 1 is the joint box `lower ≤ q̇ ≤ upper` (joint-limit CBFs ∩ velocity limits,
//! see [`crate::tasks::joint_limits`]). Being a box on q̇ itself it needs no QP: the
//! box is built non-empty, so its optimal slack is zero and it enters every later level
//! as hard bounds. Each following level i is a stack of rows `lower_i ≤ J_i q̇ ≤ upper_i`
//! (equality where lower = upper) and solves, over (q̇, w_i),
//!
//! ```text
//! min ½ w_iᵀ Q_w,i w_i + ½ ε ‖q̇‖²
//! s.t. lower_box ≤ q̇ ≤ upper_box
//!      rows of levels k < i, with their optimal slacks w_k* fixed
//!      lower_i ≤ J_i q̇ + w_i ≤ upper_i
//! ```
//!
//! with a diagonal Q_w,i and a tiny ε (so every level is strictly convex) on the
//! Clarabel reference path. The exact path has no ε: on each working set it takes a
//! basic minimiser, and its final minimum-norm level picks the smallest command among
//! the last level's optima, which is the ε → 0 limit of the same cascade. Fixing w_k*
//! is implemented with the solution q̇_k* of level k — the same set in exact arithmetic,
//! but one that stays feasible under round-off and has no redundant equalities (see
//! [`assembly::HigherLevels`]). A lower level therefore never changes the residual of a
//! higher one.
//!
//! [`solver`] runs the cascade and reports every level's status as a value. Each level
//! is a small dense problem (`level_problem`, a pure function of the box, the higher
//! levels and the level's rows) solved exactly by a primal active-set method
//! (`active_set`, on a Gram–Schmidt `working_set`), warm-started from the bounds the
//! level held at the previous tick; a minimum-norm level then picks the command among
//! the last level's optima, unless the last level certified that it has one only.
//! [`assembly`] builds the same levels as Clarabel QPs: the
//! reference path (`hqp.active_set = false`) the tests compare against, never taken
//! in the 100 Hz tick.

mod active_set;
pub mod assembly;
mod level_problem;
mod row_major;
pub mod solver;
mod working_set;

use std::borrow::Cow;

use nalgebra::{DMatrix, DVector};

use crate::error::{ControllerError, Result};

/// A block of task rows `lower ≤ J q̇ ≤ upper` with per-row slack weights (diagonal Q_w).
/// A row with `lower == upper` is an equality; an infinite bound is absent.
#[derive(Debug, Clone, PartialEq)]
pub struct Rows {
    /// Task Jacobian, m×n.
    pub jacobian: DMatrix<f64>,
    /// Lower bounds, m (may be −∞).
    pub lower: DVector<f64>,
    /// Upper bounds, m (may be +∞).
    pub upper: DVector<f64>,
    /// Diagonal of the slack weight Q_w, m, all > 0.
    pub weight: DVector<f64>,
}

impl Rows {
    /// Equality rows `J q̇ = target` with slack weights `weight`.
    pub fn equality(jacobian: DMatrix<f64>, target: DVector<f64>, weight: DVector<f64>) -> Self {
        Self {
            jacobian,
            lower: target.clone(),
            upper: target,
            weight,
        }
    }

    /// Inequality rows `lower ≤ J q̇ ≤ upper`.
    pub fn inequality(
        jacobian: DMatrix<f64>,
        lower: DVector<f64>,
        upper: DVector<f64>,
        weight: DVector<f64>,
    ) -> Self {
        Self {
            jacobian,
            lower,
            upper,
            weight,
        }
    }

    /// Number of rows m.
    pub fn dim(&self) -> usize {
        self.jacobian.nrows()
    }

    /// Stacks `other` below these rows (two tasks sharing one priority level).
    pub fn stacked(self, other: &Rows) -> Rows {
        let (m1, m2, n) = (self.dim(), other.dim(), self.jacobian.ncols());
        let mut jacobian = DMatrix::zeros(m1 + m2, n);
        jacobian.rows_mut(0, m1).copy_from(&self.jacobian);
        jacobian.rows_mut(m1, m2).copy_from(&other.jacobian);
        let cat = |a: &DVector<f64>, b: &DVector<f64>| {
            DVector::from_iterator(m1 + m2, a.iter().chain(b.iter()).copied())
        };
        Rows {
            jacobian,
            lower: cat(&self.lower, &other.lower),
            upper: cat(&self.upper, &other.upper),
            weight: cat(&self.weight, &other.weight),
        }
    }

    /// Weighted violation ½ Σ w_r · dist(J_r q̇, [lower_r, upper_r])² at a given q̇:
    /// what this level's slack cost would be at that command.
    pub fn violation_cost(&self, qdot: &DVector<f64>) -> f64 {
        let y = &self.jacobian * qdot;
        (0..self.dim())
            .map(|r| {
                let d = (self.lower[r] - y[r]).max(y[r] - self.upper[r]).max(0.0);
                0.5 * self.weight[r] * d * d
            })
            .sum()
    }

    fn check(&self, n: usize, level: &str) -> Result<()> {
        let m = self.dim();
        let bad = |problem: String| ControllerError::InvalidParameter {
            name: format!("level `{level}`"),
            problem,
        };
        if self.jacobian.ncols() != n {
            return Err(bad(format!(
                "Jacobian has {} columns, the robot has {n} joints",
                self.jacobian.ncols()
            )));
        }
        if self.lower.len() != m || self.upper.len() != m || self.weight.len() != m {
            return Err(bad(format!(
                "{m} rows but {} lower, {} upper, {} weights",
                self.lower.len(),
                self.upper.len(),
                self.weight.len()
            )));
        }
        if self.jacobian.as_slice().iter().any(|v| !v.is_finite()) {
            return Err(bad("Jacobian is not finite".into()));
        }
        for r in 0..m {
            let (lo, up, w) = (self.lower[r], self.upper[r], self.weight[r]);
            if lo.is_nan()
                || up.is_nan()
                || lo > up
                || lo == f64::INFINITY
                || up == f64::NEG_INFINITY
            {
                return Err(bad(format!(
                    "row {r}: bounds [{lo}, {up}] are empty or not numbers"
                )));
            }
            if !(w.is_finite() && w > 0.0) {
                return Err(bad(format!(
                    "row {r}: slack weight {w} must be finite and > 0"
                )));
            }
        }
        Ok(())
    }
}

/// Level 1: hard bounds on every joint velocity. Always non-empty by construction.
#[derive(Debug, Clone, PartialEq)]
pub struct JointBox {
    /// Lowest allowed q̇, n.
    pub lower: DVector<f64>,
    /// Highest allowed q̇, n.
    pub upper: DVector<f64>,
}

impl JointBox {
    /// A box of ±`limit` on each joint.
    pub fn symmetric(limit: &DVector<f64>) -> Self {
        Self {
            lower: -limit,
            upper: limit.clone(),
        }
    }

    /// Number of joints.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// The command of least magnitude inside the box: zero where allowed. This is the
    /// safe fallback when a level cannot be solved.
    pub fn safest(&self) -> DVector<f64> {
        DVector::from_iterator(
            self.dim(),
            (0..self.dim()).map(|i| 0.0f64.clamp(self.lower[i], self.upper[i])),
        )
    }

    /// Clamps a command into the box.
    pub fn clamp(&self, qdot: &DVector<f64>) -> DVector<f64> {
        DVector::from_iterator(
            self.dim(),
            (0..self.dim()).map(|i| qdot[i].clamp(self.lower[i], self.upper[i])),
        )
    }

    /// `out` ← the first `dim` entries of `x` clamped into the box (`out` has length
    /// `dim`; `x` may be longer, as a level's [q̇; slacks] is).
    pub(crate) fn clamp_into(&self, x: &DVector<f64>, out: &mut DVector<f64>) {
        for i in 0..self.dim() {
            out[i] = x[i].clamp(self.lower[i], self.upper[i]);
        }
    }

    /// Whether `qdot` lies in the box within `tol`.
    pub fn contains(&self, qdot: &DVector<f64>, tol: f64) -> bool {
        (0..self.dim()).all(|i| qdot[i] >= self.lower[i] - tol && qdot[i] <= self.upper[i] + tol)
    }

    fn check(&self) -> Result<()> {
        let bad = |problem: String| ControllerError::InvalidParameter {
            name: "joint box".into(),
            problem,
        };
        if self.upper.len() != self.lower.len() {
            return Err(bad("lower and upper differ in length".into()));
        }
        for i in 0..self.dim() {
            let (lo, up) = (self.lower[i], self.upper[i]);
            if lo.is_nan() || up.is_nan() || lo > up {
                return Err(bad(format!(
                    "joint {i}: [{lo}, {up}] is empty or not numbers"
                )));
            }
        }
        Ok(())
    }
}

/// One priority level: a name for reports and its rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Human-readable name ("admittance", "posture"…; borrowed when it is a literal,
    /// so that the solver's report of it allocates nothing).
    pub name: Cow<'static, str>,
    /// The level's task rows.
    pub rows: Rows,
}

impl Level {
    /// A named level.
    pub fn new(name: impl Into<Cow<'static, str>>, rows: Rows) -> Self {
        Self {
            name: name.into(),
            rows,
        }
    }
}

/// The whole hierarchy for one tick: the joint box (level 1), then levels 2, 3, … in
/// decreasing priority.
#[derive(Debug, Clone, PartialEq)]
pub struct Stack {
    /// Level 1.
    pub joint_box: JointBox,
    /// Levels 2.., highest priority first.
    pub levels: Vec<Level>,
}

impl Stack {
    /// Checks sizes, bounds and weights; the solver only runs on a checked stack.
    pub fn validate(&self) -> Result<()> {
        self.joint_box.check()?;
        let n = self.joint_box.dim();
        for level in &self.levels {
            level.rows.check(n, &level.name)?;
        }
        Ok(())
    }

    /// The same stack with only the first `k` task levels (the box always stays).
    pub fn truncated(&self, k: usize) -> Stack {
        Stack {
            joint_box: self.joint_box.clone(),
            levels: self.levels[..k.min(self.levels.len())].to_vec(),
        }
    }
}
