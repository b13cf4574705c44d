//! Exact primal active-set solver for the common level: equality rows, the joint box,
//! and higher levels that fixed only equalities.
//!
//! ```text
//! min ½‖A x − c‖²   s.t.   E x = t,   l ≤ x ≤ u        (min ‖x‖ among the minimisers of each subproblem)
//! ```
//!
//! A level of the paper's stack has this form with A = W^½ J, c = W^½ b (no slack
//! variables needed: w = b − J x); so does the final minimum-norm selection, with A = I,
//! c = 0. Each iteration pins a working set of joints at their bounds and solves the
//! remaining equality-constrained least squares in closed form (minimum-norm, via
//! [`JacobiSvd`]); a step that would leave the box stops at the first bound and pins
//! it; a pinned joint whose multiplier has the wrong sign is released. It answers only
//! when it can certify the KKT conditions; degenerate cases (dependent constraints once
//! joints are pinned, cycling) return `None` and the level goes to Clarabel.

use nalgebra::{DMatrix, DVector};

use super::JointBox;
use crate::linalg::JacobiSvd;

const RANK_TOL: f64 = 1e-9;

/// The problem data; `e` has orthonormal rows and `e x = t` is consistent.
pub(crate) struct BoxedLeastSquares<'a> {
    pub a: &'a DMatrix<f64>,
    pub c: &'a DVector<f64>,
    pub e: &'a DMatrix<f64>,
    pub t: &'a DVector<f64>,
    pub joint_box: &'a JointBox,
}

/// A certified optimum and how many joints it holds at a bound (single-valued box
/// entries not counted).
pub(crate) struct ActiveSetSolution {
    pub x: DVector<f64>,
    pub pinned_joints: usize,
}

