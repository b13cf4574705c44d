//! Assembly of one HQP level into Clarabel's standard form — a pure function.
//!
//! Clarabel solves `min ½ xᵀPx + qᵀx  s.t.  Ax + s = b, s ∈ K`. For level i the
//! variables are `x = [q̇ (n); w_i (m_i)]` and the constraint rows are, in this order:
//!
//! * zero cone: fixed equality rows of higher levels `J_k q̇ = J_k q̇_k*`, then this
//!   level's equality rows `J_i q̇ + w_i = b_i`;
//! * non-negative cone: fixed inequality rows `J_k q̇ ≤ ū_k`, `−J_k q̇ ≤ −l̄_k`; this level's
//!   `J_i q̇ + w_i ≤ u_i`, `−J_i q̇ − w_i ≤ −l_i`; the joint box `q̇ ≤ u`, `−q̇ ≤ −l`.
//!
//! Infinite bounds produce no row. Jacobian entries are always stored (explicit zeros
//! included), so the sparsity pattern depends only on the stack's shape and a solver
//! built for one tick can be updated in place on the next.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use nalgebra::{DMatrix, DVector};

use super::{JointBox, Rows};

/// The rows of a solved higher level, with bounds widened to contain its solution:
/// equality rows pinned to `J q̇*`, inequality bounds extended to include `J q̇*`.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedRows {
    /// The level's Jacobian.
    pub jacobian: DMatrix<f64>,
    /// Relaxed lower bounds.
    pub lower: DVector<f64>,
    /// Relaxed upper bounds.
    pub upper: DVector<f64>,
}

impl FixedRows {
    /// Fixes `rows` at their optimal solution `qdot_star` (the w* of eq. 3).
    pub fn new(rows: &Rows, qdot_star: &DVector<f64>) -> Self {
        let y = &rows.jacobian * qdot_star;
        let m = rows.dim();
        let mut lower = DVector::zeros(m);
        let mut upper = DVector::zeros(m);
        for r in 0..m {
            if rows.lower[r] == rows.upper[r] {
                lower[r] = y[r];
                upper[r] = y[r];
            } else {
                lower[r] = rows.lower[r].min(y[r]);
                upper[r] = rows.upper[r].max(y[r]);
            }
        }
        Self { jacobian: rows.jacobian.clone(), lower, upper }
    }
}

/// One level's QP in Clarabel form.
#[derive(Debug, Clone)]
pub struct LevelQp {
    /// Number of joint-velocity variables n.
    pub n_qdot: usize,
    /// Number of slack variables (this level's rows).
    pub n_slack: usize,
    /// Quadratic cost (upper triangle; diagonal here).
    pub p: CscMatrix<f64>,
    /// Linear cost (zero).
    pub q: Vec<f64>,
    /// Constraint matrix.
    pub a: CscMatrix<f64>,
    /// Constraint right-hand side.
    pub b: Vec<f64>,
    /// Rows in the zero cone (first) and in the non-negative cone (after).
    pub zero_rows: usize,
    /// See `zero_rows`.
    pub nonneg_rows: usize,
}

impl LevelQp {
    /// Clarabel's cone list.
    pub fn cones(&self) -> Vec<SupportedConeT<f64>> {
        let mut cones = Vec::with_capacity(2);
        if self.zero_rows > 0 {
            cones.push(SupportedConeT::ZeroConeT(self.zero_rows));
        }
        if self.nonneg_rows > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(self.nonneg_rows));
        }
        cones
    }

    /// Whether `other` has the same sparsity pattern and cones (so a solver built for
    /// `self` can take `other`'s values in place).
    pub fn same_structure(&self, other: &LevelQp) -> bool {
        self.n_qdot == other.n_qdot
            && self.n_slack == other.n_slack
            && self.zero_rows == other.zero_rows
            && self.nonneg_rows == other.nonneg_rows
            && self.a.colptr == other.a.colptr
            && self.a.rowval == other.a.rowval
    }
}

#[derive(Clone, Copy)]
enum Coeffs<'a> {
    /// Row `r` of a task Jacobian.
    Jacobian(&'a DMatrix<f64>, usize),
    /// The unit row selecting joint `j`.
    Unit(usize),
}

#[derive(Clone, Copy)]
struct Constraint<'a> {
    coeffs: Coeffs<'a>,
    sign: f64,
    slack: Option<usize>,
    rhs: f64,
}

/// Builds level i's QP from the joint box, the fixed higher levels and the level's rows.
/// `epsilon` is the joint-velocity regularisation (Q_u = ε I).
pub fn assemble(joint_box: &JointBox, fixed: &[FixedRows], level: &Rows, epsilon: f64) -> LevelQp {
    let n = joint_box.dim();
    let m = level.dim();
    let mut zero: Vec<Constraint> = Vec::new();
    let mut nonneg: Vec<Constraint> = Vec::new();
    for f in fixed {
        for r in 0..f.jacobian.nrows() {
            let coeffs = Coeffs::Jacobian(&f.jacobian, r);
            push_bounds(&mut zero, &mut nonneg, coeffs, None, f.lower[r], f.upper[r]);
        }
    }
    for r in 0..m {
        let coeffs = Coeffs::Jacobian(&level.jacobian, r);
        push_bounds(&mut zero, &mut nonneg, coeffs, Some(r), level.lower[r], level.upper[r]);
    }
    for j in 0..n {
        push_bounds(&mut zero, &mut nonneg, Coeffs::Unit(j), None, joint_box.lower[j], joint_box.upper[j]);
    }
    let zero_rows = zero.len();
    let nonneg_rows = nonneg.len();
    let rows: Vec<Constraint> = zero.into_iter().chain(nonneg).collect();

    // A, column by column (Clarabel is compressed-sparse-column).
    let cols = n + m;
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for col in 0..cols {
        for (r, c) in rows.iter().enumerate() {
            let value = if col < n {
                match c.coeffs {
                    Coeffs::Jacobian(jac, row) => Some(jac[(row, col)]),
                    Coeffs::Unit(j) => (j == col).then_some(1.0),
                }
            } else {
                (c.slack == Some(col - n)).then_some(1.0)
            };
            if let Some(v) = value {
                rowval.push(r);
                nzval.push(c.sign * v);
            }
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows.len(), cols, colptr, rowval, nzval);
    let b = rows.iter().map(|c| c.rhs).collect();

    let p_diag: Vec<f64> = std::iter::repeat_n(epsilon, n).chain(level.weight.iter().copied()).collect();
    let p = CscMatrix::new(cols, cols, (0..=cols).collect(), (0..cols).collect(), p_diag);
    LevelQp { n_qdot: n, n_slack: m, p, q: vec![0.0; cols], a, b, zero_rows, nonneg_rows }
}

/// Adds `lo ≤ row ≤ up` as one zero-cone row (lo = up) or up to two non-negative rows.
fn push_bounds<'a>(
    zero: &mut Vec<Constraint<'a>>,
    nonneg: &mut Vec<Constraint<'a>>,
    coeffs: Coeffs<'a>,
    slack: Option<usize>,
    lo: f64,
    up: f64,
) {
    if lo == up {
        zero.push(Constraint { coeffs, sign: 1.0, slack, rhs: up });
        return;
    }
    if up.is_finite() {
        nonneg.push(Constraint { coeffs, sign: 1.0, slack, rhs: up });
    }
    if lo.is_finite() {
        nonneg.push(Constraint { coeffs, sign: -1.0, slack, rhs: -lo });
    }
}
