//! Assembly of one HQP level into Clarabel's standard form — a pure function.
//!
//! Clarabel solves `min ½ xᵀPx + qᵀx  s.t.  Ax + s = b, s ∈ K`. For level i the
//! variables are `x = [q̇ (n); w_i (m_i)]` and the constraint rows are, in this order:
//!
//! * zero cone: the higher levels' equalities `E q̇ = E q̇*` (see [`HigherLevels`]), this
//!   level's equality rows `J_i q̇ + w_i = b_i` (pinned box joints are part of E);
//! * non-negative cone: the higher levels' satisfied inequality rows `J_k q̇ ≤ u_k`,
//!   `−J_k q̇ ≤ −l_k`; this level's `J_i q̇ + w_i ≤ u_i`, `−J_i q̇ − w_i ≤ −l_i`; the joint
//!   box `q̇ ≤ u`, `−q̇ ≤ −l`.
//!
//! Infinite bounds produce no row. Jacobian entries are always stored (explicit zeros
//! included), so the sparsity pattern depends only on the stack's shape and a solver
//! built for one tick can be updated in place on the next.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use nalgebra::{DMatrix, DVector};

use super::{JointBox, Rows};
use crate::linalg::JacobiSvd;

/// Everything the solved higher levels impose on the next one (the w_k* of eq. 3).
///
/// After level k is solved at q̇*, each of its rows is fixed as follows:
/// * an equality row, or an inequality row still violated at q̇* (its optimal slack is
///   non-zero), becomes the equality `J_r q̇ = J_r q̇*` — every optimum of level k has
///   that same value, so this is the same set as fixing w_k*;
/// * a satisfied inequality row keeps its bounds, widened to contain `J_r q̇*` against
///   round-off.
///
/// The equalities are kept as they come (stacked levels easily repeat a direction: two
/// 6-D levels on a 9-joint arm share at least three). The active-set solver drops the
/// redundant ones as it factorises its working set; for Clarabel, whose interior-point
/// problem redundant equalities would make degenerate, [`assemble`] replaces them by
/// an orthonormal basis of their row space (an SVD, on the reference path only).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HigherLevels {
    n: usize,
    /// Equality rows of the task levels fixed so far, row-major (r×n), possibly
    /// redundant. Row-major so that a level's rows are appended in place.
    equality: Vec<f64>,
    /// Their targets J_r q̇* (consistent: q̇* satisfies all of them).
    equality_target: Vec<f64>,
    /// Satisfied inequality rows of higher levels, row-major.
    inequality: Vec<f64>,
    /// Their (widened) lower bounds.
    inequality_lower: Vec<f64>,
    /// Their (widened) upper bounds.
    inequality_upper: Vec<f64>,
    /// Joints whose box is pinned (lower = upper).
    pub pinned_joints: Vec<usize>,
    /// The last command fixed (satisfies every row above), or the box's safest one.
    anchor: DVector<f64>,
    /// J q̇* of the level being fixed (scratch).
    y: DVector<f64>,
}

/// Violation above which an inequality row counts as not satisfied by its level.
const VIOLATED: f64 = 1e-7;
/// Relative singular-value threshold for the rank of the higher-level equalities.
const RANK_TOL: f64 = 1e-9;

impl HigherLevels {
    /// Before level 2: only the joint box's pinned joints (lower = upper) are fixed.
    pub fn new(joint_box: &JointBox) -> Self {
        let mut higher = Self::default();
        higher.reset(joint_box);
        higher
    }

    /// Back to [`Self::new`]'s state for `joint_box`, keeping the storage.
    pub fn reset(&mut self, joint_box: &JointBox) {
        let n = joint_box.dim();
        self.n = n;
        self.equality.clear();
        self.equality_target.clear();
        self.inequality.clear();
        self.inequality_lower.clear();
        self.inequality_upper.clear();
        self.pinned_joints.clear();
        for j in 0..n {
            if joint_box.lower[j] == joint_box.upper[j] {
                self.pinned_joints.push(j);
            }
        }
        if self.anchor.len() != n {
            self.anchor = DVector::zeros(n);
        }
        for j in 0..n {
            self.anchor[j] = 0.0f64.clamp(joint_box.lower[j], joint_box.upper[j]);
        }
    }

    /// Fixes `rows`, solved at `qdot_star`, for every later level.
    pub fn fix(&mut self, rows: &Rows, qdot_star: &DVector<f64>) {
        if self.y.len() != rows.dim() {
            self.y = DVector::zeros(rows.dim());
        }
        // y = J q̇* (the same product as `&J * q̇*`).
        self.y.gemv(1.0, &rows.jacobian, qdot_star, 0.0);
        for r in 0..rows.dim() {
            let (lo, up, y) = (rows.lower[r], rows.upper[r], self.y[r]);
            let violation = (lo - y).max(y - up);
            let row = (0..self.n).map(|j| rows.jacobian[(r, j)]);
            if lo == up || violation > VIOLATED {
                self.equality.extend(row);
                self.equality_target.push(y);
            } else if lo.is_finite() || up.is_finite() {
                self.inequality.extend(row);
                self.inequality_lower.push(lo.min(y));
                self.inequality_upper.push(up.max(y));
            }
        }
        self.anchor.copy_from(qdot_star);
    }

