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
use super::row_major::RowMajor;
use super::{JointBox, Rows};

/// A level's dense problem and how to read its solution. Kept by the solver from one
/// tick to the next and refilled in place: a level of the same shape as at the last
/// tick allocates nothing.
pub(crate) struct LevelProblem {
    /// The problem over z = [q̇; s].
    pub dense: DenseProblem,
    /// The level's equality rows, in objective order.
    equality_rows: Vec<usize>,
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

/// `m` ← zeros of the given shape, reallocating only if its shape differs.
fn zeroed(m: &mut DMatrix<f64>, rows: usize, cols: usize) {
    if m.shape() == (rows, cols) {
        m.as_mut_slice().fill(0.0); // a memset (`Matrix::fill` goes entry by entry)
    } else {
        *m = DMatrix::zeros(rows, cols);
    }
}

/// `v` ← zeros of length `len`, reallocating only if its length differs.
fn zeroed_vector(v: &mut DVector<f64>, len: usize) {
    if v.len() == len {
        v.as_mut_slice().fill(0.0);
    } else {
        *v = DVector::zeros(len);
    }
}

impl LevelProblem {
    /// An empty problem, for [`Self::set_task`] or [`Self::set_minimum_norm`] to fill.
    pub fn new() -> Self {
        Self {
            dense: DenseProblem {
                a: DMatrix::zeros(0, 0),
                c: DVector::zeros(0),
                equality: RowMajor::default(),
                equality_target: DVector::zeros(0),
                bounds: RowMajor::default(),
                variable_bounds: 0,
                lower: DVector::zeros(0),
                upper: DVector::zeros(0),
                least_norm: false,
            },
            equality_rows: Vec::new(),
            slack_rows: Vec::new(),
        }
    }

    /// The joint box and the higher levels' inequalities as the first bound rows over
    /// `dim ≥ n` variables, with room for `extra` more rows after them (zero); the
    /// higher levels' equalities over `dim` variables.
    fn set_shared(
        &mut self,
        joint_box: &JointBox,
        higher: &HigherLevels,
        dim: usize,
        extra: usize,
    ) {
        let n = joint_box.dim();
        let h = higher.inequalities();
        let rows = n + h + extra;
        let d = &mut self.dense;
        d.bounds.zero(rows, dim);
        d.variable_bounds = n;
        zeroed_vector(&mut d.lower, rows);
        zeroed_vector(&mut d.upper, rows);
        for j in 0..n {
            d.bounds.row_mut(j)[j] = 1.0;
            d.lower[j] = joint_box.lower[j];
            d.upper[j] = joint_box.upper[j];
        }
        for r in 0..h {
            d.bounds.row_mut(n + r)[..n].copy_from_slice(higher.inequality_row(r));
            (d.lower[n + r], d.upper[n + r]) = higher.inequality_bounds(r);
        }
        let k = higher.equalities();
        d.equality.zero(k, dim);
        for r in 0..k {
            d.equality.row_mut(r)[..n].copy_from_slice(higher.equality_row(r));
        }
        zeroed_vector(&mut d.equality_target, k);
        d.equality_target
            .as_mut_slice()
            .copy_from_slice(higher.equality_target());
    }

    /// Task level `rows` under the joint box and the higher levels.
    pub fn set_task(&mut self, joint_box: &JointBox, higher: &HigherLevels, rows: &Rows) {
        let n = joint_box.dim();
        let m = rows.dim();
        // Each row is an equality, an inequality with a slack, or free (both bounds
        // infinite: it costs nothing and is left out).
        self.equality_rows.clear();
        self.slack_rows.clear();
        for r in 0..m {
            let (lower, upper) = (rows.lower[r], rows.upper[r]);
            if lower == upper {
                self.equality_rows.push(r);
            } else if lower.is_finite() || upper.is_finite() {
                self.slack_rows.push(r);
            }
        }
        let slacks = self.slack_rows.len();
        let dim = n + slacks;
        self.set_shared(joint_box, higher, dim, slacks);
        let base = self.equality_rows.len();
        let d = &mut self.dense;
        d.least_norm = false;
        zeroed(&mut d.a, base + slacks, dim);
        zeroed_vector(&mut d.c, base + slacks);
        for (i, &r) in self.equality_rows.iter().enumerate() {
            let sqrt_w = rows.weight[r].sqrt();
            for j in 0..n {
                d.a[(i, j)] = sqrt_w * rows.jacobian[(r, j)];
            }
            d.c[i] = sqrt_w * rows.upper[r];
        }
        for (s, &r) in self.slack_rows.iter().enumerate() {
            d.a[(base + s, n + s)] = rows.weight[r].sqrt();
        }
        let first = n + higher.inequalities();
        for (s, &r) in self.slack_rows.iter().enumerate() {
            let row = d.bounds.row_mut(first + s);
            for (j, x) in row[..n].iter_mut().enumerate() {
                *x = rows.jacobian[(r, j)];
            }
            row[n + s] = 1.0;
            d.lower[first + s] = rows.lower[r];
            d.upper[first + s] = rows.upper[r];
        }
    }

    /// The final level: the smallest ‖q̇‖ keeping everything the levels fixed.
    pub fn set_minimum_norm(&mut self, joint_box: &JointBox, higher: &HigherLevels) {
        let n = joint_box.dim();
        self.equality_rows.clear();
        self.slack_rows.clear();
        self.set_shared(joint_box, higher, n, 0);
        let d = &mut self.dense;
        d.least_norm = true;
        zeroed(&mut d.a, n, n);
        for j in 0..n {
            d.a[(j, j)] = 1.0;
        }
        zeroed_vector(&mut d.c, n);
    }

    /// A feasible start from a command `qdot` that satisfies the higher levels, into
    /// `z`: each slack takes its row back inside its bounds.
    pub fn start_into(&self, rows: Option<&Rows>, qdot: &DVector<f64>, z: &mut DVector<f64>) {
        let n = qdot.len();
        zeroed_vector(z, n + self.slack_rows.len());
        z.rows_mut(0, n).copy_from(qdot);
        if let Some(rows) = rows {
            for (s, &r) in self.slack_rows.iter().enumerate() {
                let y = rows.jacobian.row(r).tr_dot(qdot);
                z[n + s] = y.clamp(rows.lower[r], rows.upper[r]) - y;
            }
        }
    }
}
