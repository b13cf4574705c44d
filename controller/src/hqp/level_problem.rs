//! One HQP level (and the final minimum-norm level) as a [`DenseProblem`] for the
//! active-set method — a pure function of the joint box, what the higher levels fixed
//! and the level's rows.
//!
//! Variables z = [q̇ (n); s (one per inequality row)]. An equality row r costs
//! ½ w_r (J_r q̇ − b_r)² directly (its slack eliminated); an inequality row gets a slack
//! s_r costing ½ w_r s_r² and the bound row `lower_r ≤ J_r q̇ + s_r ≤ upper_r`, so s_r is
//! non-zero only where the row is violated. Rows with both bounds infinite cost nothing
//! and are left out. Bound rows, in this order (their indices are stable for a stack of
//! the same shape, which the warm start relies on): the joint box (n unit rows), the
//! higher levels' satisfied inequality rows, this level's inequality rows.

use nalgebra::{DMatrix, DVector};

use super::active_set::DenseProblem;
use super::assembly::HigherLevels;
use super::{JointBox, Rows};

/// A level's dense problem and how to read its solution.
pub(crate) struct LevelProblem {
    /// The problem over z = [q̇; s].
    pub dense: DenseProblem,
    /// The level's rows that have a slack variable, in slack order.
    slack_rows: Vec<usize>,
}

/// The size of a problem, which a warm start must match.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Shape {
    /// Variables.
    pub dim: usize,
    /// Fixed equality rows.
    pub equalities: usize,
    /// Bound rows.
    pub bounds: usize,
}

impl Shape {
    /// The shape of `problem`.
    pub fn of(problem: &DenseProblem) -> Self {
        Self {
            dim: problem.a.ncols(),
            equalities: problem.equality.nrows(),
            bounds: problem.bounds.nrows(),
        }
    }
}

/// The joint box and the higher levels' inequalities as bound rows over `dim ≥ n`
/// variables, with room for `extra` more rows after them.
fn shared_bounds(
    joint_box: &JointBox,
    higher: &HigherLevels,
    dim: usize,
    extra: usize,
) -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
    let n = joint_box.dim();
    let h = higher.inequality.nrows();
    let rows = n + h + extra;
    let mut g = DMatrix::zeros(rows, dim);
    let mut lower = DVector::zeros(rows);
    let mut upper = DVector::zeros(rows);
    for j in 0..n {
        g[(j, j)] = 1.0;
        lower[j] = joint_box.lower[j];
        upper[j] = joint_box.upper[j];
    }
    g.view_mut((n, 0), (h, n)).copy_from(&higher.inequality);
    lower.rows_mut(n, h).copy_from(&higher.inequality_lower);
    upper.rows_mut(n, h).copy_from(&higher.inequality_upper);
    (g, lower, upper)
}

/// The higher levels' equalities over `dim ≥ n` variables.
fn shared_equalities(higher: &HigherLevels, dim: usize) -> DMatrix<f64> {
    let (k, n) = higher.equality.shape();
    let mut e = DMatrix::zeros(k, dim);
    e.view_mut((0, 0), (k, n)).copy_from(&higher.equality);
    e
}

impl LevelProblem {
    /// Task level `rows` under the joint box and the higher levels.
    pub fn task(joint_box: &JointBox, higher: &HigherLevels, rows: &Rows) -> Self {
        let n = joint_box.dim();
        let m = rows.dim();
        let equality_rows: Vec<usize> =
            (0..m).filter(|&r| rows.lower[r] == rows.upper[r]).collect();
        let slack_rows: Vec<usize> = (0..m)
            .filter(|&r| {
                rows.lower[r] != rows.upper[r]
                    && (rows.lower[r].is_finite() || rows.upper[r].is_finite())
            })
            .collect();
        let dim = n + slack_rows.len();
        let mut a = DMatrix::zeros(equality_rows.len() + slack_rows.len(), dim);
        let mut c = DVector::zeros(a.nrows());
        for (i, &r) in equality_rows.iter().enumerate() {
            let sqrt_w = rows.weight[r].sqrt();
            for j in 0..n {
                a[(i, j)] = sqrt_w * rows.jacobian[(r, j)];
            }
            c[i] = sqrt_w * rows.upper[r];
        }
        let base = equality_rows.len();
        for (s, &r) in slack_rows.iter().enumerate() {
            a[(base + s, n + s)] = rows.weight[r].sqrt();
        }
        let (mut bounds, mut lower, mut upper) =
            shared_bounds(joint_box, higher, dim, slack_rows.len());
        let first = n + higher.inequality.nrows();
        for (s, &r) in slack_rows.iter().enumerate() {
            for j in 0..n {
                bounds[(first + s, j)] = rows.jacobian[(r, j)];
            }
            bounds[(first + s, n + s)] = 1.0;
            lower[first + s] = rows.lower[r];
            upper[first + s] = rows.upper[r];
        }
        Self {
            dense: DenseProblem {
                a,
                c,
                equality: shared_equalities(higher, dim),
                equality_target: higher.equality_target.clone(),
                bounds,
                lower,
                upper,
                least_norm: false,
            },
            slack_rows,
        }
    }

    /// The final level: the smallest ‖q̇‖ keeping everything the levels fixed.
    pub fn minimum_norm(joint_box: &JointBox, higher: &HigherLevels) -> Self {
        let n = joint_box.dim();
        let (bounds, lower, upper) = shared_bounds(joint_box, higher, n, 0);
        Self {
            dense: DenseProblem {
                a: DMatrix::identity(n, n),
                c: DVector::zeros(n),
                equality: shared_equalities(higher, n),
                equality_target: higher.equality_target.clone(),
                bounds,
                lower,
                upper,
                least_norm: true,
            },
            slack_rows: Vec::new(),
        }
    }

    /// A feasible start from a command `qdot` that satisfies the higher levels: each
    /// slack takes its row back inside its bounds.
    pub fn start(&self, rows: Option<&Rows>, qdot: &DVector<f64>) -> DVector<f64> {
        let n = qdot.len();
        let mut z = DVector::zeros(n + self.slack_rows.len());
        z.rows_mut(0, n).copy_from(qdot);
        if let Some(rows) = rows {
            for (s, &r) in self.slack_rows.iter().enumerate() {
                let y = rows.jacobian.row(r).tr_dot(qdot);
                z[n + s] = y.clamp(rows.lower[r], rows.upper[r]) - y;
            }
        }
        z
    }
}