impl BoxedLeastSquares<'_> {
    /// Solves from a feasible `start` (E start = t, inside the box).
    pub fn solve(&self, start: &DVector<f64>) -> Option<ActiveSetSolution> {
        let n = start.len();
        let (l, u) = (&self.joint_box.lower, &self.joint_box.upper);
        let mut x = self.joint_box.clamp(start);
        // Working set: pinned at the lower (false) or upper (true) bound. Joints whose
        // box is a single value are always pinned.
        let mut pinned: Vec<Option<bool>> =
            (0..n).map(|j| (l[j] == u[j]).then_some(true)).collect();
        for _ in 0..4 * n + 4 {
            let candidate = self.subproblem(&x, &pinned)?;
            let d = &candidate - &x;
            // Longest step toward the candidate that stays in the box.
            let mut step = 1.0;
            let mut blocking = None;
            for j in 0..n {
                if pinned[j].is_some() {
                    continue;
                }
                let room = if d[j] > 0.0 {
                    (u[j] - x[j]) / d[j]
                } else if d[j] < 0.0 {
                    (l[j] - x[j]) / d[j]
                } else {
                    f64::INFINITY
                };
                if room < step {
                    step = room.max(0.0);
                    blocking = Some((j, d[j] > 0.0));
                }
            }
            if let Some((j, upper)) = blocking {
                x.axpy(step, &d, 1.0);
                x[j] = if upper { u[j] } else { l[j] };
                pinned[j] = Some(upper);
                continue;
            }
            x = candidate;
            // Optimal on this working set: check the pinned joints' multipliers.
            match self.worst_multiplier(&x, &pinned)? {
                None => {
                    let pinned_joints = (0..n)
                        .filter(|&j| pinned[j].is_some() && l[j] != u[j])
                        .count();
                    return Some(ActiveSetSolution {
                        x: self.joint_box.clamp(&x),
                        pinned_joints,
                    });
                }
                Some(j) => pinned[j] = None,
            }
        }
        None
    }

    /// Minimiser of ½‖Ax − c‖² with the pinned joints held at their current values and
    /// E x = t; minimum ‖x_free‖ among minimisers. None if the constraints became
    /// inconsistent.
    fn subproblem(&self, x: &DVector<f64>, pinned: &[Option<bool>]) -> Option<DVector<f64>> {
        let n = x.len();
        let free: Vec<usize> = (0..n).filter(|&j| pinned[j].is_none()).collect();
        let fixed_part = DVector::from_fn(n, |j, _| if pinned[j].is_some() { x[j] } else { 0.0 });
        let e_f = DMatrix::from_fn(self.e.nrows(), free.len(), |r, k| self.e[(r, free[k])]);
        let t_f = self.t - self.e * &fixed_part;
        // E has orthonormal rows, so E_F's singular values are ≤ 1 and a dependent
        // direction shows as round-off: cut absolutely.
        let svd_e = JacobiSvd::new(&e_f);
        let x_p = svd_e.solve_above(&t_f, RANK_TOL);
        if (&e_f * &x_p - &t_f).amax() > 1e-9 * (1.0 + t_f.amax()) {
            return None;
        }
        let basis = svd_e.row_space_above(RANK_TOL);
        let projector = DMatrix::identity(free.len(), free.len()) - basis.transpose() * &basis;
        let a_f = DMatrix::from_fn(self.a.nrows(), free.len(), |r, k| self.a[(r, free[k])]);
        let rhs = self.c - self.a * &fixed_part - &a_f * &x_p;
        // Scale of A_F P is that of A_F (P is a projection): cut relative to ‖A_F‖.
        let cut = RANK_TOL * a_f.norm().max(f64::MIN_POSITIVE);
        let z = JacobiSvd::new(&(&a_f * &projector)).solve_above(&rhs, cut);
        let x_f = x_p + z;
        let mut out = fixed_part;
        for (k, &j) in free.iter().enumerate() {
            out[j] = x_f[k];
        }
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    /// `Some(None)`: the KKT conditions hold; `Some(Some(j))`: release pinned joint j,
    /// whose multiplier most violates its sign; `None`: cannot tell (degenerate).
    fn worst_multiplier(&self, x: &DVector<f64>, pinned: &[Option<bool>]) -> Option<Option<usize>> {
        let n = x.len();
        let g = self.a.transpose() * (self.a * x - self.c);
        let free: Vec<usize> = (0..n).filter(|&j| pinned[j].is_none()).collect();
        // λ from the free rows: E_Fᵀ λ = −g_F. It is unique only if E_F has full row
        // rank; otherwise the minimum-norm λ is one candidate, which certifies the
        // optimum if its multipliers have the right signs, and proves nothing if not.
        let e_ft = DMatrix::from_fn(free.len(), self.e.nrows(), |k, r| self.e[(r, free[k])]);
        let g_f = DVector::from_fn(free.len(), |k, _| -g[free[k]]);
        let svd = JacobiSvd::new(&e_ft);
        let degenerate = svd.rank_above(RANK_TOL) < self.e.nrows();
        let lambda = svd.solve_above(&g_f, RANK_TOL);
        if (&e_ft * &lambda - &g_f).amax() > 1e-8 * (1.0 + g.amax()) {
            return None; // not optimal on the working set: numerical trouble
        }
        let nu = -(g + self.e.transpose() * lambda);
        let tol = 1e-10 * (1.0 + nu.amax());
        let mut worst: Option<(usize, f64)> = None;
        for j in 0..n {
            let (l, u) = (self.joint_box.lower[j], self.joint_box.upper[j]);
            let wrong = match pinned[j] {
                _ if l == u => 0.0,   // a single allowed value: any multiplier
                Some(true) => -nu[j], // at the upper bound ν must be ≥ 0
                Some(false) => nu[j], // at the lower bound ν must be ≤ 0
                None => 0.0,
            };
            if wrong > tol && worst.is_none_or(|(_, w)| wrong > w) {
                worst = Some((j, wrong));
            }
        }
        match worst {
            Some(_) if degenerate => None,
            _ => Some(worst.map(|(j, _)| j)),
        }
    }
}