    /// J q̇* of the rows [`Self::fix`] fixed last.
    pub fn last_product(&self) -> &DVector<f64> {
        &self.y
    }

    /// Number of joints n.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Number of fixed equality rows.
    pub fn equalities(&self) -> usize {
        self.equality_target.len()
    }

    /// Fixed equality row `r` (n entries).
    pub fn equality_row(&self, r: usize) -> &[f64] {
        &self.equality[r * self.n..(r + 1) * self.n]
    }

    /// The targets of the fixed equality rows.
    pub fn equality_target(&self) -> &[f64] {
        &self.equality_target
    }

    /// Number of satisfied inequality rows kept.
    pub fn inequalities(&self) -> usize {
        self.inequality_lower.len()
    }

    /// Satisfied inequality row `r` (n entries).
    pub fn inequality_row(&self, r: usize) -> &[f64] {
        &self.inequality[r * self.n..(r + 1) * self.n]
    }

    /// The (widened) bounds of inequality row `r`.
    pub fn inequality_bounds(&self, r: usize) -> (f64, f64) {
        (self.inequality_lower[r], self.inequality_upper[r])
    }

    /// The last command fixed (or the box's safest command before level 2).
    pub fn anchor(&self) -> &DVector<f64> {
        &self.anchor
    }

    /// An orthonormal basis of the fixed equalities' row space, the pinned joints'
    /// unit rows included, with its targets (SVD; for the Clarabel reference path).
    pub fn orthonormal_equality(&self) -> (DMatrix<f64>, DVector<f64>) {
        let pinned = self.pinned_joints.len();
        let k = pinned + self.equalities();
        if k == 0 {
            return (DMatrix::zeros(0, self.n), DVector::zeros(0));
        }
        let mut stacked = DMatrix::zeros(k, self.n);
        for (i, &j) in self.pinned_joints.iter().enumerate() {
            stacked[(i, j)] = 1.0;
        }
        for r in 0..self.equalities() {
            for (j, &v) in self.equality_row(r).iter().enumerate() {
                stacked[(pinned + r, j)] = v;
            }
        }
        let basis = JacobiSvd::new(&stacked).row_space(RANK_TOL);
        let target = &basis * &self.anchor;
        (basis, target)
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
    /// A row given by its entries.
    Row(&'a [f64]),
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

/// Builds level i's QP from the joint box, what the higher levels fixed, and the level's rows.
/// `epsilon` is the joint-velocity regularisation (Q_u = ε I).
pub fn assemble(
    joint_box: &JointBox,
    higher: &HigherLevels,
    level: &Rows,
    epsilon: f64,
) -> LevelQp {
    let n = joint_box.dim();
    let m = level.dim();
    let mut zero: Vec<Constraint> = Vec::new();
    let mut nonneg: Vec<Constraint> = Vec::new();
    let (equality, equality_target) = higher.orthonormal_equality();
    for r in 0..equality.nrows() {
        let t = equality_target[r];
        push_bounds(
            &mut zero,
            &mut nonneg,
            Coeffs::Jacobian(&equality, r),
            None,
            t,
            t,
        );
    }
    for r in 0..higher.inequalities() {
        let (lo, up) = higher.inequality_bounds(r);
        push_bounds(
            &mut zero,
            &mut nonneg,
            Coeffs::Row(higher.inequality_row(r)),
            None,
            lo,
            up,
        );
    }
    for r in 0..m {
        let coeffs = Coeffs::Jacobian(&level.jacobian, r);
        push_bounds(
            &mut zero,
            &mut nonneg,
            coeffs,
            Some(r),
            level.lower[r],
            level.upper[r],
        );
    }
    for j in 0..n {
        if higher.pinned_joints.contains(&j) {
            continue; // already in the orthonormal equalities
        }
        push_bounds(
            &mut zero,
            &mut nonneg,
            Coeffs::Unit(j),
            None,
            joint_box.lower[j],
            joint_box.upper[j],
        );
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
                    Coeffs::Row(row) => Some(row[col]),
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

    let p_diag: Vec<f64> = std::iter::repeat_n(epsilon, n)
        .chain(level.weight.iter().copied())
        .collect();
    let p = CscMatrix::new(
        cols,
        cols,
        (0..=cols).collect(),
        (0..cols).collect(),
        p_diag,
    );
    LevelQp {
        n_qdot: n,
        n_slack: m,
        p,
        q: vec![0.0; cols],
        a,
        b,
        zero_rows,
        nonneg_rows,
    }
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
        zero.push(Constraint {
            coeffs,
            sign: 1.0,
            slack,
            rhs: up,
        });
        return;
    }
    if up.is_finite() {
        nonneg.push(Constraint {
            coeffs,
            sign: 1.0,
            slack,
            rhs: up,
        });
    }
    if lo.is_finite() {
        nonneg.push(Constraint {
            coeffs,
            sign: -1.0,
            slack,
            rhs: -lo,
        });
    }
}
